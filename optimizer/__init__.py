"""Phase optimiser: surrogate-based optimisation, real-coded GA and a direct reference search.

It knows nothing about acoustics: it minimises any function of periodic variables.

>>> import numpy as np
>>> from optimizer import minimize
>>> res = minimize(lambda x: float(np.sum(1 - np.cos(np.radians(2 * (x - 30))))),
...                n_vars=2, period_deg=180.0, method="sbo", budget=30, seed=0)
>>> bool(np.all(np.abs(res.x - 30) < 2))
True
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ._core import (
    FloatArray,
    History,
    OptimizationCancelled,
    OptimizeResult,
    Progress,
    RunResult,
    _Evaluator,
    _Stop,
    periodic_distance,
    wrap_periodic,
)

__all__ = [
    "minimize",
    "OptimizeResult",
    "History",
    "Progress",
    "OptimizationCancelled",
    "METHODS",
    "wrap_periodic",
    "periodic_distance",
]

#: The available methods.
METHODS = ("sbo", "rcga", "direct", "random", "mfsbo")


def _runner(method: str) -> Callable[..., RunResult]:
    if method == "sbo":
        from .sbo import run
    elif method == "rcga":
        from .rcga import run
    elif method == "direct":
        from .baselines import run_direct as run
    else:
        from .baselines import run_random as run
    return run


def minimize(
    fun: Callable[[FloatArray], float] | None = None,
    *,
    n_vars: int,
    period_deg: float = 360.0,
    method: str = "sbo",
    budget: int = 60,
    seed: int = 0,
    batch_size: int = 1,
    callback: Callable[[Progress], bool | None] | None = None,
    fun_batch: Callable[[FloatArray], Any] | None = None,
    constraint: Callable[[FloatArray], float] | None = None,
    constraint_batch: Callable[[FloatArray], Any] | None = None,
    options: dict[str, Any] | None = None,
    low_fidelity: Callable[[FloatArray], Any] | None = None,
) -> OptimizeResult:
    """Minimise a function of ``n_vars`` periodic variables (degrees).

    Parameters
    ----------
    fun : callable, optional
        ``fun(x_deg) -> float`` for one point ``x_deg`` of shape (n_vars,), degrees. Optional
        when ``fun_batch`` is given.
    n_vars : int
        Number of variables (>= 1).
    period_deg : float
        Period of every variable, degrees (> 0). Points are wrapped into
        ``[-period_deg/2, period_deg/2)`` before every call and in the result.
    method : {"sbo", "rcga", "direct", "random", "mfsbo"}
        ``sbo``: Gaussian-process surrogate-based optimisation (LHS design, expected
        improvement maximised by differential evolution + Hooke–Jeeves, batch infill);
        ``rcga``: the real-coded genetic algorithm of the paper's 3.2.2; ``direct``: scipy
        differential evolution on the exact objective (the reference optimum, give it a large
        budget); ``random``: uniform random search; ``mfsbo``: multi-fidelity sbo, with
        ``low_fidelity`` as a cheap model of the objective (Kennedy–O'Hagan co-kriging: a GP
        on the discrepancy ``fun - rho low_fidelity``).
    budget : int
        Maximum number of objective evaluations (>= 1); for ``mfsbo`` the high-fidelity
        (``fun``) evaluations only.
    seed : int
        Seed of every random choice: the same seed gives the identical history.
    batch_size : int
        ``sbo``: infill points chosen per iteration (q, evaluated together; the kriging
        believer or constant liar fills in the pending values). The other methods evaluate
        whole populations per call and ignore it.
    callback : callable, optional
        ``callback(progress)`` after every batch of evaluations with a :class:`Progress`
        (evaluation count, best so far, fraction done). Returning ``True`` or raising
        :class:`OptimizationCancelled` stops the run; the best point so far is returned with
        ``status == "cancelled"``.
    fun_batch : callable, optional
        ``fun_batch(X_deg) -> values`` for X of shape (k, n_vars), returning shape (k,). Used
        instead of ``fun`` when given.
    constraint, constraint_batch : callable, optional
        ``g(x_deg) -> float`` (or the batch form), feasible when ``g <= 0``. ``sbo`` models g
        with a second GP and weights the acquisition by the probability of feasibility;
        ``rcga`` uses feasibility rules, ``direct`` a static penalty, ``random`` keeps the best
        feasible point. The result is always the best feasible evaluated point, if any.
    options : dict, optional
        Method-specific settings (see ``optimizer.sbo.DEFAULTS``, ``optimizer.rcga.DEFAULTS``,
        ``optimizer.baselines.DIRECT_DEFAULTS``, ``optimizer.mfsbo.DEFAULTS``). Unknown keys
        raise ``ValueError``.
    low_fidelity : callable, optional
        ``mfsbo`` only (and required there): ``low_fidelity(X_deg) -> values`` for X of shape
        (k, n_vars), a cheap approximation of the objective. It is called on thousands of
        points per iteration and may change between iterations (for example refined from the
        latest high-fidelity runs): mfsbo re-evaluates it at every high-fidelity point each
        iteration.

    Returns
    -------
    OptimizeResult
        ``x`` (degrees, wrapped), ``fun``, ``nfev``, ``nit``, ``history``, ``message``,
        ``success``, ``status``, ``constraint``, ``feasible``.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if fun is None and fun_batch is None:
        raise ValueError("give fun or fun_batch")
    if isinstance(n_vars, bool) or int(n_vars) != n_vars or n_vars < 1:
        raise ValueError(f"n_vars must be a positive integer, got {n_vars!r}")
    if not (isinstance(period_deg, (int, float)) and math.isfinite(period_deg) and period_deg > 0):
        raise ValueError(f"period_deg must be a positive finite number, got {period_deg!r}")
    if isinstance(budget, bool) or int(budget) != budget or budget < 1:
        raise ValueError(f"budget must be a positive integer, got {budget!r}")
    if isinstance(batch_size, bool) or int(batch_size) != batch_size or batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if constraint is not None and constraint_batch is not None:
        raise ValueError("give constraint or constraint_batch, not both")
    if (method == "mfsbo") != (low_fidelity is not None):
        raise ValueError("method 'mfsbo' needs low_fidelity, and only mfsbo takes it")
    if method == "mfsbo" and (constraint is not None or constraint_batch is not None):
        raise ValueError("method 'mfsbo' does not take a constraint")
    ev = _Evaluator(
        fun=fun,
        fun_batch=fun_batch,
        constraint=constraint,
        constraint_batch=constraint_batch,
        n_vars=int(n_vars),
        period_deg=float(period_deg),
        budget=int(budget),
        callback=callback,
        method=method,
    )
    rng = np.random.default_rng(int(seed))
    try:
        if low_fidelity is not None:
            from .mfsbo import run as run_mfsbo

            status, message = run_mfsbo(
                ev,
                rng,
                batch_size=int(batch_size),
                options=dict(options or {}),
                low_fidelity=low_fidelity,
            )
        else:
            status, message = _runner(method)(
                ev, rng, batch_size=int(batch_size), options=dict(options or {})
            )
    except _Stop as stop:
        status, message = stop.status, stop.message
    return ev.result(status=status, message=message, seed=int(seed))
