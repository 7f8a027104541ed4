"""Tests of the generic optimiser (``optimizer`` package): no acoustics involved."""

from __future__ import annotations

import math

import numpy as np
import pytest
from optimizer_support import (
    PERIOD,
    assert_kernel_gradient_matches_finite_difference,
    run_3d,
)
from sklearn.gaussian_process.kernels import Matern

from optimizer import OptimizationCancelled, minimize, periodic_distance, wrap_periodic
from optimizer.kernel import PeriodicMatern52
from optimizer.pattern import hooke_jeeves
from optimizer.sbo import log_expected_improvement


def periodic_rastrigin(n, ripples=3, centre=None):
    """Periodic Rastrigin: sum_d [4 sin^2(pi v_d) + 1 - cos(2 pi m v_d)], v = (x - c)/P.

    The quadratic bowl of Rastrigin is replaced by its periodic analogue 4 sin^2(pi v) (the
    squared chord); the cosine ripple keeps m local minima per variable. Global minimum 0 at
    x = c; maximum below n * (4 + 2).
    """
    c = np.linspace(-70.0, 55.0, n) if centre is None else np.asarray(centre, float)

    def f(X):
        v = (np.atleast_2d(X) - c) / PERIOD
        return np.sum(4.0 * np.sin(np.pi * v) ** 2 + 1.0 - np.cos(2 * np.pi * ripples * v), axis=-1)

    return f, c


def periodic_ackley(n, centre=None):
    """Periodic Ackley: Ackley's function of the chord vector s_d = 2 sin(pi v_d) (scaled by 2)
    with a 2-per-period cosine term; global minimum 0 at x = c."""
    c = np.linspace(-60.0, 40.0, n) if centre is None else np.asarray(centre, float)

    def f(X):
        v = (np.atleast_2d(X) - c) / PERIOD
        s = 4.0 * np.sin(np.pi * v)
        return (
            -20.0 * np.exp(-0.2 * np.sqrt(np.mean(s * s, axis=-1)))
            - np.exp(np.mean(np.cos(4 * np.pi * v), axis=-1))
            + 20.0
            + math.e
        )

    return f, c


def _range(f, n):
    X = np.random.default_rng(123).uniform(-PERIOD / 2, PERIOD / 2, (200_000, n))
    return float(f(X).max())  # the minimum is 0


# ----------------------------------------------------------------------------- building blocks
def test_wrap_periodic_interval():
    """wrap(x) lies in [-P/2, P/2) and differs from x by a whole number of periods."""
    x = np.array([-90.0, 90.0, 270.0, -270.0, 89.999, -450.0, 1e-17, 179.9])
    w = wrap_periodic(x, PERIOD)
    assert np.all(w >= -90.0) and np.all(w < 90.0)
    assert np.allclose(np.round((x - w) / PERIOD), (x - w) / PERIOD)
    assert w[1] == -90.0 and w[0] == -90.0
    assert periodic_distance([-0.49], [0.49]) == pytest.approx(0.02)


def test_periodic_matern_equals_matern_on_embedding():
    """PeriodicMatern52 == sklearn Matern(nu=2.5) on the (cos 2 pi u, sin 2 pi u) embedding with
    the same length scale for a variable's cos and sin coordinate."""
    rng = np.random.default_rng(0)
    U, V = rng.uniform(-0.5, 0.5, (7, 3)), rng.uniform(-0.5, 0.5, (5, 3))
    ls = np.array([0.3, 1.2, 0.7])

    def emb(X):
        return np.concatenate([np.cos(2 * np.pi * X), np.sin(2 * np.pi * X)], axis=1)

    ref = Matern(length_scale=np.concatenate([ls, ls]), nu=2.5)(emb(U), emb(V))
    assert np.allclose(PeriodicMatern52(ls)(U, V), ref, atol=1e-12)
    # periodic: shifting a variable by one period changes nothing
    assert np.allclose(PeriodicMatern52(ls)(U + np.array([1.0, -2.0, 0.0]), V), ref, atol=1e-12)


def test_periodic_matern_gradient_matches_finite_difference():
    """The analytic d K / d log l_d (module docstring) against central differences."""
    rng = np.random.default_rng(1)
    U = rng.uniform(-0.5, 0.5, (6, 2))
    assert_kernel_gradient_matches_finite_difference(PeriodicMatern52(np.array([0.4, 0.9])), U)


