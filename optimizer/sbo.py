"""Surrogate-based optimisation (``method="sbo"``), in the style of POT/SuMo (paper 4.2.2).

1. Initial design: a Latin hypercube (``scipy.stats.qmc.LatinHypercube``) over the torus.
2. Surrogate: scikit-learn ``GaussianProcessRegressor`` with a periodic anisotropic Matérn-5/2
   kernel (:class:`optimizer.kernel.PeriodicMatern52`, a Matérn on the (cos, sin) embedding)
   times a constant, plus a small white-noise nugget; hyper-parameters by maximum marginal
   likelihood, warm-started from the previous iteration.
3. Infill: maximise the log expected improvement (or the lower confidence bound) with
   ``scipy.optimize.differential_evolution``, polish the winner with the periodic Hooke–Jeeves
   pattern search of :mod:`optimizer.pattern`.
4. Batches of q points per iteration: after each chosen point the GP is conditioned on a
   fantasy value, the kriging-believer mean (default) or a constant liar, with its kernel fixed.
5. Constraint ``g(x) <= 0``: a second GP models g and the acquisition is multiplied by the
   probability of feasibility; before any feasible point exists the probability of feasibility
   alone is maximised.
6. Stops on the budget, on an expected improvement below ``ei_tol`` times the observed range of
   the objective, or (optional) after ``stagnation_iters`` iterations without improvement.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import solve_triangular
from scipy.special import erfcx, log_ndtr, ndtr
from scipy.stats import qmc
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Kernel, WhiteKernel
from threadpoolctl import threadpool_limits

from ._core import FloatArray, RunResult, _Evaluator, wrap_periodic
from .infill import maximise_acquisition, minimise_with_options, seed_from
from .kernel import PairwiseFourier, PeriodicMatern52
from .sbo_blackbox import BLACKBOX_DEFAULTS, run_blackbox
from .trig import TrigRegression

#: Default options of ``sbo`` (override through ``minimize(..., options={...})``).
DEFAULTS: dict[str, Any] = {
    "n_init": None,  # initial design size; None -> max(10, 3 n), with components n + 1
    "acquisition": "ei",  # "ei" (expected improvement) or "lcb"
    "lcb_kappa": 2.0,  # LCB = mean - kappa * sigma
    "batch_strategy": "kriging_believer",  # or "constant_liar" (liar = best value so far)
    "ei_tol": 1e-9,  # stop when max EI < ei_tol * range of observed values
    "stagnation_iters": None,  # stop after this many iterations without improvement
    "stagnation_tol": 1e-9,  # ... improvement smaller than this times the range
    "gp_restarts": 2,  # random restarts of the marginal-likelihood fit ...
    "gp_restart_every": 6,  # ... at iteration 1 and every this many (else warm start)
    "gp_fit_always_first": 10,  # re-fit the hyper-parameters in the first iterations ...
    "gp_fit_every": 3,  # ... then every this many (else keep them, re-condition)
    "length_scale_bounds": (0.03, 30.0),
    "noise_bounds": (1e-10, 1e-2),  # white nugget, in units of the normalised objective variance
    "de_popsize": 15,  # differential-evolution population multiplier (x n_vars)
    "de_maxiter": 60,
    "polish": True,  # Hooke-Jeeves polish of the acquisition maximiser
    "local_every": 3,  # every k-th iteration search only near the incumbent ...
    "local_radius": 0.1,  # ... within this half-width (fraction of the period)
    "hj_step": 0.02,  # initial HJ step, fraction of the period
    "hj_min_step": 1e-4,
    "fourier_order": 0,  # > 0: add a PairwiseFourier term of this order to the kernel
    "y_log_scale": None,  # f = s log10(q) of a positive q: model q = 10^(f / s) instead of f
    "local_plain": False,  # local steps use the plain kernel on f (no Fourier, no log scale)
    "blas_threads": 1,  # BLAS/OpenMP threads inside sbo (small matrices: 1 is fastest)
    # components(x_deg (k, n)) -> (k, K) positive values c_j, of the same evaluation as f, with
    # f = mean_j y_log_scale log10 c_j + const and each c_j a trigonometric polynomial in the
    # pairwise differences: sbo then models the c_j by trigonometric regression (no GP)
    "components": None,
    "components_order": 2,  # order M of that regression
    "components_ridge": 1e-8,  # its ridge (prior) ...
    "components_order_decay": 100.0,  # ... which grows by this factor per order
    # the black-box mode (no fourier_order, y_log_scale or components): optimizer.sbo_blackbox
    **BLACKBOX_DEFAULTS,
}

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)


def log_expected_improvement(mean: ArrayLike, sigma: ArrayLike, f_best: float) -> FloatArray:
    """log EI for minimisation, numerically stable far into the tail.

    ``EI = sigma * h(z)``, ``z = (f_best - mean) / sigma``, ``h(z) = z Phi(z) + phi(z)``. For
    ``z < -1`` it uses ``h(z) = phi(z) (1 + z sqrt(pi/2) erfcx(-z / sqrt 2))`` and, beyond
    ``z < -1e4``, the asymptote ``phi(z) / z^2``.
    """
    m = np.asarray(mean, float)
    sd = np.maximum(np.asarray(sigma, float), 1e-300)
    z = (f_best - m) / sd
    out: FloatArray = np.empty_like(z)
    hi = z > -1.0
    zh = z[hi]
    out[hi] = np.log(zh * ndtr(zh) + np.exp(-0.5 * zh * zh - _LOG_SQRT_2PI))
    lo = ~hi
    zl = z[lo]
    mid = zl >= -1e4
    val = np.empty_like(zl)
    val[mid] = np.log1p(zl[mid] * _SQRT_HALF_PI * erfcx(-zl[mid] / math.sqrt(2.0)))
    val[~mid] = -2.0 * np.log(-zl[~mid])
    out[lo] = -0.5 * zl * zl - _LOG_SQRT_2PI + val
    out += np.log(sd)
    return out


def _make_kernel(n: int, opts: dict[str, Any]) -> Kernel:
    """The sbo kernel: ``Constant * PeriodicMatern52 (+ PairwiseFourier) + White``."""
    matern = ConstantKernel(1.0, (1e-3, 1e3)) * PeriodicMatern52(
        np.full(n, 0.5), tuple(opts["length_scale_bounds"])
    )
    order = int(opts.get("fourier_order") or 0)
    if order > 0:
        weights = tuple(1.0 / 10.0**m for m in range(order))  # decreasing prior per order
        matern = PairwiseFourier(weights, (1e-6, 1e3)) + matern
    return matern + WhiteKernel(1e-6, tuple(opts["noise_bounds"]))


def _fit_gp(
    U: FloatArray,
    y: ArrayLike,
    kernel: Kernel,
    *,
    restarts: int,
    seed: int,
    optimize: bool = True,
) -> _Posterior:
    """Fit a GP to ``(U, y)`` (y normalised here to zero mean, unit variance)."""
    ya = np.asarray(y, dtype=float)
    y_mean = float(np.mean(ya))
    y_std = float(np.std(ya))
    if not y_std > 0.0:
        y_std = 1.0
    gp = GaussianProcessRegressor(
        kernel=kernel,
        alpha=1e-10,
        normalize_y=False,
        optimizer="fmin_l_bfgs_b" if optimize else None,
        n_restarts_optimizer=restarts if optimize else 0,
        random_state=seed,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        gp.fit(U, (ya - y_mean) / y_std)
    return _Posterior(gp, y_mean, y_std)


class _Posterior:
    """GP posterior at new points, computed here from a fitted ``GaussianProcessRegressor``.

    The regressor is fitted on ``(y - y_mean) / y_std`` with a kernel ``signal + White``; this
    class uses only its public fitted attributes (``kernel_``, ``X_train_``, ``L_``,
    ``alpha_``). The mean and standard deviation (white nugget included in the variance) equal
    ``gp.predict(U, return_std=True)`` rescaled, without scikit-learn's per-call validation
    overhead, which dominates when the acquisition optimiser calls it thousands of times.
    """

    def __init__(self, gp: GaussianProcessRegressor, y_mean: float = 0.0, y_std: float = 1.0):
        k = gp.kernel_
        if not isinstance(k.k2, WhiteKernel):
            raise TypeError(f"sbo kernels end in '+ WhiteKernel', got {k!r}")
        self.gp = gp
        self.signal: Kernel = k.k1
        self.noise = float(k.k2.noise_level)
        self.prior_var = float(self.signal.diag(gp.X_train_[:1])[0])
        self.X = gp.X_train_
        self.L = gp.L_
        self.alpha = np.ravel(gp.alpha_)
        self.y_mean = float(y_mean)
        self.y_std = float(y_std)

    def predict(self, U: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and standard deviation at ``U (k, n)``, objective units."""
        Ua = np.atleast_2d(np.asarray(U, dtype=float))
        Ks = self.signal(Ua, self.X)
        mean: FloatArray = Ks @ self.alpha * self.y_std + self.y_mean
        v = solve_triangular(self.L, Ks.T, lower=True, check_finite=False)
        var = np.maximum(self.prior_var + self.noise - np.einsum("ij,ij->j", v, v), 1e-24)
        return mean, np.sqrt(var) * self.y_std


