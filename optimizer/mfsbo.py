"""Multi-fidelity surrogate-based optimisation (``method="mfsbo"``).

Minimises an expensive objective ``f_hi`` (the budget counts its evaluations only) with the
help of a cheap low-fidelity model ``f_lo`` that can be called on thousands of points.

Model: the autoregressive co-kriging of Kennedy & O'Hagan (2000), in its limit where the
low-fidelity model is known exactly (it is cheap, so it is evaluated wherever it is needed
instead of being replaced by its own surrogate):

    f_hi(x) = rho f_lo(x) + c + delta(x),    delta ~ GP(0, s^2 PeriodicMatern52),

with Gaussian priors c ~ N(0, b0^2) (broad) and rho ~ N(1, tau^2). The priors on c and rho
are integrated out analytically, which makes the model one GP on r = f_hi - f_lo with the
kernel ``b0^2 + tau^2 h(x) h(x') + s^2 k(x, x') + noise``, where h is the centred low-fidelity
value. The kernel's hyper-parameters (s, one length scale per variable, the nugget) are fitted
by maximum marginal likelihood once there are ``n_fixed`` high-fidelity points, and held at
their prior values before that.

Loop:

1. The low-fidelity optimum (differential evolution on ``f_lo`` directly, then a
   Hooke–Jeeves polish) is the first high-fidelity point.
2. Every iteration ``f_lo`` is re-evaluated at all high-fidelity points (so a low-fidelity
   model that is refined from the high-fidelity runs, e.g. a "frozen" model rebuilt at the
   incumbent, stays consistent), the GP on the discrepancy is refitted, and a batch of q
   points maximising the log expected improvement of the posterior of ``f_hi`` is chosen
   (kriging believer between the batch's points). Every ``local_every``-th iteration the
   search is limited to a box around the incumbent.
3. Stops when the high-fidelity budget is spent.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.linalg import cho_solve, solve_triangular
from scipy.optimize import minimize

from ._core import FloatArray, RunResult, _Evaluator, _Stop, wrap_periodic
from .infill import maximise_acquisition, minimise_on_torus
from .kernel import PeriodicMatern52
from .sbo import log_expected_improvement

#: Default options of ``mfsbo`` (override through ``minimize(..., options={...})``).
DEFAULTS: dict[str, Any] = {
    "rho_prior_sd": 0.5,  # tau: prior standard deviation of rho around 1
    "offset_prior_sd": 10.0,  # b0: prior sd of the offset c, in units of the low-fidelity spread
    "amplitude_init": 0.5,  # s: discrepancy amplitude, in units of the low-fidelity spread
    "length_scale_init": 0.5,  # chord units of the periodic kernel
    "length_scale_bounds": (0.05, 30.0),
    "amplitude_bounds": (1e-3, 10.0),
    "noise_bounds": (1e-10, 1e-2),  # nugget, in units of s^2
    "n_fixed": 4,  # keep the prior hyper-parameters until this many high-fidelity points
    "gp_restarts": 3,  # random restarts of the marginal-likelihood fit
    "low_popsize": 20,  # differential evolution on the low-fidelity model (step 1)
    "low_maxiter": 150,
    "low_sample": 256,  # random points that set the low-fidelity spread (the units)
    "de_popsize": 15,  # differential evolution on the acquisition
    "de_maxiter": 60,
    "polish": True,
    "hj_step": 0.02,
    "hj_min_step": 1e-4,
    "local_every": 3,  # every k-th iteration search only near the incumbent ...
    "local_radius": 0.1,  # ... within this half-width (fraction of the period)
}


class _LowFidelity:
    """Counted, checked calls of the low-fidelity model in unit coordinates."""

    def __init__(self, fun: Callable[[FloatArray], Any], ev: _Evaluator):
        self.fun = fun
        self.ev = ev
        self.nfev = 0

    def __call__(self, U: FloatArray) -> FloatArray:
        U = np.atleast_2d(U)
        X = self.ev.to_deg(U)
        v: FloatArray = np.asarray(self.fun(X.copy()), dtype=float).reshape(-1)
        if v.shape != (len(U),):
            raise ValueError(f"low_fidelity returned {v.size} values for {len(U)} points")
        if not np.all(np.isfinite(v)):
            i = int(np.flatnonzero(~np.isfinite(v))[0])
            raise ValueError(
                f"low_fidelity returned a non-finite value ({v[i]}) at x_deg="
                f"{np.array2string(X[i], precision=4)}"
            )
        self.nfev += len(U)
        return v


class DiscrepancyGP:
    """GP on ``r = f_hi - f_lo`` with the co-kriging kernel of the module docstring.

    All values are in units of ``scale`` around ``centre`` (the low-fidelity model's spread
    and mean over a random sample). ``theta`` = (log s, log l_1..l_n, log noise).
    """

    def __init__(self, n: int, opts: dict[str, Any], scale: float, centre: float):
        self.n = n
        self.opts = opts
        self.scale = float(scale)
        self.centre = float(centre)
        self.b0 = float(opts["offset_prior_sd"])
        self.tau = float(opts["rho_prior_sd"])
        self.theta = np.concatenate(
            [
                [math.log(opts["amplitude_init"])],
                np.full(n, math.log(opts["length_scale_init"])),
                [math.log(1e-6)],
            ]
        )
        lo, hi = opts["amplitude_bounds"], opts["length_scale_bounds"]
        nb = opts["noise_bounds"]
        self.bounds = (
            [(math.log(lo[0]), math.log(lo[1]))]
            + [(math.log(hi[0]), math.log(hi[1]))] * n
            + [(math.log(nb[0]), math.log(nb[1]))]
        )

    # -- kernel ---------------------------------------------------------------------------
    def _corr(self, theta: FloatArray, A: FloatArray, B: FloatArray) -> FloatArray:
        out: FloatArray = PeriodicMatern52(np.exp(theta[1 : 1 + self.n]))(A, B)
        return out

    def _gram(self, theta: FloatArray, U: FloatArray, h: FloatArray) -> FloatArray:
        s2, noise = math.exp(2 * theta[0]), math.exp(theta[-1])
        K = self.b0**2 + self.tau**2 * np.outer(h, h) + s2 * self._corr(theta, U, U)
        out: FloatArray = K + (s2 * noise + 1e-10) * np.eye(len(U))
        return out

    def _nll(
        self, theta: FloatArray, U: FloatArray, h: FloatArray, r: FloatArray
    ) -> tuple[float, FloatArray]:
        """Negative log marginal likelihood (constant dropped) and its gradient in theta."""
        s2, noise = math.exp(2 * theta[0]), math.exp(theta[-1])
        M, dM = PeriodicMatern52(np.exp(theta[1 : 1 + self.n]))(U, eval_gradient=True)
        m = len(U)
        K = self.b0**2 + self.tau**2 * np.outer(h, h) + s2 * M
        K = K + (s2 * noise + 1e-10) * np.eye(m)
        try:
            c = np.linalg.cholesky(K)
        except np.linalg.LinAlgError:
            return 1e25, np.zeros_like(theta)
        a = cho_solve((c, True), r, check_finite=False)
        nll = float(0.5 * r @ a + np.sum(np.log(np.diag(c))))
        W = cho_solve((c, True), np.eye(m), check_finite=False) - np.outer(a, a)
        grad = np.empty_like(theta)
        grad[0] = 0.5 * np.sum(W * (2.0 * s2 * M + 2.0 * s2 * noise * np.eye(m)))
        grad[1 : 1 + self.n] = 0.5 * np.einsum("ij,ijd->d", W, s2 * dM)
        grad[-1] = 0.5 * s2 * noise * np.trace(W)
        return nll, grad

    # -- fit / predict --------------------------------------------------------------------
    def fit(
        self,
        U: FloatArray,
        y_hi: FloatArray,
        y_lo: FloatArray,
        rng: np.random.Generator,
        optimize: bool,
    ) -> None:
        self.U = np.asarray(U, float)
        self.h = (np.asarray(y_lo, float) - self.centre) / self.scale
        self.r = (np.asarray(y_hi, float) - np.asarray(y_lo, float)) / self.scale
        if optimize:
            starts = [self.theta] + [
                np.array([rng.uniform(a, b) for a, b in self.bounds])
                for _ in range(int(self.opts["gp_restarts"]))
            ]
            best = (self._nll(self.theta, self.U, self.h, self.r)[0], self.theta)
            for t0 in starts:
                res = minimize(
                    self._nll,
                    t0,
                    args=(self.U, self.h, self.r),
                    method="L-BFGS-B",
                    jac=True,
                    bounds=self.bounds,
                    options={"maxiter": 200},
                )
                if np.isfinite(res.fun) and res.fun < best[0]:
                    best = (float(res.fun), np.asarray(res.x, float))
            self.theta = best[1]
        self.L = np.linalg.cholesky(self._gram(self.theta, self.U, self.h))
        self.alpha = cho_solve((self.L, True), self.r, check_finite=False)
        self.log_marginal_likelihood = -self._nll(self.theta, self.U, self.h, self.r)[0]

    def predict(self, Uc: FloatArray, y_lo_c: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Posterior mean and standard deviation of ``f_hi`` at ``Uc`` given ``f_lo(Uc)``."""
        Uc = np.atleast_2d(Uc)
        hc = (np.asarray(y_lo_c, float) - self.centre) / self.scale
        s2 = math.exp(2 * self.theta[0])
        Ks = (
            self.b0**2
            + self.tau**2 * np.outer(hc, self.h)
            + s2 * self._corr(self.theta, Uc, self.U)
        )
        mean_r = Ks @ self.alpha
        v = solve_triangular(self.L, Ks.T, lower=True, check_finite=False)
        prior = self.b0**2 + self.tau**2 * hc * hc + s2
        var = np.maximum(prior - np.einsum("ij,ij->j", v, v), 1e-12 * s2)
        return y_lo_c + self.scale * mean_r, self.scale * np.sqrt(var)

    def summary(self) -> dict[str, Any]:
        n = self.n
        # the posterior mean of rho and c, for the history: the kernel's linear part
        w = self.alpha
        rho = 1.0 + self.tau**2 * float(self.h @ w)
        offset = self.scale * (self.b0**2 * float(w.sum()) - (rho - 1.0) * self.centre / self.scale)
        return {
            "amplitude": self.scale * math.exp(self.theta[0]),
            "length_scale": np.exp(self.theta[1 : 1 + n]).tolist(),
            "noise": math.exp(self.theta[-1]),
            "rho": rho,
            "offset": offset,
            "scale": self.scale,
            "log_marginal_likelihood": float(self.log_marginal_likelihood),
        }