def test_log_expected_improvement_matches_closed_form_and_tail():
    """log EI equals log(sigma (z Phi(z) + phi(z))) where that is representable, and stays
    finite and decreasing far in the tail where EI underflows."""
    from scipy.stats import norm

    mean = np.linspace(-3.0, 8.0, 50)
    sigma = np.full(50, 0.7)
    z = (0.0 - mean) / sigma
    direct = np.log(sigma * (z * norm.cdf(z) + norm.pdf(z)))
    assert np.allclose(log_expected_improvement(mean, sigma, 0.0), direct, rtol=1e-9)
    far = log_expected_improvement(np.array([1e2, 1e3, 1e5, 1e8]), np.ones(4), 0.0)
    assert np.all(np.isfinite(far)) and np.all(np.diff(far) < 0)


def test_hooke_jeeves_across_the_wrap():
    """The pattern search reaches a minimum that lies across the periodic boundary."""
    c = np.array([0.49, -0.47])

    def f(U):
        return np.sum(np.sin(np.pi * (U - c)) ** 2, axis=-1)

    x, fx, nev = hooke_jeeves(
        f, np.array([-0.4, 0.4]), period=1.0, step=0.05, min_step=1e-7, max_evals=2000
    )
    assert periodic_distance(x, c) < 1e-5
    assert np.all(x >= -0.5) and np.all(x < 0.5) and nev <= 2000


# ----------------------------------------------------------------------------- sbo accuracy
@pytest.mark.parametrize("name,n", [("rastrigin", 3), ("rastrigin", 5), ("ackley", 2)])
def test_sbo_reaches_global_minimum_within_one_percent(name, n):
    """On a periodic test function with a known global minimum, sbo comes within 1 %
    of the function's range in at most 60 evaluations."""
    f, c = periodic_rastrigin(n) if name == "rastrigin" else periodic_ackley(n)
    res = minimize(fun_batch=f, n_vars=n, period_deg=PERIOD, method="sbo", budget=60, seed=0)
    assert res.nfev <= 60 and res.success
    assert res.fun <= 0.01 * _range(f, n)
    assert res.fun == pytest.approx(float(f(res.x)[0]))


def test_methods_rank_as_expected_on_rastrigin():
    """direct (many evaluations) finds the exact minimum; rcga beats random search at the same
    budget; all results are wrapped into range."""
    f, c = periodic_rastrigin(3)
    rd = minimize(fun_batch=f, n_vars=3, period_deg=PERIOD, method="direct", budget=6000, seed=0)
    assert rd.fun < 1e-8 and periodic_distance(rd.x, c, PERIOD) < 1e-3
    rg = minimize(fun_batch=f, n_vars=3, period_deg=PERIOD, method="rcga", budget=600, seed=0)
    rr = minimize(fun_batch=f, n_vars=3, period_deg=PERIOD, method="random", budget=600, seed=0)
    assert rg.fun < rr.fun and rg.fun < 0.05
    for r in (rd, rg, rr):
        assert np.all(r.x >= -90.0) and np.all(r.x < 90.0)


# ----------------------------------------------------------------------------- behaviour
def test_result_wrapped_when_minimum_sits_on_the_boundary():
    """A minimum at -90 deg (== +90) is reported wrapped into [-90, 90)."""
    f, c = periodic_rastrigin(2, centre=[-90.0, 89.0])
    res = minimize(fun_batch=f, n_vars=2, period_deg=PERIOD, method="sbo", budget=40, seed=3)
    assert np.all(res.x >= -90.0) and np.all(res.x < 90.0)
    assert periodic_distance(res.x, c, PERIOD) < 2.0
    hx = res.history.x_deg
    assert np.all(hx >= -90.0) and np.all(hx < 90.0)


@pytest.mark.parametrize(
    "method,kw", [("sbo", {"batch_size": 3}), ("rcga", {}), ("direct", {}), ("random", {})]
)
def test_same_seed_repeats_history_exactly(method, kw):
    """A second run with the same seed repeats the history exactly; another seed
    does not."""
    f, _ = periodic_rastrigin(2)
    budget = 30 if method == "sbo" else 200
    runs = [
        minimize(
            fun_batch=f, n_vars=2, period_deg=PERIOD, method=method, budget=budget, seed=s, **kw
        )
        for s in (7, 7, 8)
    ]
    h = [r.history.to_dict() for r in runs]
    assert h[0] == h[1]
    assert h[0]["x_deg"] != h[2]["x_deg"]
    assert np.array_equal(runs[0].x, runs[1].x)


