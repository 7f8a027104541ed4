"""Rotor aerodynamics (blade-element momentum theory, polars) and vehicle trim.

* :mod:`engine.aero.polars` -- section polars: the parametric airfoil, CSV tables, per-radius
  interpolation (:class:`BladePolars`).
* :mod:`engine.aero.bemt` -- :func:`solve_rotor`: isolated-rotor loads over span and azimuth in
  hover, climb and edgewise flight (:class:`RotorSolution`, ``.loads`` is the
  :class:`engine.loads.RotorLoads` hand-over to the acoustics).
* :mod:`engine.aero.collective` -- :func:`solve_rotor_for_thrust`: one rotor's collective
  trimmed to a thrust.
* :mod:`engine.aero.trim` -- :func:`trim`: 3-/6-DoF Newton-Raphson vehicle trim.

See docs/aero.md.
"""

from .bemt import AeroError, RotorSolution, solve_rotor
from .collective import solve_rotor_for_thrust
from .polars import (
    BladePolars,
    ParametricPolar,
    Polar,
    PolarError,
    TablePolar,
    blade_polars_from_csv_text,
    default_blade_polars,
)
from .trim import TrimError, TrimResult, TrimSettings, trim

__all__ = [
    "AeroError",
    "RotorSolution",
    "solve_rotor",
    "solve_rotor_for_thrust",
    "BladePolars",
    "ParametricPolar",
    "Polar",
    "PolarError",
    "TablePolar",
    "blade_polars_from_csv_text",
    "default_blade_polars",
    "TrimError",
    "TrimResult",
    "TrimSettings",
    "trim",
]
