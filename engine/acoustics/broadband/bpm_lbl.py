"""Laminar-boundary-layer vortex-shedding noise (LBL-VS).

Brooks, Pope & Marcolini (1989), NASA RP-1218, section 5.2, eqs. 53-60:

SPL_LBL = 10 log(delta_p M^5 L D_h / r_e^2) + G1(St'/St'_peak) + G2(R_c/(R_c)_0) + G3(alpha*)

with St' = f delta_p / U (eq. 54), St'_1(R_c) (eq. 55), St'_peak = St'_1 10^(-0.04 alpha*)
(eq. 56), the spectral shape G1 (eq. 57), the Reynolds-number dependence G2 about the
reference (R_c)_0(alpha*) (eqs. 58-59) and G3 = 171.04 - 3.03 alpha* (eq. 60). The mechanism
needs a laminar pressure-side boundary layer: it is for untripped sections and is off by
default for rotor blades (tripped).
"""

from __future__ import annotations

import numpy as np

from ...typing import FloatArray
from ..metrics import P_REF_PA


def _lg(x: FloatArray) -> FloatArray:
    out: FloatArray = np.log10(np.maximum(x, 1e-300))
    return out


def strouhal_1_prime(reynolds: FloatArray) -> FloatArray:
    """St'_1(R_c), eq. 55."""
    out: FloatArray = np.select(
        [reynolds <= 1.3e5, reynolds <= 4.0e5],
        [0.18 + 0.0 * reynolds, 0.001756 * reynolds**0.3931],
        0.28,
    )
    return out


def g1(e: FloatArray) -> FloatArray:
    """G1(e), e = St'/St'_peak, eq. 57."""
    le = _lg(e)
    out: FloatArray = np.select(
        [e <= 0.5974, e <= 0.8545, e <= 1.17, e <= 1.674],
        [
            39.8 * le - 11.12,
            98.409 * le + 2.0,
            np.sqrt(np.maximum(2.484 - 506.25 * le * le, 0.0)) - 5.076,
            -98.409 * le + 2.0,
        ],
        -39.8 * le - 11.12,
    )
    return out


def reference_reynolds(alpha_deg: FloatArray) -> FloatArray:
    """(R_c)_0 = 10^(0.215 alpha* + 4.978) (alpha* <= 3 deg) or 10^(0.120 alpha* + 5.263),
    eq. 59."""
    out: FloatArray = np.where(
        alpha_deg <= 3.0, 10.0 ** (0.215 * alpha_deg + 4.978), 10.0 ** (0.120 * alpha_deg + 5.263)
    )
    return out


def g2(d: FloatArray) -> FloatArray:
    """G2(d), d = R_c/(R_c)_0, eq. 58."""
    ld = _lg(d)
    out: FloatArray = np.select(
        [d <= 0.3237, d <= 0.5689, d <= 1.7579, d <= 3.0889],
        [77.852 * ld + 15.328, 65.188 * ld + 9.125, -114.052 * ld * ld, -65.188 * ld + 9.125],
        -77.852 * ld + 15.328,
    )
    return out


def lbl_vs(
    frequency_hz: FloatArray,
    thickness_p_m: FloatArray,
    speed_m_s: FloatArray,
    mach: FloatArray,
    reynolds: FloatArray,
    alpha_deg: FloatArray,
    span_distance_ratio: FloatArray,
    directivity_high: FloatArray,
) -> FloatArray:
    """LBL-VS band mean squares [Pa^2], eq. 53; ``alpha_deg`` is |alpha*| in degrees."""
    st_peak = strouhal_1_prime(reynolds) * 10.0 ** (-0.04 * alpha_deg)
    st = frequency_hz * thickness_p_m / speed_m_s
    spl = (
        10.0 * _lg(thickness_p_m * mach**5 * span_distance_ratio * directivity_high)
        + g1(st / st_peak)
        + g2(reynolds / reference_reynolds(alpha_deg))
        + (171.04 - 3.03 * alpha_deg)
    )
    out: FloatArray = P_REF_PA**2 * 10.0 ** (0.1 * spl)
    return out
