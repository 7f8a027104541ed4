"""Compact FW-H terms against closed-form solutions (point sources, Gutin, convected Green)."""

from dataclasses import replace

import numpy as np
import pytest

from engine.acoustics.sources import CompactSources, rotor_sources
from engine.acoustics.spectra import harmonic_spectra
from engine.analytic import point_source_loads
from engine.presets import quadrotor

OMEGA = 110.0
PERIOD = 2 * np.pi / OMEGA
C0 = 347.0
RHO0 = 1.19


def _stationary(n_t=32, force=None, flux=None):
    tau = PERIOD * np.arange(n_t) / n_t
    pos = np.zeros((n_t, 1, 3))
    f = np.zeros((n_t, 1, 3)) if force is None else force(tau)[:, None, :]
    q = None if flux is None else flux(tau)[:, None]
    return CompactSources(PERIOD, pos, f, volume_m3=[0.0], mass_flux_kg_s=q)


def _observers_at_kr(kr, direction):
    k = OMEGA / C0
    r = np.asarray(kr) / k
    return r[:, None] * np.asarray(direction, float)[None, :] / np.linalg.norm(direction)


KR = np.geomspace(0.5, 50.0, 9)


def test_stationary_monopole_matches_exact_solution():
    """theta(t) = Q0 cos(Omega t) at rest: p = -Q0 Omega sin(Omega (t - r/c)) / (4 pi r),
    i.e. P_1 = i Omega Q0 exp(-i k r) / (8 pi r). Error < 1 % for kr = 0.5..50."""
    q0 = 0.02
    src = _stationary(flux=lambda t: q0 * np.cos(OMEGA * t))
    obs = _observers_at_kr(KR, [0.3, -0.5, 0.8])
    p1 = harmonic_spectra(src, obs, [1], RHO0, C0)[:, 0]
    r = np.linalg.norm(obs, axis=1)
    exact = 1j * OMEGA * q0 * np.exp(-1j * OMEGA / C0 * r) / (8 * np.pi * r)
    assert np.max(np.abs(p1 - exact) / np.abs(exact)) < 0.01


def test_stationary_point_force_matches_exact_dipole():
    """F(t) = F0 cos(Omega t) on the fluid at rest: p = (1/4 pi) [F_r'(t-r/c)/(c r) +
    F_r(t-r/c)/r^2], i.e. P_1 = F0.rhat (i k / r + 1/r^2) exp(-i k r) / (8 pi), near and far
    field (kr = 0.5..50), error < 1 %."""
    f0 = np.array([3.0, -1.0, 10.0])
    src = _stationary(force=lambda t: np.cos(OMEGA * t)[:, None] * f0)
    k = OMEGA / C0
    for direction in ([1, 0, 0], [0.2, 0.4, -1.0], [0, 1, 1]):
        obs = _observers_at_kr(KR, direction)
        p1 = harmonic_spectra(src, obs, [1], RHO0, C0)[:, 0]
        r = np.linalg.norm(obs, axis=1)
        f_r = obs @ f0 / r
        exact = f_r * (1j * k / r + 1 / r**2) * np.exp(-1j * k * r) / (8 * np.pi)
        assert np.max(np.abs(p1 - exact) / np.abs(exact)) < 0.01


def _garrick_monopole(obs, u_vec, q0):
    """Independent closed form for a harmonic point mass source theta = Q0 cos(Omega t) at the
    origin in a uniform stream U (Garrick triangle): the emission distance r_e solves
    |d - U r_e / c| = r_e, and p = (i Omega + U.grad)[theta G] with the amplitude 1/(4 pi R_s),
    R_s = r_e - (d - U r_e/c).(U/c)... written here via the emission-angle geometry."""
    k = OMEGA / C0
    m_vec = u_vec / C0
    out = []
    for d in obs:
        # emission distance: |d - m r_e| = r_e  -> (1 - m^2) r_e^2 + 2 (d.m) r_e - |d|^2 = 0
        a, b, c = 1 - m_vec @ m_vec, 2 * d @ m_vec, -(d @ d)
        r_e = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
        # R_s = r_e * (1 - M_e), M_e = Mach component along the wave-normal from the emission point
        n_vec = (d - m_vec * r_e) / r_e
        r_s = r_e * (1 + m_vec @ n_vec)

        def g(x):
            a2, b2, c2 = 1 - m_vec @ m_vec, 2 * x @ m_vec, -(x @ x)
            re2 = (-b2 + np.sqrt(b2 * b2 - 4 * a2 * c2)) / (2 * a2)
            nv = (x - m_vec * re2) / re2
            rs2 = re2 * (1 + m_vec @ nv)
            return np.exp(-1j * k * re2) / (4 * np.pi * rs2)

        h = 1e-5 * np.linalg.norm(d)
        grad = np.array([(g(d + h * e) - g(d - h * e)) / (2 * h) for e in np.eye(3)])
        out.append(0.5 * q0 * (1j * OMEGA * g(d) + u_vec @ grad))
        del r_s
    return np.array(out)


