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

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import differential_evolution
from scipy.special import erfcx, log_ndtr, ndtr
from scipy.stats import qmc
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, WhiteKernel

from ._core import _Evaluator, wrap_periodic
from .kernel import PeriodicMatern52
from .pattern import hooke_jeeves

#: Default options of ``sbo`` (override through ``minimize(..., options={...})``).
DEFAULTS = {
    "n_init": None,  # initial design size; None -> min(budget, max(10, 3 n))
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
}

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)


def log_expected_improvement(mean, sigma, f_best):
    """log EI for minimisation, numerically stable far into the tail.

    ``EI = sigma * h(z)``, ``z = (f_best - mean) / sigma``, ``h(z) = z Phi(z) + phi(z)``. For
    ``z < -1`` it uses ``h(z) = phi(z) (1 + z sqrt(pi/2) erfcx(-z / sqrt 2))`` and, beyond
    ``z < -1e4``, the asymptote ``phi(z) / z^2``.
    """
    mean = np.asarray(mean, float)
    sigma = np.maximum(np.asarray(sigma, float), 1e-300)
    z = (f_best - mean) / sigma
    out = np.empty_like(z)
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
    return out + np.log(sigma)


def _make_kernel(n, opts):
    return ConstantKernel(1.0, (1e-3, 1e3)) * PeriodicMatern52(
        np.full(n, 0.5), tuple(opts["length_scale_bounds"])
    ) + WhiteKernel(1e-6, tuple(opts["noise_bounds"]))