def test_scalar_fun_and_fun_batch_agree():
    """The scalar path (fun) and the batch path (fun_batch) give the same run."""
    f, _ = periodic_rastrigin(2)
    a = minimize(
        lambda x: float(f(x)[0]), n_vars=2, period_deg=PERIOD, method="rcga", budget=100, seed=1
    )
    b = minimize(fun_batch=f, n_vars=2, period_deg=PERIOD, method="rcga", budget=100, seed=1)
    assert a.history.to_dict() == b.history.to_dict()


def test_sbo_history_records_surrogate_and_kernel():
    """Every infill evaluation carries the surrogate mean/sigma at the chosen point; DoE points
    carry none; each iteration records the kernel hyper-parameters; batches have q points."""
    f, _ = periodic_rastrigin(3)
    q = 2
    res = minimize(
        fun_batch=f, n_vars=3, period_deg=PERIOD, method="sbo", budget=30, seed=0, batch_size=q
    )
    h = res.history
    kind = np.array(h.kind)
    assert len(h) == res.nfev == 30
    assert np.sum(kind == "doe") == 10
    infill = kind == "infill"
    assert np.all(np.isfinite(h.pred_mean[infill])) and np.all(h.pred_sigma[infill] > 0)
    assert np.all(np.isnan(h.pred_mean[~infill]))
    its = h.iteration[infill]
    assert np.all(np.bincount(its)[1:] == q)
    rec = h.iterations[0]
    assert len(rec["kernel"]["length_scale"]) == 3 and rec["kernel"]["amplitude"] > 0
    assert np.all(np.diff(h.best_so_far) <= 0)
    # the surrogate's prediction at later infill points should be informative: error below the
    # spread of the objective
    err = np.abs(h.pred_mean[infill] - h.fun[infill])
    assert np.median(err) < 0.25 * np.ptp(h.fun)


@pytest.mark.parametrize(
    "method,budget", [("sbo", 50), ("rcga", 600), ("direct", 6000), ("random", 600)]
)
def test_constraint_respected(method, budget):
    """g(x) <= 0 excludes the unconstrained minimum; the result is feasible and close to the
    analytic constrained minimum f* = 0.5 (on |chord(v_1)|^2 = 0.5, v_2 = 0)."""
    c = np.array([36.0, -18.0])

    def chord2(X):
        return 4.0 * np.sin(np.pi * (np.atleast_2d(X) - c) / PERIOD) ** 2

    def f(X):
        return chord2(X).sum(axis=-1)

    def g(X):
        return 0.5 - chord2(X)[:, 0]

    res = minimize(
        fun_batch=f,
        constraint_batch=g,
        n_vars=2,
        period_deg=PERIOD,
        method=method,
        budget=budget,
        seed=0,
    )
    assert res.feasible and res.success and res.constraint <= 0.0
    assert float(g(res.x)[0]) <= 0.0
    tol = {"sbo": 0.05, "rcga": 0.05, "direct": 1e-3, "random": 0.3}[method]
    assert 0.5 - 1e-9 <= res.fun <= 0.5 + tol
    assert res.history.constraint is not None and len(res.history.constraint) == res.nfev


def test_infeasible_problem_reports_failure():
    """When no evaluated point is feasible, success is False and the message says so."""
    res = minimize(
        fun_batch=lambda X: np.zeros(len(X)),
        constraint_batch=lambda X: np.ones(len(X)),
        n_vars=2,
        period_deg=PERIOD,
        method="random",
        budget=20,
        seed=0,
    )
    assert not res.success and not res.feasible and res.status == "infeasible"
    assert "no feasible" in res.message


def test_callback_progress_and_cancel_by_return_value():
    """The callback sees increasing evaluation counts and fraction done; returning True stops
    the run with status 'cancelled' and the best point so far."""
    f, _ = periodic_rastrigin(2)
    seen = []

    def cb(p):
        seen.append((p.nfev, p.fraction_done, p.best_fun))
        return p.nfev >= 15

    res = minimize(
        fun_batch=f, n_vars=2, period_deg=PERIOD, method="sbo", budget=40, seed=0, callback=cb
    )
    assert res.status == "cancelled" and not res.success
    assert 15 <= res.nfev < 17
    n = [s[0] for s in seen]
    assert n == sorted(n) and seen[-1][1] == pytest.approx(res.nfev / 40)
    assert np.all(np.diff([s[2] for s in seen]) <= 0)
    assert res.fun == pytest.approx(min(res.history.fun))


