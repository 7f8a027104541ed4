"""Reference and baseline methods: ``direct`` (differential evolution on the exact objective)
and ``random`` (uniform random search)."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from ._core import FloatArray, RunResult, _Evaluator

DIRECT_DEFAULTS: dict[str, Any] = {
    "popsize": 15,  # scipy population multiplier (population = popsize * n_vars)
    "strategy": "best1bin",
    "mutation": (0.5, 1.0),
    "recombination": 0.7,
    "tol": 1e-10,  # stop when the population's objective spread is this small
    "penalty": 1e3,  # under a constraint: f + penalty * max(g, 0)
}

RANDOM_DEFAULTS: dict[str, Any] = {
    "chunk": 64
}  # points per batch call (progress/cancel granularity)


def run_direct(
    ev: _Evaluator, rng: np.random.Generator, *, batch_size: int, options: dict[str, Any]
) -> RunResult:
    """Differential evolution over the torus on the exact objective; returns (status, message).

    The population is evaluated in one batch per generation (``vectorized``). Under a
    constraint the energy is the static penalty ``f + penalty * max(g, 0)``; the reported best
    point is always the best *feasible* evaluated point (feasibility rules in the evaluator).
    """
    unknown = set(options) - set(DIRECT_DEFAULTS)
    if unknown:
        raise ValueError(
            f"unknown direct option(s): {sorted(unknown)}; known: {sorted(DIRECT_DEFAULTS)}"
        )
    opts = {**DIRECT_DEFAULTS, **options}
    n = ev.n_vars
    npop = opts["popsize"] * n
    maxiter = max(1, ev.budget // npop)  # DE evaluates npop points per generation (+1 init)

    def energy(Ucols: FloatArray) -> FloatArray:
        f, g = ev.evaluate(Ucols.T, kind="de")
        ev.iteration += 1
        return f + opts["penalty"] * np.maximum(g, 0.0) if ev.has_constraint else f

    ev.iteration = 0
    res = differential_evolution(
        energy,
        [(-0.5, 0.5)] * n,
        strategy=opts["strategy"],
        maxiter=maxiter,
        popsize=opts["popsize"],
        tol=opts["tol"],
        mutation=opts["mutation"],
        recombination=opts["recombination"],
        rng=int(rng.integers(0, 2**31 - 1)),
        polish=False,
        init="latinhypercube",
        updating="deferred",
        vectorized=True,
    )
    ev.history.iterations.append(
        {"iteration": ev.iteration, "nfev": ev.nfev, "de_message": str(res.message)}
    )
    if ev.remaining <= 0:
        return "budget", f"evaluation budget of {ev.budget} spent"
    return "converged", f"differential evolution converged: {res.message}"


def run_random(
    ev: _Evaluator, rng: np.random.Generator, *, batch_size: int, options: dict[str, Any]
) -> RunResult:
    """Uniform random search in chunks; returns (status, message)."""
    unknown = set(options) - set(RANDOM_DEFAULTS)
    if unknown:
        raise ValueError(
            f"unknown random option(s): {sorted(unknown)}; known: {sorted(RANDOM_DEFAULTS)}"
        )
    chunk = int(options.get("chunk", RANDOM_DEFAULTS["chunk"]))
    ev.iteration = 0
    while ev.remaining > 0:
        k = min(chunk, ev.remaining)
        ev.evaluate(rng.random((k, ev.n_vars)) - 0.5, kind="random")
        ev.iteration += 1
    return "budget", f"evaluation budget of {ev.budget} spent"