@pytest.mark.parametrize("speed", [10.0, 28.33, 60.0])
def test_convected_monopole_matches_garrick_triangle(speed):
    """Stationary harmonic monopole in a uniform stream (wind-tunnel frame) against the
    closed form built from the Garrick triangle (emission distance and angle), < 1 %."""
    q0 = 0.02
    u_vec = np.array([-speed, 0.0, 0.0])
    src = _stationary(flux=lambda t: q0 * np.cos(OMEGA * t))
    obs = np.concatenate(
        [_observers_at_kr(KR, d) for d in ([1, 0, -1], [-1, 0.5, -0.2], [0, 1, 0])]
    )
    p1 = harmonic_spectra(src, obs, [1], RHO0, C0, medium_velocity_m_s=u_vec)[:, 0]
    exact = _garrick_monopole(obs, u_vec, q0)
    assert np.max(np.abs(p1 - exact) / np.abs(exact)) < 0.01


def test_convected_solution_tends_to_rest_solution():
    """V -> 0: the convected kernel reduces to the medium-at-rest result (continuity)."""
    rotor = quadrotor().rotors[0]
    src = rotor_sources(rotor, point_source_loads(rotor, 735.0, 60.0))
    obs = np.array([[10.0, 5.0, -25.0], [-30.0, 2.0, -25.0], [3.0, -40.0, -10.0]])
    rest = harmonic_spectra(src, obs, [2, 4, 6], RHO0, C0)
    tiny = harmonic_spectra(src, obs, [2, 4, 6], RHO0, C0, medium_velocity_m_s=[-1e-6, 0, 0])
    assert np.max(np.abs(tiny - rest) / np.abs(rest)) < 1e-6


def _gutin_amplitude(m, n_blades, thrust, torque, r_eff, obs, c0=C0):
    """Gutin's far-field harmonic: |P_mB| = (mB Omega / (4 pi c r)) |T cos(theta) -
    Q c / (Omega Re^2)| J_mB(mB Omega Re sin(theta) / c), theta from the thrust axis (+z)."""
    from scipy.special import jv

    r = np.linalg.norm(obs, axis=1)
    cos_t = obs[:, 2] / r
    sin_t = np.sqrt(1 - cos_t**2)
    n = m * n_blades
    return (
        n
        * OMEGA
        / (4 * np.pi * c0 * r)
        * np.abs(thrust * cos_t - torque * c0 / (OMEGA * r_eff**2))
        * np.abs(jv(n, n * OMEGA * r_eff * sin_t / c0))
    )


@pytest.mark.parametrize("direction", [1, -1])
def test_rotating_source_matches_gutin(direction):
    """Steady thrust and torque on a compact rotating source (no thickness) against Gutin's
    closed-form harmonics, first three BPF harmonics within 0.5 dB, observers 50-80 R away and
    20-80 degrees off the axis (above and below the rotor)."""
    rotor = replace(quadrotor().rotors[0], hub_m=np.zeros(3), direction=direction)
    thrust, torque = 735.0, 62.0
    loads = point_source_loads(rotor, thrust, torque, 0.8)
    loads = replace(loads, section_area_m2=np.zeros(1))
    src = rotor_sources(rotor, loads)
    r_eff = 0.8 * rotor.radius_m
    dist = np.array([50.0, 65.0, 80.0]) * rotor.radius_m
    off_axis = np.radians([20.0, 40.0, 60.0, 80.0])
    obs = []
    for d in dist:
        for th in off_axis:
            for below in (1, -1):
                phi = 0.7 * d
                obs.append(
                    d
                    * np.array(
                        [np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), below * np.cos(th)]
                    )
                )
    obs = np.array(obs)
    p = harmonic_spectra(src, obs, [2, 4, 6], RHO0, C0)
    for j, m in enumerate((1, 2, 3)):
        gutin = _gutin_amplitude(m, 2, thrust, torque, r_eff, obs)
        err = 20 * np.log10(np.abs(p[:, j]) / gutin)
        assert np.max(np.abs(err)) < 0.5, (m, err)


def test_steady_rotor_is_silent_on_its_axis():
    """Gutin: J_n(0) = 0 for n >= 1, so steady loading radiates nothing on the rotor axis."""
    rotor = replace(quadrotor().rotors[0], hub_m=np.zeros(3))
    src = rotor_sources(rotor, point_source_loads(rotor, 735.0, 62.0))
    on_axis = np.array([[0, 0, -60.0], [0, 0, -10.0], [0, 0, 40.0]])
    off_axis = np.array([[30.0, 0, -52.0]])
    p_on = np.abs(harmonic_spectra(src, on_axis, [2, 4], RHO0, C0))
    p_off = np.abs(harmonic_spectra(src, off_axis, [2, 4], RHO0, C0))
    assert p_on.max() < 1e-9 * p_off.max()
