"""Shared machinery of the optimiser: periodic wrap, the counted evaluator, history, results.

Every method works internally in *unit coordinates* ``u`` with period 1, ``u in [-0.5, 0.5)``;
the user's variables are ``x_deg = u * period_deg``. The :class:`_Evaluator` is the only place
that calls the user's functions: it converts, wraps, counts, records every evaluation in the
:class:`History`, keeps the best point, calls the progress callback and enforces the budget.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: A float array (the optimiser's points and values).
FloatArray = NDArray[np.float64]
#: What a method's ``run`` returns: ``(status, message)``.
RunResult = tuple[str, str]


class OptimizationCancelled(Exception):
    """Raise this from the progress callback (or from the objective) to stop an optimisation.

    :func:`optimizer.minimize` then returns the best point found so far with
    ``status == "cancelled"`` and ``success == False``; it does not propagate the exception.
    A callback may equally return ``True`` to the same effect.
    """


class _Stop(Exception):
    """Internal: unwinds an algorithm when the budget is spent or the run is cancelled."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


def wrap_periodic(x: ArrayLike, period: float) -> FloatArray:
    """Wrap ``x`` into ``[-period/2, period/2)``.

    Parameters
    ----------
    x : array_like
        Values in the same unit as ``period`` (degrees for the public API).
    period : float
        Period of every variable (> 0), same unit as ``x``.
    """
    xa = np.asarray(x, dtype=float)
    half = 0.5 * period
    w = np.mod(xa + half, period) - half
    # np.mod can round up to exactly ``period``; fold that back onto the open interval.
    out: FloatArray = np.where(w >= half, w - period, w)
    return out


def periodic_distance(a: ArrayLike, b: ArrayLike, period: float = 1.0) -> FloatArray:
    """Euclidean distance on the torus between points ``a (..., n)`` and ``b (..., n)``."""
    d = wrap_periodic(np.asarray(a, float) - np.asarray(b, float), period)
    out: FloatArray = np.sqrt(np.sum(d * d, axis=-1))
    return out


