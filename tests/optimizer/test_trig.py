"""The trigonometric regression (optimizer.trig) and sbo's ``components`` mode."""

from __future__ import annotations

import numpy as np
import pytest
from optimizer_support import PERIOD, run_3d

from optimizer import minimize
from optimizer.trig import TrigRegression, trig_features


def _phasor_energies(n_vars, n_obs, order, seed):
    """c_j(u) = sum_{m<=order} |sum_r a_jmr exp(2 pi i m u_r)|^2 (u_0 = 0): observers j of n+1
    oscillators with harmonics up to ``order``, u in periods. Returns c: (k, n) -> (k, n_obs)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n_obs, order, n_vars + 1)) + 1j * rng.normal(
        size=(n_obs, order, n_vars + 1)
    )
    a /= np.arange(1, order + 1)[None, :, None] ** 2  # energy falls with the harmonic

    def c(U):
        u = np.concatenate([np.zeros((len(U), 1)), np.atleast_2d(U)], axis=1)
        m = np.arange(1, order + 1)
        e = np.exp(2j * np.pi * m[None, :, None] * u[:, None, :])  # (k, order, n + 1)
        return np.sum(np.abs(np.einsum("kmr,jmr->kjm", e, a)) ** 2, axis=2)

    return c


def test_trig_features_count_and_periodicity():
    """1 + 2 P M features (P = n (n + 1) / 2 pairwise differences), period 1 in every variable."""
    rng = np.random.default_rng(0)
    U = rng.uniform(-0.5, 0.5, (7, 3))
    F = trig_features(U, 2)
    assert F.shape == (7, 1 + 2 * 6 * 2)
    np.testing.assert_allclose(trig_features(U + np.array([1.0, -2.0, 3.0]), 2), F, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_trig_regression_recovers_phasor_energies_exactly(order):
    """|sum_r a_r e^{2 pi i m u_r}|^2 = sum |a_r|^2 + 2 sum_{r<s} Re(a_r a_s* e^{2 pi i m (u_r -
    u_s)}) lies in the span of the order-M features: fitted on more points than features, the
    regression (no ridge) reproduces it at new points to round-off (relative 1e-8)."""
    n = 3
    c = _phasor_energies(n, n_obs=4, order=order, seed=order)
    rng = np.random.default_rng(10 + order)
    n_feat = 1 + 2 * 6 * order
    U, V = rng.uniform(-0.5, 0.5, (2 * n_feat, n)), rng.uniform(-0.5, 0.5, (50, n))
    reg = TrigRegression(order, ridge=0.0).fit(U, c(U))
    want = c(V)
    assert np.max(np.abs(reg.predict(V) - want)) < 1e-8 * np.max(want)


def test_trig_regression_of_too_low_an_order_does_not_recover_them():
    """The same energies with harmonics up to 2 are not in the order-1 span: the order-1 fit
    leaves a visible error (the identity above is order by order)."""
    c = _phasor_energies(3, n_obs=4, order=2, seed=2)
    rng = np.random.default_rng(5)
    U, V = rng.uniform(-0.5, 0.5, (80, 3)), rng.uniform(-0.5, 0.5, (50, 3))
    want = c(V)
    assert np.max(np.abs(TrigRegression(1).fit(U, c(U)).predict(V) - want)) > 1e-3 * np.max(want)


def _mean_log_problem(seed):
    c = _phasor_energies(3, n_obs=6, order=2, seed=seed)

    def comp(X):
        return c(np.atleast_2d(X) / PERIOD) + 1e-3

    def f(X):
        return np.mean(10.0 * np.log10(comp(X)), axis=1)

    ref = minimize(fun_batch=f, n_vars=3, period_deg=PERIOD, method="direct", budget=20000)
    return f, comp, ref.fun


@pytest.mark.parametrize("seed", [0, 1])
def test_sbo_components_reaches_the_optimum_of_a_mean_log_energy_problem(seed):
    """f = mean_j 10 log10 c_j with c_j phasor energies (harmonics 1, 2): once the order-2 fit
    of the c_j is exact (25 features) the model's minimiser is f's, so 40 evaluations come
    within 0.01 dB of a 20,000-evaluation direct search (or below it; the resolution is set by
    the repeat radius of 1e-3 period below which a model minimiser counts as a known point);
    repeatable."""
    f, comp, f_min = _mean_log_problem(seed)
    opts = {"components": comp, "y_log_scale": 10.0, "components_order": 2}
    res = run_3d(f, "sbo", 40, seed, options=opts)
    assert res.nfev == 40 and res.status == "budget"
    assert res.fun - f_min < 0.01, (res.fun, f_min)
    again = run_3d(f, "sbo", 40, seed, options=opts)
    np.testing.assert_array_equal(res.history.x_deg, again.history.x_deg)
    assert {r["model"] for r in res.history.iterations} == {"components"}


def test_sbo_components_option_errors():
    f, comp, _ = _mean_log_problem(0)
    with pytest.raises(ValueError, match="y_log_scale"):
        run_3d(f, "sbo", 20, 0, options={"components": comp})
    with pytest.raises(ValueError, match="constraint"):
        run_3d(
            f,
            "sbo",
            20,
            0,
            constraint_batch=lambda X: np.zeros(len(X)),
            options={"components": comp, "y_log_scale": 10.0},
        )
    with pytest.raises(ValueError, match="components must return"):
        run_3d(f, "sbo", 20, 0, options={"components": lambda X: -comp(X), "y_log_scale": 10.0})
