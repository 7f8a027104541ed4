"""Physical ranges of the inputs: the one place the geometry, the cases, the API schemas and
the CLI take them from (docs/aero.md, "Input ranges").

Outside these ranges the models give numbers that mean nothing (an omega of 1e-9 rad/s gave
235 dB, a t/c of 1e6 gave 201 dB), so the inputs are refused with the range in the message.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .typing import ArrayLike

if TYPE_CHECKING:
    from .flight import FlightCondition


class _SpinningRotor(Protocol):
    """What the tip-speed check reads of a rotor (:class:`engine.geometry.Rotor` has it)."""

    @property
    def omega_rad_s(self) -> float: ...

    @property
    def radius_m(self) -> float: ...


class _RotorSet(Protocol):
    """What the tip-speed check reads of a vehicle (:class:`engine.geometry.Vehicle` has it).

    A protocol rather than an import: engine.geometry takes its ranges from this module, so
    this module must not import engine.geometry (no import cycle)."""

    @property
    def rotors(self) -> Sequence[_SpinningRotor]: ...


#: Largest tip Mach number (helical tip speed relative to the air, advancing side in forward
#: flight): the compact chordwise sources (loading dipole, Lopes' thickness) leave out the
#: quadrupole / delocalisation noise of transonic tips and the section chord must stay small
#: against the wavelength; 0.8 is where both stop holding.
MAX_TIP_MACH = 0.8
#: Largest tip Mach number a single rotor (``rotorphase rotor``) is run at: the compact F1A
#: holds while the helical tip Mach number stays below 1; past MAX_TIP_MACH its output carries
#: a warning instead (quadrupole noise and non-compactness grow there).
MAX_ROTOR_TIP_MACH = 0.95
#: Smallest tip speed [m/s]: below it a rotor carries no meaningful load.
MIN_TIP_SPEED_M_S = 10.0
#: (min, max) of each quantity; "position_m" bounds every coordinate of hub_m, cg_m and
#: fuselage_cp_m.
RANGES = {
    "radius_m": (0.01, 50.0),
    "chord_over_R": (1e-3, 0.5),
    "thickness_over_chord": (0.0, 0.5),
    "area_over_c2": (0.0, 0.5),
    "solidity": (0.005, 0.5),
    "omega_rad_s": (0.1, 5000.0),
    "mass_kg": (0.01, 1.0e5),
    "position_m": (-1000.0, 1000.0),
    # ambient air temperature: the coldest and hottest recorded at the surface (-89.2 C,
    # +56.7 C) rounded outward; ISA + dT may not leave it (-60 K at 11 km would be 156.65 K)
    "temperature_k": (183.0, 333.0),
    # a blade station's geometric pitch (checked in degrees, as tables give it): past 90 deg
    # the section faces backwards
    "twist_deg": (-90.0, 90.0),
}


class RangeError(ValueError):
    """An input outside its physical range; the message gives the range."""


def check_range(name: str, values: ArrayLike, key: str | None = None) -> None:
    """Raise :class:`RangeError` unless every value of ``values`` lies in ``RANGES[key]``
    (``key`` defaults to ``name``)."""
    lo, hi = RANGES[key or name]
    v = np.atleast_1d(np.asarray(values, dtype=float))
    bad = v[(v < lo) | (v > hi)]
    if bad.size:
        raise RangeError(f"{name} {bad[0]:.6g} is outside the physical range [{lo:g}, {hi:g}]")


def tip_mach(
    omega_rad_s: float,
    radius_m: float,
    speed_of_sound_m_s: float,
    airspeed_m_s: float = 0.0,
    axial_m_s: float = 0.0,
) -> float:
    """Helical advancing-tip Mach number: sqrt((Omega R + V_inplane)^2 + V_axial^2) / c."""
    u = omega_rad_s * radius_m + abs(airspeed_m_s)
    return float(np.hypot(u, axial_m_s) / speed_of_sound_m_s)


def check_tip_speed(
    omega_rad_s: float,
    radius_m: float,
    speed_of_sound_m_s: float,
    airspeed_m_s: float = 0.0,
    axial_m_s: float = 0.0,
    what: str = "rotor",
    max_mach: float = MAX_TIP_MACH,
) -> None:
    """Tip speed at least :data:`MIN_TIP_SPEED_M_S` and tip Mach below ``max_mach``."""
    v_tip = omega_rad_s * radius_m
    if v_tip < MIN_TIP_SPEED_M_S:
        raise RangeError(
            f"{what}: tip speed omega*R = {v_tip:.4g} m/s is below the physical range "
            f"(>= {MIN_TIP_SPEED_M_S:g} m/s)"
        )
    m = tip_mach(omega_rad_s, radius_m, speed_of_sound_m_s, airspeed_m_s, axial_m_s)
    if m >= max_mach:
        raise RangeError(
            f"{what}: tip Mach number {m:.3f} (tip speed {v_tip:.4g} m/s, in-plane airspeed "
            f"{abs(airspeed_m_s):.4g} m/s, axial inflow {abs(axial_m_s):.4g} m/s, c = "
            f"{speed_of_sound_m_s:.4g} m/s) is outside the compact-source model's range "
            f"(< {max_mach:g})"
        )


def check_vehicle_tip_mach(vehicle: _RotorSet, flight: FlightCondition) -> None:
    """Every rotor of ``vehicle`` within the tip-speed range in ``flight``."""
    c = flight.atmosphere.speed_of_sound_m_s
    for i, r in enumerate(vehicle.rotors):
        check_tip_speed(
            r.omega_rad_s,
            r.radius_m,
            c,
            flight.airspeed_m_s,
            flight.climb_rate_m_s,
            what=f"rotor {i + 1}",
        )
