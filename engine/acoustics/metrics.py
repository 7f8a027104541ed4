"""Acoustic metrics: SPL, OASPL, region statistics and optional propagation corrections.

* SPL = 20 log10(p_rms / 20 uPa)  (paper eq. 5).
* The objective's sector mean is the arithmetic mean of SPL in dB over the observers (paper
  eq. 12); the energy average is reported beside it.
* A-weighting: IEC 61672-1 closed form. Atmospheric absorption: ISO 9613-1. Rigid ground:
  a coherent image source per harmonic. All off by default, as in the paper.
"""

from __future__ import annotations

import numpy as np

from ..constants import P0_PA
from ..typing import ArrayLike, FloatArray

P_REF_PA = 20e-6


def spl_db(mean_square_pa2: ArrayLike) -> FloatArray:
    """SPL [dB re 20 uPa] of a mean-square pressure [Pa^2]."""
    ms = np.asarray(mean_square_pa2, dtype=float)
    out: FloatArray = 10.0 * np.log10(np.maximum(ms, 1e-30) / P_REF_PA**2)
    return out


def harmonic_spl_db(spectra: ArrayLike) -> FloatArray:
    """SPL of each harmonic from one-sided complex amplitudes P_n (rms = sqrt(2)|P_n|)."""
    return spl_db(2.0 * np.abs(np.asarray(spectra)) ** 2)


def oaspl_db(spectra: ArrayLike, axis: int = -1) -> FloatArray:
    """Tonal overall SPL over the harmonics kept (sum of mean squares)."""
    return spl_db((2.0 * np.abs(np.asarray(spectra)) ** 2).sum(axis=axis))


def mean_db(spl: ArrayLike, axis: int = -1) -> FloatArray | np.float64:
    """Arithmetic mean of SPL in dB (paper eq. 12)."""
    out: FloatArray | np.float64 = np.mean(np.asarray(spl, dtype=float), axis=axis)
    return out


#: Values per logarithm in :func:`sector_mean_db`: a product of this many mean
#: squares in [1e-30, 1e30] Pa^2 stays inside double precision's normal range.
LOG_GROUP = 10
_MS_FLOOR_PA2 = 1e-30  # the floor of spl_db


def sector_mean_db(mean_square_pa2: ArrayLike) -> FloatArray:
    """``mean_db(spl_db(ms), axis=-1)`` (eq. 5, 12) to round-off, with one log10 per
    :data:`LOG_GROUP` values: sum_k log10(ms_k) = sum_g log10(prod_{k in g} ms_k). Rows whose
    group products leave double precision's normal range are done value by value.
    (..., n) -> (...)."""
    ms_in = np.asarray(mean_square_pa2, dtype=float)
    ms = ms_in.reshape(-1, ms_in.shape[-1])
    ms = np.maximum(ms, _MS_FLOOR_PA2)
    n = ms.shape[1]
    full = n - n % LOG_GROUP
    prod = ms[:, 0:full:LOG_GROUP].copy()
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        for k in range(1, LOG_GROUP):
            prod *= ms[:, k:full:LOG_GROUP]
        total = np.log10(prod).sum(axis=1) + np.log10(ms[:, full:]).sum(axis=1)
    bad = ~np.isfinite(total) | (prod.min(axis=1, initial=1.0) < np.finfo(float).tiny)
    if bad.any():
        total[bad] = np.log10(ms[bad]).sum(axis=1)
    out: FloatArray = 10.0 * (total / n - np.log10(P_REF_PA**2))
    return out.reshape(ms_in.shape[:-1])


def energy_mean_db(spl: ArrayLike, axis: int = -1) -> FloatArray | np.float64:
    """SPL of the mean of the mean-square pressures (energy average)."""
    out: FloatArray | np.float64 = 10.0 * np.log10(
        np.mean(10.0 ** (np.asarray(spl) / 10.0), axis=axis)
    )
    return out


def a_weighting_db(frequency_hz: ArrayLike) -> FloatArray:
    """IEC 61672-1 A-weighting A(f) [dB], normalised to 0 dB at 1 kHz."""
    f2 = np.asarray(frequency_hz, dtype=float) ** 2
    num = 12194.0**2 * f2**2
    den = (f2 + 20.6**2) * np.sqrt((f2 + 107.7**2) * (f2 + 737.9**2)) * (f2 + 12194.0**2)
    with np.errstate(divide="ignore"):
        out: FloatArray = 20.0 * np.log10(num / den) + 2.00
    return out


def absorption_db_per_m(
    frequency_hz: ArrayLike,
    temperature_k: float,
    relative_humidity: float,
    pressure_pa: float = P0_PA,
) -> FloatArray:
    """Pure-tone atmospheric absorption coefficient alpha [dB/m], ISO 9613-1 eq. (3)-(5).

    ``relative_humidity`` is a fraction (0.7 = 70 %).
    """
    f = np.asarray(frequency_hz, dtype=float)
    pr = pressure_pa / P0_PA
    t_ratio = temperature_k / 293.15
    psat = 10.0 ** (-6.8346 * (273.16 / temperature_k) ** 1.261 + 4.6151)
    h = 100.0 * relative_humidity * psat / pr  # molar concentration of water vapour [%]
    fr_o = pr * (24.0 + 4.04e4 * h * (0.02 + h) / (0.391 + h))
    fr_n = pr * t_ratio**-0.5 * (9.0 + 280.0 * h * np.exp(-4.170 * (t_ratio ** (-1.0 / 3.0) - 1.0)))
    out: FloatArray = (
        8.686
        * f**2
        * (
            1.84e-11 / pr * t_ratio**0.5
            + t_ratio**-2.5
            * (
                0.01275 * np.exp(-2239.1 / temperature_k) / (fr_o + f**2 / fr_o)
                + 0.1068 * np.exp(-3352.0 / temperature_k) / (fr_n + f**2 / fr_n)
            )
        )
    )
    return out


def image_observers_m(observers_m: ArrayLike, ground_z_m: float) -> FloatArray:
    """Mirror images of observers in the ground plane z = ground_z_m (rigid-ground reflection:
    the field of the image source at the real observer equals the field of the real source at
    the image observer)."""
    obs = np.array(observers_m, dtype=float)
    obs[:, 2] = 2.0 * ground_z_m - obs[:, 2]
    return obs


def sound_power_w(
    mean_square_pa2: ArrayLike, area_m2: ArrayLike, density_kg_m3: float, speed_of_sound_m_s: float
) -> FloatArray:
    """Radiated sound power through a far-field surface, W = sum p_rms^2 dS / (rho c) [W]."""
    out: FloatArray = (np.asarray(mean_square_pa2) * np.asarray(area_m2)).sum(-1) / (
        density_kg_m3 * speed_of_sound_m_s
    )
    return out


def sound_power_level_db(power_w: ArrayLike) -> FloatArray:
    """PWL re 1 pW."""
    out: FloatArray = 10.0 * np.log10(np.maximum(np.asarray(power_w, dtype=float), 1e-30) / 1e-12)
    return out