@pytest.mark.parametrize("method", ["sbo", "rcga", "direct", "random"])
def test_cancel_by_exception(method):
    """Raising OptimizationCancelled in the callback stops every method cleanly."""
    f, _ = periodic_rastrigin(2)

    def cb(p):
        if p.nfev >= 12:
            raise OptimizationCancelled("user pressed stop")

    res = minimize(
        fun_batch=f, n_vars=2, period_deg=PERIOD, method=method, budget=500, seed=0, callback=cb
    )
    assert res.status == "cancelled" and "user pressed stop" in res.message
    assert res.nfev < 500 and np.all(np.isfinite(res.x))


def test_full_budget_progress_reaches_one():
    f, _ = periodic_rastrigin(2)
    last = {}
    res = minimize(
        fun_batch=f,
        n_vars=2,
        period_deg=PERIOD,
        method="rcga",
        budget=97,
        seed=0,
        callback=lambda p: last.update(frac=p.fraction_done),
    )
    assert res.nfev == 97 and last["frac"] == 1.0 and res.status == "budget"


def test_ei_threshold_stops_early_on_an_easy_function():
    """On a smooth unimodal function the expected-improvement test ends the run before the
    budget, with status 'converged'."""
    res = minimize(
        fun_batch=lambda X: np.sum(1 - np.cos(np.radians(2 * X)), axis=-1),
        n_vars=1,
        period_deg=PERIOD,
        method="sbo",
        budget=60,
        seed=0,
        options={"ei_tol": 1e-6},
    )
    assert res.status == "converged" and res.nfev < 60 and abs(res.x[0]) < 1.0


def test_lcb_and_constant_liar_options_run():
    f, _ = periodic_rastrigin(2)
    res = minimize(
        fun_batch=f,
        n_vars=2,
        period_deg=PERIOD,
        method="sbo",
        budget=30,
        seed=0,
        batch_size=2,
        options={"acquisition": "lcb", "batch_strategy": "constant_liar"},
    )
    assert res.nfev == 30 and res.fun < 0.05 * _range(f, 2)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"method": "bogus"}, "unknown method"),
        ({"n_vars": 0}, "n_vars"),
        ({"period_deg": -1.0}, "period_deg"),
        ({"budget": 0}, "budget"),
        ({"batch_size": 0}, "batch_size"),
        ({"options": {"nonsense": 1}}, "unknown sbo option"),
    ],
)
def test_bad_input_gives_clear_errors(kwargs, match):
    base = dict(fun_batch=lambda X: np.zeros(len(X)), n_vars=2, period_deg=PERIOD, budget=5)
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        minimize(**base)


def test_non_finite_objective_is_an_error():
    with pytest.raises(ValueError, match="non-finite"):
        minimize(lambda x: float("nan"), n_vars=2, period_deg=PERIOD, budget=5)


# ----------------------------------------------------------------------------- structured sbo
def test_pairwise_fourier_is_the_trigonometric_feature_product():
    """PairwiseFourier == sum_m w_m / P Phi_m(U) Phi_m(V)^T with Phi_m the cos/sin of m times the
    variables and their pairwise differences (2 pi units); its gradient in log w_m is the order-m
    term, and a shift by whole periods changes nothing."""
    from optimizer.kernel import PairwiseFourier

    rng = np.random.default_rng(2)
    U, V = rng.uniform(-0.5, 0.5, (6, 3)), rng.uniform(-0.5, 0.5, (4, 3))
    w = np.array([0.8, 0.05])

    def phi(X, m):
        d = [X[:, 0], X[:, 1], X[:, 2], X[:, 0] - X[:, 1], X[:, 0] - X[:, 2], X[:, 1] - X[:, 2]]
        a = 2 * np.pi * m * np.stack(d, axis=1)
        return np.concatenate([np.cos(a), np.sin(a)], axis=1)

    ref = sum(w[m - 1] / 6 * phi(U, m) @ phi(V, m).T for m in (1, 2))
    k = PairwiseFourier(w)
    assert np.allclose(k(U, V), ref, atol=1e-12)
    assert np.allclose(k(U + np.array([1.0, -3.0, 2.0]), V), ref, atol=1e-12)
    assert np.allclose(np.diag(k(U)), k.diag(U)) and np.allclose(k.diag(U), w.sum())
    assert_kernel_gradient_matches_finite_difference(k, U)


