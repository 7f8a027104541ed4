"""The regularised Biot-Savart kernel against closed forms."""

import numpy as np
import pytest
from scipy.special import ellipe, ellipk

from engine.interaction import biot_savart as bs

BACKENDS = ["numpy"] + (["numba"] if bs.HAVE_NUMBA else [])


def _ring(radius_m, n_seg, z_m=0.0):
    th = 2 * np.pi * np.arange(n_seg + 1) / n_seg
    p = np.stack([radius_m * np.cos(th), radius_m * np.sin(th), np.full_like(th, z_m)], -1)
    return p[:-1], p[1:]


@pytest.mark.parametrize("backend", BACKENDS)
def test_straight_segment_closed_form(backend):
    """Finite straight segment, singular law: |u| = Gamma/(4 pi h) (cos t1 - cos t2) with t1, t2
    the angles between the segment and the rays to its end points (Katz & Plotkin eq. 2.68),
    directed along r0 x r1."""
    rng = np.random.default_rng(1)
    a = rng.normal(size=(40, 3))
    b = a + rng.normal(size=(40, 3))
    x = rng.normal(size=(40, 3)) * 2
    gamma = rng.uniform(0.5, 3, size=40)
    got = np.stack(
        [
            bs.induced_velocity(
                x[i : i + 1], a[i : i + 1], b[i : i + 1], gamma[i], backend=backend
            )[0]
            for i in range(40)
        ]
    )
    r0 = b - a
    r1 = x - a
    r2 = x - b
    e0 = r0 / np.linalg.norm(r0, axis=1, keepdims=True)
    h = np.linalg.norm(np.cross(e0, r1), axis=1)
    cos1 = np.sum(e0 * r1, 1) / np.linalg.norm(r1, axis=1)
    cos2 = np.sum(e0 * r2, 1) / np.linalg.norm(r2, axis=1)
    direction = np.cross(r0, r1)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    expect = (gamma / (4 * np.pi * h) * (cos1 - cos2))[:, None] * direction
    np.testing.assert_allclose(got, expect, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_ring_on_axis(backend):
    """Vortex ring on its axis: u_z = Gamma R^2 / (2 (R^2 + z^2)^(3/2)) (Biot-Savart for a
    circular loop); 4000-gon, error O(N^-2)."""
    radius, gamma = 1.3, 2.0
    a, b = _ring(radius, 4000)
    z = np.array([-3.0, -0.5, 0.0, 0.2, 1.0, 4.0])
    x = np.stack([0 * z, 0 * z, z], -1)
    u = bs.induced_velocity(x, a, b, gamma, backend=backend)
    expect = gamma * radius**2 / (2 * (radius**2 + z**2) ** 1.5)
    np.testing.assert_allclose(u[:, 2], expect, rtol=2e-6)
    np.testing.assert_allclose(u[:, :2], 0, atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_ring_off_axis_elliptic(backend):
    """Vortex ring away from the axis, in and out of its plane (Lamb, Hydrodynamics sec. 161):
    u_z = Gamma/(2 pi A) [K(m) + (R^2 - r^2 - z^2)/B E(m)],
    u_r = Gamma z/(2 pi r A) [-K(m) + (R^2 + r^2 + z^2)/B E(m)],
    A = sqrt((R+r)^2 + z^2), B = (R-r)^2 + z^2, m = 4 R r / A^2."""
    radius, gamma = 1.0, 1.5
    a, b = _ring(radius, 6000)
    r = np.array([0.3, 0.6, 0.85, 1.4, 2.5, 0.5, 1.2])
    z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.4, -0.7])
    x = np.stack([r, 0 * r, z], -1)
    u = bs.induced_velocity(x, a, b, gamma, backend=backend)
    big_a = np.sqrt((radius + r) ** 2 + z**2)
    big_b = (radius - r) ** 2 + z**2
    m = 4 * radius * r / big_a**2
    uz = gamma / (2 * np.pi * big_a) * (ellipk(m) + (radius**2 - r**2 - z**2) / big_b * ellipe(m))
    ur = (
        gamma
        * z
        / (2 * np.pi * r * big_a)
        * (-ellipk(m) + (radius**2 + r**2 + z**2) / big_b * ellipe(m))
    )
    np.testing.assert_allclose(u[:, 2], uz, rtol=2e-5)
    np.testing.assert_allclose(u[:, 0], ur, rtol=2e-5, atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_vatistas_core_profile_and_far_field(backend):
    """Long straight vortex with a Vatistas n=2 core: u = Gamma h / (2 pi sqrt(rc^4 + h^4));
    far from the core the regularised kernel equals the singular law to within rc^4/(2 h^4),
    and at h = rc it is the singular value / sqrt(2)."""
    gamma, rc = 3.0, 0.1
    a = np.array([[0.0, 0.0, -1e6]])
    b = np.array([[0.0, 0.0, 1e6]])
    h = np.array([0.01, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0])
    x = np.stack([h, 0 * h, 0 * h], -1)
    u_reg = bs.induced_velocity(x, a, b, gamma, core_radius_m=rc, backend=backend)
    u_sing = bs.induced_velocity(x, a, b, gamma, core_radius_m=0.0, backend=backend)
    np.testing.assert_allclose(
        u_reg[:, 1], gamma * h / (2 * np.pi * np.sqrt(rc**4 + h**4)), rtol=1e-8
    )
    np.testing.assert_allclose(u_sing[:, 1], gamma / (2 * np.pi * h), rtol=1e-8)
    ratio = u_reg[:, 1] / u_sing[:, 1]
    far = h >= 20 * rc
    np.testing.assert_allclose(ratio[far], 1.0, atol=np.max(rc**4 / (2 * h[far] ** 4)) * 1.01)
    assert abs(ratio[h == rc][0] - 1 / np.sqrt(2)) < 1e-8
    # and far from a short segment of a ring (general geometry) as well
    ra, rb = _ring(1.0, 64)
    xf = np.array([[0.1, 0.2, 5.0], [3.0, -1.0, 0.5]])
    u1 = bs.induced_velocity(xf, ra, rb, 1.0, core_radius_m=0.01, backend=backend)
    u0 = bs.induced_velocity(xf, ra, rb, 1.0, core_radius_m=0.0, backend=backend)
    np.testing.assert_allclose(u1, u0, rtol=1e-6)


def test_regularised_is_finite_on_the_segment_line():
    """On the line of a segment (h = 0) the regularised velocity is zero and finite, the
    singular law's 0/0 is guarded; at an end point the result is zero, not NaN."""
    a = np.array([[0.0, 0.0, 0.0]])
    b = np.array([[1.0, 0.0, 0.0]])
    x = np.array([[0.5, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.5, 1e-12, 0.0]])
    for backend in BACKENDS:
        u = bs.induced_velocity(x, a, b, 1.0, core_radius_m=0.05, backend=backend)
        assert np.all(np.isfinite(u))
        np.testing.assert_allclose(u, 0.0, atol=1e-9)


def test_backends_chunking_and_determinism():
    """The chunked numpy sum is independent of the chunk size, equals the numba loop and is
    bit-for-bit repeatable; the influence matrix times Gamma gives the same velocity."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(500, 3))
    b = a + 0.2 * rng.normal(size=(500, 3))
    g = rng.normal(size=500)
    rc = rng.uniform(0.0, 0.1, size=500)
    x = rng.normal(size=(130, 3))
    ref = bs.induced_velocity(x, a, b, g, rc, backend="numpy", max_pairs=10_000_000)
    for mp in (1, 77, 5000):
        np.testing.assert_allclose(
            bs.induced_velocity(x, a, b, g, rc, backend="numpy", max_pairs=mp),
            ref,
            rtol=1e-12,
            atol=1e-13,
        )
    for backend in BACKENDS:
        np.testing.assert_allclose(
            np.einsum("mnk,n->mk", bs.influence_matrix(x, a, b, rc, backend=backend), g),
            ref,
            rtol=1e-10,
            atol=1e-12,
        )
    if bs.HAVE_NUMBA:
        u1 = bs.induced_velocity(x, a, b, g, rc, backend="numba")
        u2 = bs.induced_velocity(x, a, b, g, rc, backend="numba")
        assert np.array_equal(u1, u2)
        np.testing.assert_allclose(u1, ref, rtol=1e-10, atol=1e-12)


def test_squire_core_growth():
    """Squire/Lamb-Oseen growth rc^2 = rc0^2 + 4 alpha_L delta nu t; delta = 0 keeps rc0."""
    t = np.array([0.0, 0.1, 1.0])
    rc = bs.squire_core_radius_m(0.1, t, 1.5e-5, 100.0)
    np.testing.assert_allclose(rc**2, 0.01 + 4 * 1.25643 * 100 * 1.5e-5 * t)
    np.testing.assert_allclose(bs.squire_core_radius_m(0.1, t), 0.1)
    with pytest.raises(ValueError):
        bs.squire_core_radius_m(0.1, -1.0)


def test_bad_input_messages():
    with pytest.raises(ValueError, match="shape"):
        bs.induced_velocity(np.zeros((3, 2)), np.zeros((1, 3)), np.ones((1, 3)), 1.0)
    with pytest.raises(ValueError, match="backend"):
        bs.induced_velocity(np.zeros((1, 3)), np.zeros((1, 3)), np.ones((1, 3)), 1.0, backend="gpu")
    with pytest.raises(ValueError, match="non-negative"):
        bs.induced_velocity(np.zeros((1, 3)), np.zeros((1, 3)), np.ones((1, 3)), 1.0, -0.1)
