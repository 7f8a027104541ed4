"""NACA 0012 trailing-edge boundary-layer thicknesses (Brooks, Pope & Marcolini 1989, section 3).

The report fits its hot-wire measurements at the trailing edge of NACA 0012 sections of chord
2.5-30.5 cm by functions of the chord Reynolds number R_c = U c / nu (zero angle of attack,
eqs. 2-7) and corrects them for the corrected angle of attack alpha* (eqs. 8-16). The fits are
empirical and in degrees; inputs here are SI (radians) and converted once.

Tripped and untripped (natural transition) boundary layers differ at zero angle of attack
(eqs. 2-3 against 5-6) and on the suction side at angle (eqs. 11-13 against 14-16); the
pressure-side correction (eqs. 8-9) is common to both.

All functions broadcast over their array arguments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...typing import ArrayLike, FloatArray

#: The fits of eqs. 11-16 end at alpha* = 25 deg; beyond it the value at 25 deg is kept.
ALPHA_MAX_DEG = 25.0


@dataclass(frozen=True, eq=False)
class TrailingEdgeLayers:
    """Boundary-layer thicknesses at the trailing edge [m], each broadcast to a common shape.

    thickness_p_m : pressure-side boundary-layer thickness delta_p (LBL-VS scale, eq. 54).
    displacement_p_m, displacement_s_m : displacement thicknesses delta*_p and delta*_s
        (TBL-TE and bluntness scales, eqs. 25-31 and 73).
    """

    thickness_p_m: FloatArray
    displacement_p_m: FloatArray
    displacement_s_m: FloatArray


def _poly_log(reynolds: FloatArray, c0: float, c1: float, c2: float) -> FloatArray:
    lr = np.log10(reynolds)
    out: FloatArray = 10.0 ** (c0 + c1 * lr + c2 * lr * lr)
    return out


def zero_alpha_thickness(reynolds: ArrayLike, tripped: bool) -> FloatArray:
    """delta_0 / c at alpha* = 0: eq. 2 (tripped) or eq. 5 (untripped)."""
    rc = np.asarray(reynolds, dtype=float)
    return _poly_log(rc, 1.892 if tripped else 1.6569, -0.9045, 0.0596)


def zero_alpha_displacement(reynolds: ArrayLike, tripped: bool) -> FloatArray:
    """delta*_0 / c at alpha* = 0: eq. 3 (tripped, two branches at R_c = 3e5) or eq. 6."""
    rc = np.asarray(reynolds, dtype=float)
    if not tripped:
        return _poly_log(rc, 3.0187, -1.5397, 0.1059)
    out: FloatArray = np.where(
        rc <= 0.3e6,
        0.0601 * rc**-0.114,
        _poly_log(rc, 3.411, -1.5397, 0.1059),
    )
    return out


def pressure_side_ratios(alpha_deg: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(delta_p/delta_0, delta*_p/delta*_0) on the pressure side, eqs. 8 and 9."""
    a = alpha_deg
    return (
        10.0 ** (-0.04175 * a + 0.00106 * a * a),
        10.0 ** (-0.0432 * a + 0.00113 * a * a),
    )


def suction_side_displacement_ratio(alpha_deg: FloatArray, tripped: bool) -> FloatArray:
    """delta*_s / delta*_0 on the suction side: eq. 12 (tripped) or eq. 15 (untripped)."""
    a = np.minimum(alpha_deg, ALPHA_MAX_DEG)
    if tripped:
        out: FloatArray = np.select(
            [a <= 5.0, a <= 12.5],
            [10.0 ** (0.0679 * a), 0.381 * 10.0 ** (0.1516 * a)],
            14.296 * 10.0 ** (0.0258 * a),
        )
        return out
    out = np.select(
        [a <= 7.5, a <= 12.5],
        [10.0 ** (0.0679 * a), 0.0162 * 10.0 ** (0.3066 * a)],
        52.42 * 10.0 ** (0.0258 * a),
    )
    return out


def trailing_edge_layers(
    chord_m: ArrayLike,
    reynolds: ArrayLike,
    alpha_star_rad: ArrayLike,
    tripped: bool,
) -> TrailingEdgeLayers:
    """The trailing-edge thicknesses of a NACA 0012 section (eqs. 2-16).

    ``alpha_star_rad`` is the corrected (effective, zero-lift referenced) angle of attack; its
    sign only says which side is the suction side, so the magnitude is used. The report's fits
    hold for alpha* <= 25 deg and R_c from about 4e4 to 3e6.
    """
    c = np.asarray(chord_m, dtype=float)
    rc = np.asarray(reynolds, dtype=float)
    a = np.abs(np.degrees(np.asarray(alpha_star_rad, dtype=float)))
    d0 = zero_alpha_thickness(rc, tripped) * c
    ds0 = zero_alpha_displacement(rc, tripped) * c
    ratio_d_p, ratio_ds_p = pressure_side_ratios(a)
    ratio_ds_s = suction_side_displacement_ratio(a, tripped)
    shape = np.broadcast_shapes(c.shape, rc.shape, a.shape)
    return TrailingEdgeLayers(
        thickness_p_m=np.broadcast_to(d0 * ratio_d_p, shape),
        displacement_p_m=np.broadcast_to(ds0 * ratio_ds_p, shape),
        displacement_s_m=np.broadcast_to(ds0 * ratio_ds_s, shape),
    )