def _predict(post: _Posterior, U: ArrayLike) -> tuple[FloatArray, FloatArray]:
    return post.predict(U)


def kernel_summary(post: _Posterior) -> dict[str, Any]:
    """The fitted hyper-parameters of an sbo GP (a fitted :class:`_Posterior`), for the history."""
    gp = post.gp
    k = gp.kernel_
    params = k.get_params()
    matern = next(v for v in params.values() if isinstance(v, PeriodicMatern52))
    amp = next(v for v in params.values() if isinstance(v, ConstantKernel) and v is not k.k2)
    out: dict[str, Any] = {
        "amplitude": float(amp.constant_value),
        "length_scale": np.asarray(matern.length_scale, float).reshape(-1).tolist(),
        "noise": float(k.k2.noise_level),
        "y_mean": post.y_mean,
        "y_std": post.y_std,
        "log_marginal_likelihood": float(gp.log_marginal_likelihood_value_),
        "repr": repr(k),
    }
    fourier = [v for v in params.values() if isinstance(v, PairwiseFourier)]
    if fourier:
        out["fourier_weights"] = np.atleast_1d(fourier[0].weights).astype(float).tolist()
    return out


def run(
    ev: _Evaluator, rng: np.random.Generator, *, batch_size: int, options: dict[str, Any]
) -> RunResult:
    """Run sbo on the evaluator; returns ``(status, message)``.

    BLAS and OpenMP pools are capped at ``options["blas_threads"]`` (default 1) for the run:
    the GP matrices are small, and on a loaded machine a multi-threaded BLAS oversubscribes
    the cores (an sbo run of 60 evaluations took 6x longer with the default pool).
    """
    threads = options.get("blas_threads", DEFAULTS["blas_threads"])
    if threads is None:
        return _run(ev, rng, batch_size=batch_size, options=options)
    with threadpool_limits(limits=int(threads)):
        return _run(ev, rng, batch_size=batch_size, options=options)