def _fit_gp(U, y, kernel, *, restarts, seed, optimize=True):
    gp = GaussianProcessRegressor(
        kernel=kernel,
        alpha=1e-10,
        normalize_y=True,
        optimizer="fmin_l_bfgs_b" if optimize else None,
        n_restarts_optimizer=restarts if optimize else 0,
        random_state=seed,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        gp.fit(U, y)
    return _Posterior(gp)


class _Posterior:
    """Fast GP posterior at new points from a fitted ``GaussianProcessRegressor``.

    Same mean and standard deviation as ``gp.predict(U, return_std=True)`` (the white nugget
    included in the variance), without scikit-learn's per-call validation overhead, which
    dominates when the acquisition optimiser calls it thousands of times on small batches.
    """

    def __init__(self, gp):
        k = gp.kernel_
        self.gp = gp
        self.amplitude = float(k.k1.k1.constant_value)
        self.corr = k.k1.k2
        self.noise = float(k.k2.noise_level)
        self.X = gp.X_train_
        self.L = gp.L_
        self.alpha = np.ravel(gp.alpha_)
        self.y_mean = float(np.ravel(gp._y_train_mean)[0])
        self.y_std = float(np.ravel(gp._y_train_std)[0])

    def predict(self, U):
        U = np.atleast_2d(U)
        Ks = self.amplitude * self.corr(U, self.X)
        mean = Ks @ self.alpha * self.y_std + self.y_mean
        v = solve_triangular(self.L, Ks.T, lower=True, check_finite=False)
        var = np.maximum(self.amplitude + self.noise - np.einsum("ij,ij->j", v, v), 1e-24)
        return mean, np.sqrt(var) * self.y_std


def _predict(post, U):
    return post.predict(U)


def kernel_summary(gp) -> dict:
    """The fitted hyper-parameters of an sbo GP, for the history."""
    k = gp.kernel_
    return {
        "amplitude": float(k.k1.k1.constant_value),
        "length_scale": np.asarray(k.k1.k2.length_scale, float).reshape(-1).tolist(),
        "noise": float(k.k2.noise_level),
        "y_mean": float(np.ravel(gp._y_train_mean)[0]),
        "y_std": float(np.ravel(gp._y_train_std)[0]),
        "log_marginal_likelihood": float(gp.log_marginal_likelihood_value_),
        "repr": repr(k),
    }


def run(ev: _Evaluator, rng: np.random.Generator, *, batch_size: int, options: dict):
    """Run sbo on the evaluator; returns ``(status, message)``."""
    opts = dict(DEFAULTS)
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
    n = ev.n_vars
    n_init = opts["n_init"] if opts["n_init"] is not None else max(10, 3 * n)
    n_init = int(min(max(int(n_init), 1), ev.budget))

    ev.iteration = 0
    doe = qmc.LatinHypercube(d=n, rng=np.random.default_rng(_seed(rng))).random(n_init) - 0.5
    f, g = ev.evaluate(doe, kind="doe")
    U, Y, G = doe.copy(), f.copy(), g.copy()
    kern_f = _make_kernel(n, opts)
    kern_g = _make_kernel(n, opts)
    stagnant, best_prev = 0, _best(Y, G, ev.has_constraint)
    bounds = [(-0.5, 0.5)] * n

    while ev.remaining > 0:
        ev.iteration += 1
        q = int(min(batch_size, ev.remaining))
        it = ev.iteration
        fit = it <= opts["gp_fit_always_first"] or it % opts["gp_fit_every"] == 0
        restarts = opts["gp_restarts"] if it == 1 or it % opts["gp_restart_every"] == 0 else 0
        gp_f = _fit_gp(U, Y, kern_f, restarts=restarts, seed=_seed(rng), optimize=fit)
        kern_f = gp_f.gp.kernel_
        gp_g = None
        if ev.has_constraint:
            gp_g = _fit_gp(U, G, kern_g, restarts=restarts, seed=_seed(rng), optimize=fit)
            kern_g = gp_g.gp.kernel_
        record = {
            "iteration": ev.iteration,
            "nfev": ev.nfev,
            "hyper_fit": bool(fit),
            "kernel": kernel_summary(gp_f.gp),
        }
        if gp_g is not None:
            record["constraint_kernel"] = kernel_summary(gp_g.gp)
        scale = max(float(np.ptp(Y)), 1e-12 * max(1.0, float(np.max(np.abs(Y)))))

        Uf, Yf, Gf = U, Y, G
        gpf, gpg = gp_f, gp_g
        chosen, means, sigmas, acqs = [], [], [], []
        stop_now = False
        for j in range(q):
            feas = Gf <= 0.0 if ev.has_constraint else np.ones(len(Yf), bool)
            f_best = float(Yf[feas].min()) if feas.any() else None

            def acq(Uc, gpf=gpf, gpg=gpg, f_best=f_best):
                m, s = _predict(gpf, Uc)
                if opts["acquisition"] == "lcb":
                    a = -(m - opts["lcb_kappa"] * s)
                elif f_best is None:
                    a = np.zeros(len(m))
                else:
                    a = log_expected_improvement(m, s, f_best)
                if gpg is not None:
                    mg, sg = _predict(gpg, Uc)
                    a = a + log_ndtr(-mg / sg)
                return a

            local = opts["local_every"] and it % opts["local_every"] == 0 and f_best is not None
            if local:  # exploitation step: maximise the acquisition near the incumbent only
                ib = int(np.flatnonzero(feas)[np.argmin(Yf[feas])])
                r = float(opts["local_radius"])
                box = [(c - r, c + r) for c in Uf[ib]]
            de = differential_evolution(
                lambda Ucols: -acq(wrap_periodic(Ucols.T, 1.0)),
                box if local else bounds,
                popsize=opts["de_popsize"],
                maxiter=opts["de_maxiter"],
                tol=1e-3,
                polish=False,
                vectorized=True,
                updating="deferred",
                init="latinhypercube",
                rng=_seed(rng),
            )
            u_star, a_star = wrap_periodic(np.asarray(de.x, float), 1.0), -float(de.fun)
            if opts["polish"]:
                u_p, f_p, _ = hooke_jeeves(
                    lambda Uc: -acq(Uc),
                    u_star,
                    period=1.0,
                    step=opts["hj_step"],
                    min_step=opts["hj_min_step"],
                    max_evals=40 * n + 100,
                )
                if -f_p > a_star:
                    u_star, a_star = u_p, -f_p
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
            means.append(float(m_star[0]))
            sigmas.append(float(s_star[0]))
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
        if best_now < best_prev - opts["stagnation_tol"] * scale:
            stagnant = 0
        else:
            stagnant += 1
        best_prev = best_now
        if opts["stagnation_iters"] is not None and stagnant >= opts["stagnation_iters"]:
            return "stagnation", f"no improvement in {stagnant} iterations"
    return "budget", f"evaluation budget of {ev.budget} spent"


def _best(Y, G, has_constraint):
    feas = G <= 0.0 if has_constraint else np.ones(len(Y), bool)
    return float(Y[feas].min()) if feas.any() else math.inf


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**31 - 1))