def run(
    ev: _Evaluator,
    rng: np.random.Generator,
    *,
    batch_size: int,
    options: dict[str, Any],
    low_fidelity: Callable[[FloatArray], Any],
) -> RunResult:
    """Run mfsbo on the evaluator (the budget counts high-fidelity evaluations)."""
    unknown = set(options) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown mfsbo option(s): {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    opts = {**DEFAULTS, **options}
    n = ev.n_vars
    low = _LowFidelity(low_fidelity, ev)
    bounds = [(-0.5, 0.5)] * n

    # 0. units: the low-fidelity spread over a random sample
    sample = rng.random((int(opts["low_sample"]), n)) - 0.5
    ls = low(sample)
    scale = max(float(np.std(ls)), 1e-9 * max(1.0, float(np.max(np.abs(ls)))))
    gp = DiscrepancyGP(n, opts, scale, float(np.mean(ls)))

    # 1. the low-fidelity optimum
    u0, f0 = minimise_on_torus(
        low,
        bounds,
        rng,
        popsize=opts["low_popsize"],
        maxiter=opts["low_maxiter"],
        tol=1e-8,
        hj_step=opts["hj_step"],
        hj_min_step=1e-6,
        hj_max_evals=200 * n,
    )
    ev.history.iterations.append(
        {"iteration": 0, "nfev": 0, "nfev_low": low.nfev, "low_optimum": float(f0)}
    )

    U = np.zeros((0, n))
    Y = np.zeros(0)
    while ev.remaining > 0:
        ev.iteration += 1
        it = ev.iteration
        q = int(min(batch_size, ev.remaining))
        L = low(U) if len(U) else np.zeros(0)  # re-evaluated: the low model may have changed
        record: dict[str, Any] = {"iteration": it, "nfev": ev.nfev}
        chosen: list[FloatArray] = []
        means: list[float] = []
        sigmas: list[float] = []
        acqs: list[float] = []
        lows: list[float] = []
        Uf, Yf, Lf = U, Y, L
        if len(U):
            gp.fit(U, Y, L, rng, optimize=len(U) >= int(opts["n_fixed"]))
            record["kernel"] = gp.summary()
        for j in range(q):
            if len(Uf) == 0:  # nothing known yet: the low-fidelity optimum
                u_star, a_star = u0, math.nan
                m_star, s_star = float(f0), math.nan
            else:
                u_star, a_star = _maximise_acquisition(gp, low, Uf, Yf, rng, opts, it, bounds)
                lv = low(u_star[None, :])
                mm, ss = gp.predict(u_star[None, :], lv)
                m_star, s_star = float(mm[0]), float(ss[0])
            l_star = float(low(u_star[None, :])[0])
            chosen.append(u_star)
            means.append(m_star)
            sigmas.append(s_star)
            acqs.append(a_star)
            lows.append(l_star)
            if j < q - 1:  # kriging believer: condition on the predicted value, kernel fixed
                Uf = np.vstack([Uf, u_star])
                Yf = np.append(Yf, m_star)
                Lf = np.append(Lf, l_star)
                gp.fit(Uf, Yf, Lf, rng, optimize=False)
        record["acquisition_max"] = acqs[0]
        record["nfev_low"] = low.nfev
        ev.history.iterations.append(record)
        Ub = np.array(chosen)
        try:
            f, _ = ev.evaluate(
                Ub,
                kind="infill" if len(U) else "low_optimum",
                pred_mean=means,
                pred_sigma=sigmas,
                acquisition=acqs,
                low_fun=lows,
            )
        except _Stop:
            ev.history.iterations[-1]["nfev_low"] = low.nfev
            raise
        U, Y = np.vstack([U, Ub]), np.append(Y, f)
    ev.history.iterations[-1]["nfev_low"] = low.nfev
    return "budget", f"high-fidelity budget of {ev.budget} spent ({low.nfev} low-fidelity calls)"


def _maximise_acquisition(
    gp: DiscrepancyGP,
    low: _LowFidelity,
    U: FloatArray,
    Y: FloatArray,
    rng: np.random.Generator,
    opts: dict[str, Any],
    it: int,
    bounds: list[tuple[float, float]],
) -> tuple[FloatArray, float]:
    f_best = float(Y.min())

    def acq(Uc: FloatArray) -> FloatArray:
        Uc = wrap_periodic(np.atleast_2d(Uc), 1.0)
        m, s = gp.predict(Uc, low(Uc))
        return log_expected_improvement(m, s, f_best)

    local = opts["local_every"] and it % opts["local_every"] == 0
    box = bounds
    if local:
        r = float(opts["local_radius"])
        box = [(c - r, c + r) for c in U[int(np.argmin(Y))]]
    return maximise_acquisition(acq, box, rng, opts)
