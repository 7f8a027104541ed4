"""The paper's analytic hover model (section 2.2): one compact point source per blade.

No aerodynamic solver: each rotor carries thrust W/N (unless given), its torque follows from
momentum theory with a figure of merit, P = T^1.5 / (FM sqrt(2 rho A)), Q = P / Omega, and each
blade's share acts at one point at radius ``source_radius_over_R * R``. The paper puts the
source at the tip; the default here is Gutin's classical effective radius 0.8 R, because a tip
source carrying the full thrust overstates the absolute level (docs/acoustics.md compares the
two). The blade's volume sits at the same point for the compact thickness term. Loading and
thickness follow from the compact FW-H terms of eq. 6 and 7 (engine.acoustics).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .atmosphere import Atmosphere
from .constants import G_M_S2
from .geometry import Rotor, Vehicle
from .loads import RotorLoads
from .typing import ArrayLike, FloatArray

DEFAULT_SOURCE_RADIUS_OVER_R = 0.8
DEFAULT_FIGURE_OF_MERIT = 0.7


def momentum_torque_nm(
    thrust_n: float,
    rotor: Rotor,
    atmosphere: Atmosphere,
    figure_of_merit: float = DEFAULT_FIGURE_OF_MERIT,
) -> float:
    """Hover shaft torque from momentum theory: Q = T^1.5 / (FM sqrt(2 rho A) Omega)."""
    if not 0 < figure_of_merit <= 1:
        raise ValueError("figure_of_merit must lie in (0, 1]")
    area = np.pi * rotor.radius_m**2
    power = thrust_n**1.5 / (figure_of_merit * np.sqrt(2 * atmosphere.density_kg_m3 * area))
    return float(power / rotor.omega_rad_s)


def blade_volume_m3(rotor: Rotor, n_quad: int = 200) -> float:
    """Volume of one blade's lifting span, integral of the section area over radius."""
    r = np.linspace(rotor.blade.lifting_start_m, rotor.radius_m, n_quad)
    return float(np.trapezoid(rotor.blade.section_area_m2(r), r))


def point_source_loads(
    rotor: Rotor,
    thrust_n: float,
    torque_nm: float,
    source_radius_over_R: float = DEFAULT_SOURCE_RADIUS_OVER_R,
) -> RotorLoads:
    """Steady loads of one blade lumped at one radius: thrust T/B along +z and the in-plane
    drag Q / (B r_s) opposing the motion."""
    if not 0 < source_radius_over_R <= 1:
        raise ValueError("source_radius_over_R must lie in (0, 1]")
    r_s = source_radius_over_R * rotor.radius_m
    span = rotor.radius_m - rotor.blade.lifting_start_m
    b = rotor.n_blades
    return RotorLoads.steady(
        rotor.direction,
        r_m=[r_s],
        dr_m=[span],
        section_area_m2=[blade_volume_m3(rotor) / span],
        thrust_n=thrust_n / b,
        drag_n=torque_nm / (b * r_s),
        n_azimuth=8,
    )


def analytic_vehicle_loads(
    vehicle: Vehicle,
    atmosphere: Atmosphere,
    thrust_n: ArrayLike | None = None,
    source_radius_over_R: float = DEFAULT_SOURCE_RADIUS_OVER_R,
    figure_of_merit: float = DEFAULT_FIGURE_OF_MERIT,
) -> tuple[list[RotorLoads], FloatArray]:
    """Per-rotor loads of the analytic model; thrust per rotor defaults to weight / N."""
    n = vehicle.n_rotors
    thrusts = np.broadcast_to(vehicle.mass_kg * G_M_S2 / n if thrust_n is None else thrust_n, (n,))
    loads = []
    for rotor, t in zip(vehicle.rotors, thrusts, strict=False):
        q = momentum_torque_nm(float(t), rotor, atmosphere, figure_of_merit)
        loads.append(point_source_loads(rotor, float(t), q, source_radius_over_R))
    return loads, thrusts


def reference_rotors(vehicle: Vehicle) -> list[Rotor]:
    """The rotors at Delta Psi = 0 (blade 0 on azimuth 0): the per-rotor spectra the phase
    identity multiplies are computed for this state."""
    return [replace(r, initial_azimuth_rad=0.0) for r in vehicle.rotors]


def distributed_steady_loads(
    rotor: Rotor, thrust_n: float, torque_nm: float, n_elements: int = 16
) -> RotorLoads:
    """Steady blade-element loads of a prescribed spanwise shape, for exercising the
    distributed-source path without an aerodynamic model.

    Thrust per unit span is proportional to x^2 sqrt(1 - x) and torque per unit span to
    x^3 sqrt(1 - x) (x = r/R), vanishing at the tip as a real blade's do; both are normalised
    so that the B blades' elements sum exactly to ``thrust_n`` and ``torque_nm``.
    """
    r, dr = rotor.blade.elements(n_elements)
    x = r / rotor.radius_m
    w_t = x**2 * np.sqrt(1 - x) * dr
    w_q = x**3 * np.sqrt(1 - x) * dr
    b = rotor.n_blades
    thrust = thrust_n / b * w_t / w_t.sum()
    torque = torque_nm / b * w_q / w_q.sum()
    return RotorLoads.steady(
        rotor.direction,
        r_m=r,
        dr_m=dr,
        section_area_m2=rotor.blade.section_area_m2(r),
        thrust_n=thrust,
        drag_n=torque / r,
        n_azimuth=8,
    )
