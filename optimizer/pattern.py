"""Hooke–Jeeves pattern search on periodic variables (vectorised exploratory moves).

Used by ``sbo`` to polish the infill point found by differential evolution on the acquisition
function, but generic: it minimises any batch function of period-``period`` variables.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ._core import FloatArray, wrap_periodic


def hooke_jeeves(
    fun_batch: Callable[[FloatArray], FloatArray],
    x0: ArrayLike,
    *,
    period: float = 1.0,
    step: float = 0.05,
    min_step: float = 1e-4,
    shrink: float = 0.5,
    max_evals: int = 400,
) -> tuple[FloatArray, float, int]:
    """Minimise ``fun_batch`` from ``x0`` by Hooke–Jeeves pattern search with periodic wrap.

    Each exploratory move evaluates the 2n points ``x +- step e_d`` in one batch call, takes
    for every coordinate the better of its two moves when it improves, and tries the combined
    move; if the combination does not improve on the best single move, that single move is
    kept. A successful exploration is followed by a pattern move ``x + (x - x_prev)`` explored
    around in the same way. When no move improves, the step is multiplied by ``shrink``.

    Parameters
    ----------
    fun_batch : callable
        Maps an array (k, n) of points to (k,) values.
    x0 : array_like, shape (n,)
        Start point, same unit as ``period``.
    period : float
        Period of every variable; points are wrapped into ``[-period/2, period/2)``.
    step : float
        Initial step, same unit as ``period``.
    min_step : float
        Stop when the step falls below this.
    shrink : float
        Step reduction factor in (0, 1).
    max_evals : int
        Upper bound on function evaluations.

    Returns
    -------
    x : numpy.ndarray (n,), f : float, nev : int
    """
    if not 0.0 < shrink < 1.0:
        raise ValueError(f"shrink must lie in (0, 1), got {shrink}")
    x = wrap_periodic(np.asarray(x0, dtype=float).reshape(-1), period)
    n = x.size
    fx = float(fun_batch(x[None, :])[0])
    nev = 1
    eye = np.eye(n)

    def explore(base: FloatArray, fbase: float, h: float) -> tuple[FloatArray, float]:
        nonlocal nev
        cand = wrap_periodic(np.concatenate([base + h * eye, base - h * eye]), period)
        fc = np.asarray(fun_batch(cand), dtype=float)
        nev += 2 * n
        plus, minus = fc[:n], fc[n:]
        best_dir = np.where(plus <= minus, 1.0, -1.0)
        best_val = np.minimum(plus, minus)
        improve = best_val < fbase - _tol(fbase)
        if not improve.any():
            return base, fbase
        combo = wrap_periodic(base + h * best_dir * improve, period)
        i = int(np.argmin(fc))
        single, fsingle = cand[i], float(fc[i])
        if improve.sum() > 1:
            fcombo = float(fun_batch(combo[None, :])[0])
            nev += 1
            if fcombo < fsingle - _tol(fsingle):
                return combo, fcombo
        return single, fsingle

    h = float(step)
    while h >= min_step and nev < max_evals:
        xn, fn = explore(x, fx, h)
        if fn < fx - _tol(fx):
            # pattern moves while they keep improving
            while nev < max_evals:
                d = wrap_periodic(xn - x, period)
                x, fx = xn, fn
                xp = wrap_periodic(x + d, period)
                fp = float(fun_batch(xp[None, :])[0])
                nev += 1
                xn, fn = explore(xp, fp, h)
                if not fn < fx - _tol(fx):
                    break
        else:
            h *= shrink
    return x, fx, nev


def _tol(f: float) -> float:
    """Smallest improvement that counts: guards against cycling on round-off."""
    return 1e-13 * max(1.0, abs(f))
