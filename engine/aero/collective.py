"""Trim one isolated rotor's collective to a target thrust (on top of :func:`solve_rotor`)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..geometry import Rotor
from ..typing import ArrayLike
from .bemt import AeroError, RotorSolution, solve_rotor
from .polars import BladePolars


def solve_rotor_for_thrust(
    rotor: Rotor,
    thrust_n: float,
    free_stream_m_s: ArrayLike,
    density_kg_m3: float,
    polars: BladePolars | None = None,
    collective_bounds_rad: tuple[float, float] = (
        -0.17453292519943295,
        0.5235987755982988,
    ),  # -10..30 deg
    tolerance_n: float | None = None,
    max_iterations: int = 40,
    **kwargs: Any,
) -> RotorSolution:
    """Trim the collective of an isolated rotor to a target thrust (Newton steps with a
    finite-difference slope, safeguarded by bisection inside ``collective_bounds_rad``).

    Parameters
    ----------
    thrust_n : target thrust [N]. tolerance_n : default 1e-4 of the target (>= 1e-6 N).
    Other parameters as :func:`solve_rotor`. Raises :class:`AeroError` when the target is
    outside what the collective range can produce.
    """
    target = float(thrust_n)
    if not np.isfinite(target):
        raise AeroError("thrust_n is NaN or inf")
    tol = max(1e-6, 1e-4 * abs(target)) if tolerance_n is None else float(tolerance_n)

    def thrust_at(c: float) -> tuple[RotorSolution, float]:
        sol = solve_rotor(
            replace(rotor, collective_rad=float(c)),
            free_stream_m_s,
            density_kg_m3,
            polars,
            **kwargs,
        )
        return sol, float(sol.thrust_n - target)

    lo, hi = map(float, collective_bounds_rad)
    s_lo, g_lo = thrust_at(lo)
    s_hi, g_hi = thrust_at(hi)
    if g_lo > 0 or g_hi < 0:
        raise AeroError(
            f"target thrust {target:.4g} N is outside the range "
            f"{s_lo.thrust_n:.4g}..{s_hi.thrust_n:.4g} N of collectives "
            f"{np.degrees(lo):.1f}..{np.degrees(hi):.1f} deg"
        )
    c = lo + (hi - lo) * (-g_lo) / (g_hi - g_lo)
    for _ in range(max_iterations):
        sol, g = thrust_at(c)
        if abs(g) <= tol:
            return sol
        if g > 0:
            hi = c
        else:
            lo = c
        h = 1e-4
        _, g2 = thrust_at(c + h)
        slope = (g2 - g) / h
        c_new = c - g / slope if slope > 0 else 0.5 * (lo + hi)
        c = c_new if lo < c_new < hi else 0.5 * (lo + hi)
    raise AeroError(f"collective for thrust {target:.4g} N did not converge")