@pytest.mark.parametrize("fourier_order", [0, 2])
def test_sbo_posterior_equals_sklearn_prediction(fourier_order):
    """sbo's own posterior (its normalisation, no private scikit-learn attributes) gives the mean
    and standard deviation of scikit-learn's normalised GaussianProcessRegressor with the same
    fitted kernel."""
    from sklearn.gaussian_process import GaussianProcessRegressor

    from optimizer.sbo import DEFAULTS, _fit_gp, _make_kernel

    rng = np.random.default_rng(3)
    U, Ut = rng.uniform(-0.5, 0.5, (25, 3)), rng.uniform(-0.5, 0.5, (9, 3))
    y = 50.0 + 3.0 * np.cos(2 * np.pi * (U[:, 0] - U[:, 1])) + np.sin(2 * np.pi * U[:, 2])
    opts = {**DEFAULTS, "fourier_order": fourier_order}
    post = _fit_gp(U, y, _make_kernel(3, opts), restarts=0, seed=0)
    ref = GaussianProcessRegressor(
        kernel=post.gp.kernel_, alpha=1e-10, normalize_y=True, optimizer=None
    ).fit(U, y)
    m_ref, s_ref = ref.predict(Ut, return_std=True)
    m, s = post.predict(Ut)
    assert np.allclose(m, m_ref, rtol=0, atol=1e-8)
    assert np.allclose(s, s_ref, rtol=1e-6, atol=1e-8)
    assert post.y_mean == pytest.approx(np.mean(y)) and post.y_std == pytest.approx(np.std(y))


def test_sbo_caps_blas_threads_during_the_run():
    """Inside an sbo run the BLAS pools are limited to ``blas_threads`` (default 1); the cap is
    lifted afterwards."""
    from threadpoolctl import threadpool_info

    def blas_threads():
        return [p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"]

    if not blas_threads():
        pytest.skip("no BLAS pool visible to threadpoolctl")
    seen = []

    def f(X):
        seen.append(max(blas_threads()))
        return np.sum(np.sin(np.pi * X / PERIOD) ** 2, axis=-1)

    minimize(fun_batch=f, n_vars=2, period_deg=PERIOD, method="sbo", budget=12, seed=0)
    assert seen and max(seen) == 1
    minimize(
        fun_batch=f,
        n_vars=2,
        period_deg=PERIOD,
        method="sbo",
        budget=12,
        seed=0,
        options={"blas_threads": 2},
    )
    assert max(seen[-2:]) <= 2


def _log_phasor_problem(n_osc, seed):
    """f = 10 log10(q) with q a positive Hermitian form in the unit phasors of n_osc oscillators
    (the first fixed at phase 0), plus a small second harmonic: the structure PairwiseFourier
    and y_log_scale describe. Returns f over the n_osc - 1 free phases (degrees, period PERIOD)
    and its minimum found by a dense direct search."""
    rng = np.random.default_rng(seed)
    a1 = rng.normal(size=n_osc) + 1j * rng.normal(size=n_osc)
    a2 = 0.2 * (rng.normal(size=n_osc) + 1j * rng.normal(size=n_osc))

    def f(X):
        u = np.concatenate([np.zeros((len(np.atleast_2d(X)), 1)), np.atleast_2d(X) / PERIOD], 1)
        e1 = np.exp(2j * np.pi * u)
        q = np.abs(e1 @ a1) ** 2 + np.abs((e1 * e1) @ a2) ** 2 + 1e-3
        return 10.0 * np.log10(q)

    ref = minimize(
        fun_batch=f, n_vars=n_osc - 1, period_deg=PERIOD, method="direct", budget=20000, seed=0
    )
    return f, ref.fun


@pytest.mark.slow
def test_structured_sbo_beats_plain_sbo_on_a_log_trigonometric_problem():
    """On f = 10 log10(trigonometric polynomial in pairwise phase differences), the structured
    options (PairwiseFourier term, log scale, plain local steps) leave a smaller gap to the
    optimum after 40 evaluations than the plain kernel, summed over 3 problems."""
    structured = {"fourier_order": 2, "y_log_scale": 10.0, "local_plain": True}
    gaps = {"plain": 0.0, "structured": 0.0}
    for seed in range(3):
        f, f_min = _log_phasor_problem(4, seed)
        for name, opts in (("plain", {}), ("structured", structured)):
            res = run_3d(f, "sbo", 40, seed, options=opts)
            gaps[name] += res.fun - f_min
    assert gaps["structured"] < gaps["plain"]
