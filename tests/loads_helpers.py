"""Prescribed loads shared by the acoustics tests."""

import numpy as np

from engine.loads import RotorLoads


def unsteady_loads(rotor, steady):
    """Steady loads plus a 1/rev and 2/rev thrust variation with azimuth (forward-flight-like),
    so the non-axisymmetric path is exercised."""
    psi = 2 * np.pi * np.arange(72) / 72
    scale = 1 + 0.3 * np.cos(psi - 0.4) + 0.1 * np.sin(2 * psi)
    f = np.array(
        RotorLoads.steady(
            rotor.direction,
            steady.r_m,
            steady.dr_m,
            steady.section_area_m2,
            thrust_n=steady.force_on_blade_n[0, :, 2],
            drag_n=np.linalg.norm(steady.force_on_blade_n[0, :, :2], axis=-1),
            n_azimuth=72,
        ).force_on_blade_n
    )
    f[:, :, 2] *= scale[:, None]
    return RotorLoads(steady.r_m, steady.dr_m, steady.section_area_m2, f, axisymmetric=False)
