"""Multi-fidelity sbo (``method="mfsbo"``) on a synthetic two-fidelity problem whose optimum is
known: high = low + a smooth periodic discrepancy that moves the optimum away from the
low-fidelity one (Kennedy & O'Hagan's autoregressive form with rho = 1)."""

from __future__ import annotations

import numpy as np
import pytest
from optimizer_support import PERIOD, run_3d

from optimizer import minimize
from optimizer.mfsbo import DEFAULTS, DiscrepancyGP

#: lighter inner searches for the tests that check bookkeeping, not convergence
QUICK = {"low_maxiter": 30, "de_maxiter": 15, "de_popsize": 8, "gp_restarts": 1}


def low(X):
    u = np.radians(np.asarray(X, float)) * (360.0 / PERIOD)
    return np.sum(1.0 - np.cos(u - 0.3), axis=-1)


def discrepancy(X):
    u = np.radians(np.asarray(X, float)) * (360.0 / PERIOD)
    return 0.8 * np.sin(u[..., 0] + 1.0) * np.cos(u[..., 1] - 0.5) + 0.5 * np.cos(u[..., 2] + 0.7)


def high(X):
    return low(X) + discrepancy(X)


@pytest.fixture(scope="module")
def reference():
    """The optimum: a 48^3 grid over the torus, then a Hooke-Jeeves polish of its best point."""
    from optimizer.pattern import hooke_jeeves

    g = (np.arange(48) / 48 - 0.5) * PERIOD
    X = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    f = high(X)
    x0 = X[np.argmin(f)]
    _, f_best, _ = hooke_jeeves(high, x0, period=PERIOD, step=2.0, min_step=1e-7, max_evals=5000)
    return min(float(f_best), float(f.min()))


@pytest.mark.slow
def test_mfsbo_with_15_high_evaluations_beats_sbo_on_high_alone(reference):
    # the low-fidelity optimum alone leaves a clear gap: the discrepancy moves the optimum
    x_low = np.full((1, 3), np.degrees(0.3) * PERIOD / 360.0)
    assert high(x_low)[0] - reference > 0.15
    gaps_mf, gaps_sbo = [], []
    for seed in range(5):
        mf = run_3d(high, "mfsbo", 15, seed, low_fidelity=low)
        sb = run_3d(high, "sbo", 15, seed)
        assert mf.nfev == 15 and sb.nfev == 15
        gaps_mf.append(mf.fun - reference)
        gaps_sbo.append(sb.fun - reference)
    assert all(a < b for a, b in zip(gaps_mf, gaps_sbo, strict=True)), (gaps_mf, gaps_sbo)
    assert np.median(gaps_mf) < 0.01, gaps_mf


def test_mfsbo_history_is_tagged_and_repeatable():
    kw = dict(batch_size=2, low_fidelity=low, options=QUICK)
    a, b = run_3d(high, "mfsbo", 6, 3, **kw), run_3d(high, "mfsbo", 6, 3, **kw)
    np.testing.assert_array_equal(a.history.x_deg, b.history.x_deg)
    h = a.history
    assert len(h) == 6 and a.nfev == 6 and h.fidelity == ["high"] * 6
    assert h.kind[0] == "low_optimum" and set(h.kind[2:]) == {"infill"}
    # the recorded low-fidelity value is the model's value at the point
    np.testing.assert_allclose(h.low_fun, low(h.x_deg), rtol=0, atol=1e-12)
    # the first point is the low-fidelity optimum
    np.testing.assert_allclose(low(h.x_deg[:1])[0], 0.0, atol=1e-6)
    d = a.to_dict()
    assert d["history"]["fidelity"] == ["high"] * 6 and len(d["history"]["low_fun"]) == 6
    assert a.history.iterations[-1]["nfev_low"] > 500
    assert "rho" in a.history.iterations[-1]["kernel"]


def test_mfsbo_follows_a_low_fidelity_model_that_changes():
    """The low model may be rebuilt between iterations (the frozen-interaction case): mfsbo
    re-evaluates it at every high point, so a low model that becomes exact at the incumbent is
    used as such."""
    seen = []

    def fun(X):
        seen.extend(np.atleast_2d(X).tolist())
        return high(X)

    def adaptive_low(X):
        if not seen:
            return low(X)
        best = min(seen, key=lambda x: high(np.array([x]))[0])
        return low(X) + discrepancy(np.array([best]))[0]  # exact at the incumbent

    res = run_3d(fun, "mfsbo", 8, 0, low_fidelity=adaptive_low, options=QUICK)
    np.testing.assert_allclose(res.history.low_fun[1], res.history.pred_mean[1], atol=0.5)
    assert res.status == "budget"


def test_mfsbo_input_errors():
    with pytest.raises(ValueError, match="low_fidelity"):
        minimize(fun_batch=high, n_vars=3, method="mfsbo", budget=4)
    with pytest.raises(ValueError, match="low_fidelity"):
        minimize(fun_batch=high, n_vars=3, method="sbo", budget=4, low_fidelity=low)
    with pytest.raises(ValueError, match="unknown mfsbo option"):
        minimize(
            fun_batch=high,
            n_vars=3,
            method="mfsbo",
            budget=4,
            low_fidelity=low,
            options={"nope": 1},
        )
    with pytest.raises(ValueError, match="non-finite"):
        minimize(
            fun_batch=high,
            n_vars=3,
            method="mfsbo",
            budget=4,
            low_fidelity=lambda X: np.full(len(X), np.nan),
        )


def test_discrepancy_gp_likelihood_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    gp = DiscrepancyGP(3, DEFAULTS, 1.0, 0.0)
    U, h, r = rng.random((8, 3)) - 0.5, rng.normal(size=8), rng.normal(size=8)
    theta = np.array([0.2, -0.5, 0.1, 0.3, np.log(1e-3)])
    _, grad = gp._nll(theta, U, h, r)
    eps = 1e-6
    num = [
        (gp._nll(theta + e, U, h, r)[0] - gp._nll(theta - e, U, h, r)[0]) / (2 * eps)
        for e in np.eye(5) * eps
    ]
    np.testing.assert_allclose(grad, num, rtol=1e-5, atol=1e-7)


def test_discrepancy_gp_interpolates_and_recovers_rho():
    """With high = 2 low + 1 exactly, the posterior mean at new points is the truth (rho and
    the offset are learned by the linear part of the kernel)."""
    rng = np.random.default_rng(0)
    U = rng.random((12, 2)) - 0.5
    lo = np.sin(2 * np.pi * U[:, 0]) + np.cos(2 * np.pi * U[:, 1])
    gp = DiscrepancyGP(2, DEFAULTS, 1.0, 0.0)
    gp.fit(U, 2 * lo + 1, lo, rng, optimize=True)
    Uc = rng.random((5, 2)) - 0.5
    lc = np.sin(2 * np.pi * Uc[:, 0]) + np.cos(2 * np.pi * Uc[:, 1])
    m, s = gp.predict(Uc, lc)
    np.testing.assert_allclose(m, 2 * lc + 1, atol=0.05)
    assert gp.summary()["rho"] == pytest.approx(2.0, abs=0.05)