@dataclasses.dataclass(frozen=True)
class Progress:
    """What the progress callback receives after every batch of evaluations.

    Attributes
    ----------
    nfev : int
        Objective evaluations so far.
    budget : int
        The evaluation budget of the run.
    fraction_done : float
        ``nfev / budget`` in [0, 1].
    best_fun : float
        Best objective value so far (the best *feasible* one when a constraint is set and a
        feasible point exists).
    best_x_deg : numpy.ndarray
        The variables of that point, degrees, wrapped into ``[-period/2, period/2)``.
    best_feasible : bool
        Whether that point satisfies the constraint (always True without a constraint).
    iteration : int
        Iteration (sbo), generation (rcga) or batch counter of the method.
    method : str
        The method's name.
    """

    nfev: int
    budget: int
    fraction_done: float
    best_fun: float
    best_x_deg: np.ndarray
    best_feasible: bool
    iteration: int
    method: str


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [_jsonable(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


class History:
    """Every evaluation and every iteration of one run.

    Per evaluation (arrays of length ``nfev``, in evaluation order):

    * ``x_deg`` (nfev, n_vars): the evaluated points, degrees, wrapped;
    * ``fun`` (nfev,): objective values;
    * ``constraint`` (nfev,) or None: constraint values g (feasible when g <= 0);
    * ``iteration`` (nfev,): the iteration/generation that produced the point (0 = initial design);
    * ``kind`` (nfev,): ``"doe"``, ``"infill"``, ``"population"``, ``"offspring"``, ``"random"``
      or ``"de"``;
    * ``pred_mean``, ``pred_sigma`` (nfev,): the surrogate's prediction and standard deviation at
      the point when it was chosen (NaN where no surrogate chose it);
    * ``acquisition`` (nfev,): the maximised acquisition at the chosen point: log expected
      improvement (plus log probability of feasibility under a constraint), or the negated lower
      confidence bound (NaN where no surrogate chose the point);
    * ``fidelity`` (nfev,): ``"high"`` for every evaluation of the objective (the only
      fidelity of the single-fidelity methods; ``mfsbo`` calls its low-fidelity model
      thousands of times inside the acquisition and counts those calls in ``iterations``);
    * ``low_fun`` (nfev,): ``mfsbo``: the low-fidelity value at the point when it was chosen
      (NaN for the other methods).

    ``iterations`` is a list of dicts, one per iteration, with method-specific entries (for
    ``sbo``: ``iteration``, ``nfev``, ``best_fun``, ``kernel`` (the fitted hyper-parameters),
    ``acquisition_max``, ...).
    """

    def __init__(self, n_vars: int, has_constraint: bool):
        self.n_vars = n_vars
        self._x: list[np.ndarray] = []
        self._f: list[np.ndarray] = []
        self._g: list[np.ndarray] = []
        self._it: list[np.ndarray] = []
        self._kind: list[str] = []
        self._mean: list[np.ndarray] = []
        self._sigma: list[np.ndarray] = []
        self._acq: list[np.ndarray] = []
        self._low: list[np.ndarray] = []
        self.has_constraint = has_constraint
        self.iterations: list[dict[str, Any]] = []

    def _add(
        self,
        x: FloatArray,
        f: FloatArray,
        g: FloatArray | None,
        iteration: int,
        kind: str,
        mean: ArrayLike | None,
        sigma: ArrayLike | None,
        acq: ArrayLike | None,
        low: ArrayLike | None = None,
    ) -> None:
        k = len(f)
        self._x.append(x)
        self._f.append(f)
        self._g.append(g if g is not None else np.full(k, np.nan))
        self._it.append(np.full(k, iteration, dtype=int))
        self._kind.extend([kind] * k)
        nan = np.full(k, np.nan)
        self._mean.append(nan if mean is None else np.asarray(mean, float)[:k])
        self._sigma.append(nan if sigma is None else np.asarray(sigma, float)[:k])
        self._acq.append(nan if acq is None else np.asarray(acq, float)[:k])
        self._low.append(nan if low is None else np.asarray(low, float)[:k])

    @staticmethod
    def _cat(parts: list[np.ndarray], shape_tail: tuple[int, ...] = ()) -> np.ndarray:
        if not parts:
            return np.zeros((0,) + shape_tail)
        return np.concatenate(parts, axis=0)

    @property
    def x_deg(self) -> np.ndarray:
        return self._cat(self._x, (self.n_vars,))

    @property
    def fun(self) -> np.ndarray:
        return self._cat(self._f)

    @property
    def constraint(self) -> np.ndarray | None:
        return self._cat(self._g) if self.has_constraint else None

    @property
    def iteration(self) -> np.ndarray:
        return self._cat(self._it).astype(int)

    @property
    def kind(self) -> list[str]:
        return list(self._kind)

    @property
    def pred_mean(self) -> np.ndarray:
        return self._cat(self._mean)

    @property
    def pred_sigma(self) -> np.ndarray:
        return self._cat(self._sigma)

    @property
    def acquisition(self) -> np.ndarray:
        return self._cat(self._acq)

    @property
    def fidelity(self) -> list[str]:
        return ["high"] * len(self)

    @property
    def low_fun(self) -> np.ndarray:
        return self._cat(self._low)

    @property
    def best_so_far(self) -> np.ndarray:
        """Running best objective value after each evaluation (feasible ones only when a
        constraint is set; +inf until the first feasible point)."""
        f = self.fun.copy()
        g = self.constraint
        if g is not None:
            f[~(g <= 0.0)] = np.inf
        return np.minimum.accumulate(f) if len(f) else f

    def __len__(self) -> int:
        return int(sum(len(f) for f in self._f))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable copy (NaN/inf become None)."""
        out: dict[str, Any] = _jsonable(
            {
                "x_deg": self.x_deg,
                "fun": self.fun,
                "constraint": self.constraint,
                "iteration": self.iteration,
                "kind": self.kind,
                "pred_mean": self.pred_mean,
                "pred_sigma": self.pred_sigma,
                "acquisition": self.acquisition,
                "fidelity": self.fidelity,
                "low_fun": self.low_fun,
                "iterations": self.iterations,
            }
        )
        return out


@dataclasses.dataclass
class OptimizeResult:
    """Result of :func:`optimizer.minimize`.

    Attributes
    ----------
    x : numpy.ndarray
        Best point, degrees, wrapped into ``[-period/2, period/2)``.
    fun : float
        Objective value at ``x``.
    nfev : int
        Number of objective evaluations (each also evaluates the constraint, if any).
    nit : int
        Iterations / generations performed.
    history : History
        Every evaluation and iteration.
    message : str
        Why the run stopped.
    success : bool
        True when the run ended normally (budget spent or a convergence test met) with a feasible
        point; False when cancelled or when no feasible point was found.
    status : str
        ``"budget"``, ``"converged"``, ``"stagnation"``, ``"cancelled"`` or ``"infeasible"``.
    method : str
    seed : int
    constraint : float or None
        Constraint value g at ``x`` (feasible when <= 0), None without a constraint.
    feasible : bool
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    history: History
    message: str
    success: bool
    status: str
    method: str
    seed: int
    constraint: float | None = None
    feasible: bool = True

    def to_dict(self, include_history: bool = True) -> dict[str, Any]:
        """JSON-serialisable summary (with the history unless ``include_history`` is False)."""
        d = {
            "x_deg": self.x,
            "fun": self.fun,
            "nfev": self.nfev,
            "nit": self.nit,
            "message": self.message,
            "success": self.success,
            "status": self.status,
            "method": self.method,
            "seed": self.seed,
            "constraint": self.constraint,
            "feasible": self.feasible,
        }
        d = dict(_jsonable(d))
        if include_history:
            d["history"] = self.history.to_dict()
        return d


class _Evaluator:
    """Counted, recorded, budget-limited evaluation of the user's objective and constraint."""

    def __init__(
        self,
        *,
        fun: Callable[[FloatArray], float] | None,
        fun_batch: Callable[[FloatArray], ArrayLike] | None,
        constraint: Callable[[FloatArray], float] | None,
        constraint_batch: Callable[[FloatArray], ArrayLike] | None,
        n_vars: int,
        period_deg: float,
        budget: int,
        callback: Callable[[Progress], bool | None] | None,
        method: str,
    ) -> None:
        self.fun = fun
        self.fun_batch = fun_batch
        self.constraint = constraint
        self.constraint_batch = constraint_batch
        self.has_constraint = constraint is not None or constraint_batch is not None
        self.n_vars = n_vars
        self.period = float(period_deg)
        self.budget = int(budget)
        self.callback = callback
        self.method = method
        self.history = History(n_vars, self.has_constraint)
        self.nfev = 0
        self.best_u: np.ndarray | None = None
        self.best_f = math.inf
        self.best_g = math.inf if self.has_constraint else 0.0
        self.iteration = 0

    # ------------------------------------------------------------------ helpers
    @property
    def remaining(self) -> int:
        return self.budget - self.nfev

    def to_deg(self, u: ArrayLike) -> FloatArray:
        return wrap_periodic(np.asarray(u, float) * self.period, self.period)

    def _values(
        self,
        batch_fn: Callable[[FloatArray], ArrayLike] | None,
        scalar_fn: Callable[[FloatArray], float] | None,
        X: FloatArray,
        what: str,
    ) -> FloatArray:
        if batch_fn is not None:
            v = np.asarray(batch_fn(X.copy()), dtype=float).reshape(-1)
        elif scalar_fn is not None:
            v = np.array([float(scalar_fn(x.copy())) for x in X])  # the user gave a scalar fn
        else:
            raise ValueError(f"no {what} function given")
        if v.shape != (len(X),):
            raise ValueError(f"{what} returned {v.size} values for {len(X)} points")
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{what} returned a non-finite value ({v[i]}) at x_deg="
                f"{np.array2string(X[i], precision=4)}"
            )
        return v

    @staticmethod
    def better(f1: float, g1: float, f2: float, g2: float) -> bool:
        """Feasibility rules: feasible beats infeasible; two infeasible compare by violation."""
        v1, v2 = max(g1, 0.0), max(g2, 0.0)
        if v1 == 0.0 and v2 == 0.0:
            return f1 < f2
        if v1 == 0.0 or v2 == 0.0:
            return v1 == 0.0
        return v1 < v2

    # ------------------------------------------------------------------ main entry
    def evaluate(
        self,
        U: ArrayLike,
        *,
        kind: str,
        pred_mean: ArrayLike | None = None,
        pred_sigma: ArrayLike | None = None,
        acquisition: ArrayLike | None = None,
        low_fun: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Evaluate the unit-coordinate points ``U (k, n_vars)``.

        Returns ``(f, g)`` arrays of length k (g is zeros without a constraint). If fewer than k
        evaluations remain in the budget, the first ``remaining`` are evaluated and recorded and
        :class:`_Stop` is raised; a cancelled callback raises :class:`_Stop` as well.
        """
        U = np.atleast_2d(np.asarray(U, dtype=float))
        if self.remaining <= 0:
            raise _Stop("budget", f"evaluation budget of {self.budget} spent")
        k_req = len(U)
        k = min(k_req, self.remaining)
        U = wrap_periodic(U[:k], 1.0)
        X = self.to_deg(U)
        try:
            f = self._values(self.fun_batch, self.fun, X, "objective")
            if self.has_constraint:
                g = self._values(self.constraint_batch, self.constraint, X, "constraint")
            else:
                g = np.zeros(k)
        except OptimizationCancelled as exc:
            raise _Stop("cancelled", f"cancelled: {exc}" if str(exc) else "cancelled") from None
        self.history._add(
            X,
            f,
            g if self.has_constraint else None,
            self.iteration,
            kind,
            pred_mean,
            pred_sigma,
            acquisition,
            low_fun,
        )
        self.nfev += k
        i = int(np.lexsort((f, np.maximum(g, 0.0)))[0])  # best of the batch, feasibility rules
        if self.best_u is None or self.better(f[i], g[i], self.best_f, self.best_g):
            self.best_f, self.best_g, self.best_u = float(f[i]), float(g[i]), U[i].copy()
        self._notify()
        if k < k_req:
            raise _Stop("budget", f"evaluation budget of {self.budget} spent")
        return f, g

    def _notify(self) -> None:
        if self.callback is None or self.best_u is None:
            return
        prog = Progress(
            nfev=self.nfev,
            budget=self.budget,
            fraction_done=min(1.0, self.nfev / self.budget),
            best_fun=self.best_f,
            best_x_deg=self.to_deg(self.best_u),
            best_feasible=self.best_g <= 0.0,
            iteration=self.iteration,
            method=self.method,
        )
        try:
            stop = self.callback(prog)
        except OptimizationCancelled as exc:
            raise _Stop("cancelled", f"cancelled: {exc}" if str(exc) else "cancelled") from None
        if stop is True:
            raise _Stop("cancelled", "cancelled by callback")

    def result(self, *, status: str, message: str, seed: int) -> OptimizeResult:
        feasible = self.best_g <= 0.0
        if self.best_u is None:
            x = np.full(self.n_vars, np.nan)
        else:
            x = self.to_deg(self.best_u)
        if status != "cancelled" and not feasible and self.best_u is not None:
            status, message = "infeasible", f"{message}; no feasible point found"
        success = (
            status in ("budget", "converged", "stagnation") and feasible and self.best_u is not None
        )
        return OptimizeResult(
            x=x,
            fun=float(self.best_f),
            nfev=self.nfev,
            nit=self.iteration,
            history=self.history,
            message=message,
            success=success,
            status=status,
            method=self.method,
            seed=seed,
            constraint=float(self.best_g) if self.has_constraint else None,
            feasible=feasible,
        )
