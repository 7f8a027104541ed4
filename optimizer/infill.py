"""Global minimisation of a cheap batch function on the torus, shared by ``sbo`` and ``mfsbo``.

``scipy.optimize.differential_evolution`` (vectorised over its population) inside a box, then
the winner polished by the periodic Hooke–Jeeves pattern search of :mod:`optimizer.pattern`.
Both optimisers use it to maximise their acquisition function (:func:`maximise_acquisition`)
and ``mfsbo`` to find the low-fidelity optimum.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from ._core import FloatArray, wrap_periodic
from .pattern import hooke_jeeves


def seed_from(rng: np.random.Generator) -> int:
    """A seed for a sub-solver, drawn from the run's generator."""
    return int(rng.integers(0, 2**31 - 1))


def minimise_on_torus(
    fun: Callable[[FloatArray], FloatArray],
    box: Sequence[tuple[float, float]],
    rng: np.random.Generator,
    *,
    popsize: int,
    maxiter: int,
    tol: float = 1e-3,
    polish: bool = True,
    hj_step: float = 0.02,
    hj_min_step: float = 1e-4,
    hj_max_evals: int | None = None,
) -> tuple[FloatArray, float]:
    """Minimise ``fun`` ((k, n) points of period 1 -> (k,)) over ``box`` (may reach outside
    [-0.5, 0.5): points are wrapped before ``fun`` sees them).

    Differential evolution (seeded from ``rng``), then, with ``polish``, Hooke–Jeeves from its
    winner (at most ``hj_max_evals`` calls, default ``40 n + 100``); the better of the two is
    returned as ``(u wrapped into [-0.5, 0.5), fun(u))``.
    """
    n = len(box)
    de = differential_evolution(
        lambda Ucols: fun(wrap_periodic(Ucols.T, 1.0)),
        list(box),
        popsize=popsize,
        maxiter=maxiter,
        tol=tol,
        polish=False,
        vectorized=True,
        updating="deferred",
        init="latinhypercube",
        rng=seed_from(rng),
    )
    u_star, f_star = wrap_periodic(np.asarray(de.x, float), 1.0), float(de.fun)
    if polish:
        u_p, f_p, _ = hooke_jeeves(
            fun,
            u_star,
            period=1.0,
            step=hj_step,
            min_step=hj_min_step,
            max_evals=40 * n + 100 if hj_max_evals is None else hj_max_evals,
        )
        if f_p < f_star:
            u_star, f_star = wrap_periodic(np.asarray(u_p, float), 1.0), float(f_p)
    return u_star, f_star


def minimise_with_options(
    fun: Callable[[FloatArray], FloatArray],
    box: Sequence[tuple[float, float]],
    rng: np.random.Generator,
    opts: Mapping[str, Any],
    tol: float = 1e-3,
) -> tuple[FloatArray, float]:
    """:func:`minimise_on_torus` configured by the optimiser options ``de_popsize``,
    ``de_maxiter``, ``polish``, ``hj_step``, ``hj_min_step``."""
    return minimise_on_torus(
        fun,
        box,
        rng,
        popsize=opts["de_popsize"],
        maxiter=opts["de_maxiter"],
        tol=tol,
        polish=opts["polish"],
        hj_step=opts["hj_step"],
        hj_min_step=opts["hj_min_step"],
    )


def maximise_acquisition(
    acq: Callable[[FloatArray], FloatArray],
    box: Sequence[tuple[float, float]],
    rng: np.random.Generator,
    opts: Mapping[str, Any],
) -> tuple[FloatArray, float]:
    """Maximise an acquisition function with :func:`minimise_with_options`; returns
    ``(u, acq(u))``."""
    u, neg = minimise_with_options(lambda Uc: -acq(Uc), box, rng, opts)
    return u, -neg
