"""Retarded-coordinate directivity functions of the BPM model (report appendix B, eqs. B1-B2).

theta is measured from the chordwise x axis (downstream of the trailing edge), phi from the
spanwise axis about the chord, both at the source's retarded position, in the frame that
moves with the airfoil. ``mach`` is the source's Mach number relative to the medium and
``mach_convective`` the convection Mach number of the eddies past the trailing edge
(about 0.8 M).
"""

from __future__ import annotations

import numpy as np

from ...typing import ArrayLike, FloatArray


def high_frequency(
    theta_rad: ArrayLike, phi_rad: ArrayLike, mach: ArrayLike, mach_convective: ArrayLike
) -> FloatArray:
    """D-bar_h = 2 sin^2(theta/2) sin^2(phi) / ((1 + M cos theta)(1 + (M - M_c) cos theta)^2),
    eq. B1 (the trailing-edge cardioid with convective amplification); 1 at theta = phi = 90 deg.
    """
    th = np.asarray(theta_rad, dtype=float)
    ph = np.asarray(phi_rad, dtype=float)
    m = np.asarray(mach, dtype=float)
    mc = np.asarray(mach_convective, dtype=float)
    ct = np.cos(th)
    out: FloatArray = (
        2.0
        * np.sin(0.5 * th) ** 2
        * np.sin(ph) ** 2
        / ((1.0 + m * ct) * (1.0 + (m - mc) * ct) ** 2)
    )
    return out


def low_frequency(theta_rad: ArrayLike, phi_rad: ArrayLike, mach: ArrayLike) -> FloatArray:
    """D-bar_l = sin^2(theta) sin^2(phi) / (1 + M cos theta)^4, eq. B2 (a translating dipole);
    used by the deep-stall branch of the separation noise."""
    th = np.asarray(theta_rad, dtype=float)
    ph = np.asarray(phi_rad, dtype=float)
    m = np.asarray(mach, dtype=float)
    out: FloatArray = np.sin(th) ** 2 * np.sin(ph) ** 2 / (1.0 + m * np.cos(th)) ** 4
    return out
