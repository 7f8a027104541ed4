"""engine.acoustics.frozen: the frozen-interaction superposition's exact identities on random
per-rotor spectra (no simulation needed: they hold for any spectra)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.acoustics.frozen import FrozenSpectra, frozen_spectra
from engine.acoustics.superposition import RotorSpectra

B = 2


@pytest.fixture
def spectra():
    rng = np.random.default_rng(4)
    n_rot, n_obs, harmonics = 4, 7, np.arange(1, 9)  # every shaft harmonic, as simulated
    s = rng.normal(size=(n_rot, n_obs, harmonics.size)) + 1j * rng.normal(
        size=(n_rot, n_obs, harmonics.size)
    )
    return RotorSpectra(s, harmonics, 300.0, rng.normal(size=(n_obs, 3)), B)


def test_exact_at_the_simulated_phases_and_whole_blade_passages(spectra):
    """P_n(Delta Psi^0) = sum_i P_{i,n} (the simulated field: zero shift), also for
    Delta Psi^0 + k 2 pi / B per rotor (the same rotor positions), in both the quadratic form
    (mean_square_pa2) and the complex sum (synchronized, harmonic_mean_square_pa2)."""
    ref = np.radians([0.0, 40.0, -25.0, 70.0])
    frozen = frozen_spectra(spectra, ref)
    simulated = spectra.mean_square_pa2(np.zeros(4))
    passages = np.array([0.0, 1.0, -1.0, 2.0]) * 2 * np.pi / B
    np.testing.assert_allclose(frozen.mean_square_pa2(ref), simulated, rtol=1e-12)
    np.testing.assert_allclose(frozen.mean_square_pa2(ref + passages), simulated, rtol=1e-12)
    np.testing.assert_allclose(frozen.harmonic_mean_square_pa2(ref).sum(-1), simulated, rtol=1e-12)
    np.testing.assert_allclose(
        frozen.synchronized(ref + passages), spectra.synchronized(np.zeros(4)), atol=1e-12
    )
    # the unsynchronised reference does not depend on phases at all
    np.testing.assert_array_equal(
        frozen.unsynchronized_mean_square_pa2(), spectra.unsynchronized_mean_square_pa2()
    )


def test_shift_is_the_phase_identity_and_batches_match(spectra):
    """Elsewhere each rotor's harmonic n is multiplied by exp(i n wrap(Delta Psi_i -
    Delta Psi^0_i)) (paper eq. 1-2 applied to the simulated field); a batch equals the
    candidates one by one, and select() keeps the reference phases."""
    ref = np.radians([0.0, 40.0, -25.0, 70.0])
    frozen = frozen_spectra(spectra, ref)
    rng = np.random.default_rng(1)
    batch = rng.uniform(-np.pi, np.pi, size=(5, 4))
    shift = np.mod(batch - ref + np.pi / B, 2 * np.pi / B) - np.pi / B
    np.testing.assert_allclose(
        frozen.mean_square_pa2(batch), spectra.mean_square_pa2(shift), rtol=1e-12
    )
    one = np.stack([frozen.mean_square_pa2(p) for p in batch])
    np.testing.assert_allclose(frozen.mean_square_pa2(batch), one, rtol=1e-12)
    sub = frozen.select(np.array([0, 3, 5]))
    assert isinstance(sub, FrozenSpectra)
    np.testing.assert_allclose(
        sub.mean_square_pa2(batch), frozen.mean_square_pa2(batch)[:, [0, 3, 5]], rtol=1e-12
    )


def test_phase_distance_ignores_common_advances_and_passages(spectra):
    """The distance from the simulated phases: 0 at Delta Psi^0, at Delta Psi^0 + c for every
    rotor (a common advance) and at whole blade passages; |d| for one rotor moved by d."""
    ref = np.radians([0.0, 40.0, -25.0, 70.0])
    frozen = frozen_spectra(spectra, ref)
    assert frozen.phase_distance_deg(ref) == pytest.approx(0.0, abs=1e-12)
    assert frozen.phase_distance_deg(ref + 0.3) == pytest.approx(0.0, abs=1e-9)
    assert frozen.phase_distance_deg(ref + np.array([0, np.pi, 0, -np.pi])) == pytest.approx(
        0.0, abs=1e-9
    )
    moved = ref + np.radians([0.0, 0.0, 12.5, 0.0])
    assert frozen.phase_distance_deg(moved) == pytest.approx(12.5)
    assert frozen.phase_distance_deg(np.stack([ref, moved])).shape == (2,)
    with pytest.raises(ValueError, match="4 finite"):
        FrozenSpectra(spectra.spectra, spectra.harmonics, 300.0, spectra.observers_m, B)