_Back = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


def _log_transform(Y: FloatArray, scale: float | None) -> tuple[FloatArray, _Back]:
    """Model values ``10^((Y - max Y) / scale)`` and their inverse (None: identity)."""
    if scale is None:
        return np.asarray(Y, float), lambda m, s: (m, s)
    ref = float(np.max(Y))

    def back(m: FloatArray, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        mp = np.maximum(m, 1e-300)
        return ref + scale * np.log10(mp), scale / math.log(10.0) * s / mp

    return 10.0 ** ((np.asarray(Y, float) - ref) / scale), back


def _run(
    ev: _Evaluator, rng: np.random.Generator, *, batch_size: int, options: dict[str, Any]
) -> RunResult:
    opts: dict[str, Any] = dict(DEFAULTS)
    unknown = set(options) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown sbo option(s): {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    opts.update(options)
    if opts["acquisition"] not in ("ei", "lcb"):
        raise ValueError(f"sbo acquisition must be 'ei' or 'lcb', got {opts['acquisition']!r}")
    if opts["batch_strategy"] not in ("kriging_believer", "constant_liar"):
        raise ValueError(
            "sbo batch_strategy must be 'kriging_believer' or 'constant_liar', "
            f"got {opts['batch_strategy']!r}"
        )
    log_scale = opts["y_log_scale"]
    if log_scale is not None and not (math.isfinite(log_scale) and log_scale > 0):
        raise ValueError(f"sbo y_log_scale must be a positive number or None, got {log_scale!r}")
    n = ev.n_vars
    if opts["n_init"] is not None:
        n_init = opts["n_init"]
    else:  # the components model's minimiser is informative from a minimal design on
        n_init = n + 1 if opts["components"] is not None else max(10, 3 * n)
    n_init = int(min(max(int(n_init), 1), ev.budget))

    ev.iteration = 0
    doe = qmc.LatinHypercube(d=n, rng=np.random.default_rng(seed_from(rng))).random(n_init) - 0.5
    if opts["components"] is not None:
        return _run_components(ev, rng, doe, batch_size=batch_size, opts=opts)
    if not opts["fourier_order"] and log_scale is None:
        return run_blackbox(ev, rng, doe, batch_size=batch_size, opts=opts)
    f, g = ev.evaluate(doe, kind="doe")
    U, Y, G = doe.copy(), f.copy(), g.copy()
    plain = {**opts, "fourier_order": 0}
    # the objective's surrogate (structured: Fourier term, log scale) and, when local steps use
    # the plain one, a second surrogate for them; each keeps its own kernel and fit schedule
    structured = bool(opts["fourier_order"]) or log_scale is not None
    models: dict[str, dict[str, Any]] = {
        "global": {"kernel": _make_kernel(n, opts), "fits": 0, "log_scale": log_scale},
        "local": {"kernel": _make_kernel(n, plain), "fits": 0, "log_scale": None},
    }
    kern_g = _make_kernel(n, plain)
    stagnant, best_prev = 0, _best(Y, G, ev.has_constraint)
    bounds = [(-0.5, 0.5)] * n

    while ev.remaining > 0:
        ev.iteration += 1
        q = int(min(batch_size, ev.remaining))
        it = ev.iteration
        local = bool(
            opts["local_every"]
            and it % opts["local_every"] == 0
            and np.isfinite(_best(Y, G, ev.has_constraint))
        )
        model = models["local" if local and structured and opts["local_plain"] else "global"]
        model["fits"] += 1
        n_fit = model["fits"]
        fit = n_fit <= opts["gp_fit_always_first"] or n_fit % opts["gp_fit_every"] == 0
        restarts = opts["gp_restarts"] if n_fit == 1 or n_fit % opts["gp_restart_every"] == 0 else 0
        Ym, back = _log_transform(Y, model["log_scale"])
        gp_f = _fit_gp(U, Ym, model["kernel"], restarts=restarts, seed=seed_from(rng), optimize=fit)
        model["kernel"] = gp_f.gp.kernel_
        gp_g = None
        if ev.has_constraint:
            gp_g = _fit_gp(U, G, kern_g, restarts=restarts, seed=seed_from(rng), optimize=fit)
            kern_g = gp_g.gp.kernel_
        record = {
            "iteration": ev.iteration,
            "nfev": ev.nfev,
            "hyper_fit": bool(fit),
            "local": local,
            "kernel": kernel_summary(gp_f),
        }
        if gp_g is not None:
            record["constraint_kernel"] = kernel_summary(gp_g)
        scale = max(float(np.ptp(Ym)), 1e-12 * max(1.0, float(np.max(np.abs(Ym)))))

        Uf, Yf, Gf = U, Ym, G
        gpf, gpg = gp_f, gp_g
        chosen, means, sigmas, acqs = [], [], [], []
        stop_now = False
        for j in range(q):
            feas = Gf <= 0.0 if ev.has_constraint else np.ones(len(Yf), bool)
            f_best = float(Yf[feas].min()) if feas.any() else None

            def acq(
                Uc: FloatArray,
                gpf: _Posterior = gpf,
                gpg: _Posterior | None = gpg,
                f_best: float | None = f_best,
            ) -> FloatArray:
                m, s = _predict(gpf, Uc)
                a: FloatArray
                if opts["acquisition"] == "lcb":
                    a = -(m - float(opts["lcb_kappa"]) * s)
                elif f_best is None:
                    a = np.zeros(len(m))
                else:
                    a = log_expected_improvement(m, s, f_best)
                if gpg is not None:
                    mg, sg = _predict(gpg, Uc)
                    a = a + np.asarray(log_ndtr(-mg / sg), dtype=float)
                return a

            if (
                local and f_best is not None
            ):  # exploitation step: maximise the acquisition near the incumbent only
                ib = int(np.flatnonzero(feas)[np.argmin(Yf[feas])])
                r = float(opts["local_radius"])
                box = [(c - r, c + r) for c in Uf[ib]]
            u_star, a_star = maximise_acquisition(
                acq, box if local and f_best is not None else bounds, rng, opts
            )
            m_star, s_star = _predict(gpf, u_star[None, :])
            if j == 0:
                if opts["acquisition"] == "ei" and f_best is not None:
                    ei_max = (
                        math.exp(a_star)
                        if gp_g is None
                        else math.exp(float(log_expected_improvement(m_star, s_star, f_best)[0]))
                    )
                    record["ei_max"] = ei_max
                    if ei_max < opts["ei_tol"] * scale:
                        stop_now = True
                        break
                record["acquisition_max"] = a_star
            chosen.append(u_star)
            m_obj, s_obj = back(m_star, s_star)
            means.append(float(m_obj[0]))
            sigmas.append(float(s_obj[0]))
            acqs.append(a_star)
            if j < q - 1:  # condition the surrogate on a fantasy value for the next batch point
                y_fant = (
                    float(m_star[0])
                    if opts["batch_strategy"] == "kriging_believer"
                    else (f_best if f_best is not None else float(Yf.min()))
                )
                Uf = np.vstack([Uf, u_star])
                Yf = np.append(Yf, y_fant)
                gpf = _fit_gp(Uf, Yf, gpf.gp.kernel_, restarts=0, seed=0, optimize=False)
                if gpg is not None:
                    Gf = np.append(Gf, float(_predict(gpg, u_star[None, :])[0][0]))
                    gpg = _fit_gp(Uf, Gf, gpg.gp.kernel_, restarts=0, seed=0, optimize=False)
        record["best_fun_before"] = best_prev
        ev.history.iterations.append(record)
        if stop_now:
            return "converged", (
                f"expected improvement {record['ei_max']:.3g} below {opts['ei_tol']:.3g} x range"
            )
        Ub = np.array(chosen)
        f, g = ev.evaluate(Ub, kind="infill", pred_mean=means, pred_sigma=sigmas, acquisition=acqs)
        U, Y, G = np.vstack([U, Ub]), np.append(Y, f), np.append(G, g)
        best_now = _best(Y, G, ev.has_constraint)
        raw_scale = max(float(np.ptp(Y)), 1e-12 * max(1.0, float(np.max(np.abs(Y)))))
        if best_now < best_prev - opts["stagnation_tol"] * raw_scale:
            stagnant = 0
        else:
            stagnant += 1
        best_prev = best_now
        if opts["stagnation_iters"] is not None and stagnant >= opts["stagnation_iters"]:
            return "stagnation", f"no improvement in {stagnant} iterations"
    return "budget", f"evaluation budget of {ev.budget} spent"


def _run_components(
    ev: _Evaluator,
    rng: np.random.Generator,
    doe: FloatArray,
    *,
    batch_size: int,
    opts: dict[str, Any],
) -> RunResult:
    """sbo on a composite objective ``f = mean_j s log10 c_j + const`` whose components c_j
    (returned by ``opts["components"]`` for the same points) are trigonometric polynomials in
    the pairwise differences: each iteration fits them by :class:`TrigRegression`, minimises
    the model of f globally (:func:`minimise_with_options`) and evaluates its minimiser. A
    minimiser that repeats a known point (the model has converged there) is replaced by the
    point of a random sample farthest from all known points, which refines the fit."""
    if ev.has_constraint:
        raise ValueError("sbo option 'components' does not support a constraint")
    s = opts["y_log_scale"]
    if s is None:
        raise ValueError("sbo option 'components' needs y_log_scale (f = mean_j s log10 c_j)")
    comp = opts["components"]
    n = ev.n_vars

    def components(U: FloatArray) -> FloatArray:
        # the very points the evaluator gave the objective (wrapped the same way), so that an
        # objective that computes the components anyway can hand them over (studies.sector)
        C = np.asarray(comp(ev.to_deg(wrap_periodic(U, 1.0))), dtype=float)
        if C.ndim != 2 or len(C) != len(U) or not np.all(np.isfinite(C)) or np.any(C < 0):
            raise ValueError("sbo components must return finite values >= 0, shape (k, K)")
        return C

    f, _ = ev.evaluate(doe, kind="doe")
    U, Y, C = doe.copy(), f.copy(), components(doe)
    reg = TrigRegression(
        opts["components_order"], opts["components_ridge"], opts["components_order_decay"]
    )
    bounds = [(-0.5, 0.5)] * n
    while ev.remaining > 0:
        ev.iteration += 1
        q = int(min(batch_size, ev.remaining))
        reg.fit(U, C)
        floor = 1e-6 * float(C.max())

        def log_model(V: FloatArray, floor: float = floor) -> FloatArray:
            out: FloatArray = np.mean(s * np.log10(np.maximum(reg.predict(V), floor)), axis=1)
            return out

        offset = float(np.mean(Y - log_model(U)))

        def model(V: FloatArray, offset: float = offset) -> FloatArray:
            return log_model(V) + offset

        u_star, m_star = minimise_with_options(model, bounds, rng, opts, tol=1e-6)
        chosen, means = [], []
        if _min_distance(u_star[None, :], U)[0] >= 1e-3:
            chosen, means = [u_star], [m_star]
        explore = q - len(chosen)
        while len(chosen) < q:  # space filling: the farthest of a random sample
            cand = rng.random((2000, n)) - 0.5
            far = cand[int(np.argmax(_min_distance(cand, np.vstack([U, *chosen]))))]
            chosen.append(far)
            means.append(float(model(far[None, :])[0]))
        ev.history.iterations.append(
            {
                "iteration": ev.iteration,
                "nfev": ev.nfev,
                "model": "components",
                "model_min": float(m_star),
                "explore": explore,
                "best_fun_before": float(Y.min()),
            }
        )
        Ub = np.array(chosen)
        f, _ = ev.evaluate(Ub, kind="infill", pred_mean=means, pred_sigma=[math.nan] * len(Ub))
        U, Y, C = np.vstack([U, Ub]), np.append(Y, f), np.vstack([C, components(Ub)])
    return "budget", f"evaluation budget of {ev.budget} spent"


def _min_distance(V: FloatArray, U: FloatArray) -> FloatArray:
    """Periodic max-norm distance of each row of V to its nearest row of U."""
    d = np.abs(V[:, None, :] - U[None, :, :])
    d = np.minimum(d, 1.0 - d)
    out: FloatArray = d.max(axis=2).min(axis=1)
    return out


def _best(Y: FloatArray, G: FloatArray, has_constraint: bool) -> float:
    feas = G <= 0.0 if has_constraint else np.ones(len(Y), bool)
    return float(Y[feas].min()) if feas.any() else math.inf
