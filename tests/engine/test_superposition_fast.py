"""The batched phase evaluation of RotorSpectra (blocked GEMM, features by running products,
the fused sector mean) against the phase identity it evaluates, paper eq. 1-2:
ms(x) = sum_n 2 |sum_i P_{i,n}(x) exp(i n Delta Psi_i)|^2, and SPL mean = mean of
10 log10(ms / p_ref^2) (eq. 5, 12)."""

from __future__ import annotations

import numpy as np
import pytest

from engine.acoustics import superposition
from engine.acoustics.metrics import mean_db, spl_db
from engine.acoustics.superposition import RotorSpectra

U = np.finfo(float).eps / 2  # unit round-off


def _spectra(harmonics, n_rotors=6, n_obs=233, scale=1e-2, seed=0) -> RotorSpectra:
    rng = np.random.default_rng(seed)
    shape = (n_rotors, n_obs, len(harmonics))
    p = scale * (rng.normal(size=shape) + 1j * rng.normal(size=shape))
    return RotorSpectra(p, np.asarray(harmonics), 300.0, rng.normal(size=(n_obs, 3)), 2)


def _direct_ms(rs: RotorSpectra, phases: np.ndarray) -> np.ndarray:
    """Eq. 1-2 term by term: exp(i n D) from np.exp of each product n D (no recurrence)."""
    fac = np.exp(1j * phases[:, :, None] * rs.harmonics[None, None, :])  # (k, rot, h)
    total = np.einsum("kih,ioh->koh", fac, rs.spectra)
    return 2.0 * (np.abs(total) ** 2).sum(-1)


@pytest.mark.parametrize("harmonics", [np.arange(2, 21, 2), np.array([3, 5, 11]), np.array([4])])
def test_mean_square_matches_phase_identity(harmonics):
    """mean_square_pa2 = eq. 1-2 for consecutive, irregular (gcd 1, steps 2 and 6) and single
    harmonics, over more candidates than one block, within the forward error bound of a
    K-term dot product whose features carry n_max/g running-product ulps:
    |d ms| <= (K + 4 n_max) u sum_k |W_k| (W the quadratic form's rows, |features| <= 1)."""
    rs = _spectra(harmonics)
    rng = np.random.default_rng(1)
    phases = rng.uniform(-np.pi, np.pi, (superposition._BLOCK_CANDIDATES * 2 + 37, rs.n_rotors))
    got = rs.mean_square_pa2(phases)
    want = _direct_ms(rs, phases)
    w = rs._quadratic_form(0.0)
    bound = (w.shape[0] + 4 * int(harmonics.max())) * U * np.abs(w).sum(axis=0)
    assert got.shape == want.shape
    assert np.all(np.abs(got - want) <= bound)


def test_fused_sector_mean_equals_mean_of_spl():
    """mean_spl_db = mean_db(spl_db(mean_square_pa2)) (eq. 5, 12) to round-off: both sum n
    levels of magnitude <= L (error <= n u L each way) and the grouped logarithms add
    G u / ln 10 per group, so |d| <= 2 n u L + 10 G u / ln 10 dB."""
    rs = _spectra(np.arange(2, 21, 2))
    rng = np.random.default_rng(2)
    phases = rng.uniform(-np.pi, np.pi, (700, rs.n_rotors))
    levels = spl_db(rs.mean_square_pa2(phases))
    want = mean_db(levels, axis=-1)
    got = rs.mean_spl_db(phases)
    n, big = rs.n_observers, float(np.abs(levels).max())
    bound = 2 * n * U * big + 10 * superposition._LOG_GROUP * U / np.log(10)
    assert got.shape == (700,)
    assert np.max(np.abs(got - want)) <= bound
    # jitter and leading batch dimensions pass through
    got_j = rs.mean_spl_db(phases.reshape(7, 100, -1), jitter_rad=0.1)
    want_j = mean_db(spl_db(rs.mean_square_pa2(phases, jitter_rad=0.1)), axis=-1)
    assert np.max(np.abs(got_j.reshape(-1) - want_j)) <= bound


def test_fused_sector_mean_outside_the_grouped_range():
    """Mean squares beyond 1e31 Pa^2 (a product of 10 would overflow) and exact zeros (the
    1e-30 Pa^2 floor of spl_db) still give the mean of the SPL: the rows fall back to one
    logarithm per observer."""
    rs = _spectra(np.arange(2, 9, 2), scale=1e16)
    phases = np.random.default_rng(3).uniform(-np.pi, np.pi, (20, rs.n_rotors))
    want = mean_db(spl_db(rs.mean_square_pa2(phases)), axis=-1)
    got = rs.mean_spl_db(phases)
    assert np.all(np.isfinite(got))
    assert np.max(np.abs(got - want)) <= 1e-10 * np.abs(want).max()
    silent = RotorSpectra(
        np.zeros((2, 15, 2), complex), np.array([2, 4]), 300.0, np.zeros((15, 3)), 2
    )
    assert np.allclose(silent.mean_spl_db(np.zeros((3, 2))), spl_db(np.array(1e-30)), atol=1e-12)
