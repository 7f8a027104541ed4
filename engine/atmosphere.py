"""International Standard Atmosphere (troposphere) with a temperature offset."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constants import G_M_S2, GAMMA_AIR, P0_PA, R_AIR_J_KG_K, T0_K
from .limits import check_range

LAPSE_K_M = 0.0065


@dataclass(frozen=True)
class Atmosphere:
    """Ambient state at one altitude.

    ``temperature_k``, ``pressure_pa``, ``density_kg_m3``, ``speed_of_sound_m_s``, and the
    inputs ``altitude_m`` and ``isa_offset_k`` that produced them.
    """

    altitude_m: float
    isa_offset_k: float
    temperature_k: float
    pressure_pa: float
    density_kg_m3: float
    speed_of_sound_m_s: float
    relative_humidity: float = 0.7


def isa(
    altitude_m: float = 0.0, isa_offset_k: float = 0.0, relative_humidity: float = 0.7
) -> Atmosphere:
    """ISA troposphere (0..11 km) with a temperature offset.

    The ambient temperature must lie in ``limits.RANGES["temperature_k"]`` (``RangeError``).
    The offset shifts temperature at constant pressure (the usual "ISA + dT" day): pressure
    follows the standard lapse, density follows from the ideal-gas law at the hot temperature.
    """
    h = float(altitude_m)
    if not np.isfinite(h) or not -500.0 <= h <= 11000.0:
        raise ValueError(f"altitude_m must be within -500..11000 m, got {altitude_m}")
    if not np.isfinite(isa_offset_k) or abs(isa_offset_k) > 60:
        raise ValueError(f"isa_offset_k must be within +-60 K, got {isa_offset_k}")
    t_std = T0_K - LAPSE_K_M * h
    p = P0_PA * (t_std / T0_K) ** (G_M_S2 / (LAPSE_K_M * R_AIR_J_KG_K))
    t = t_std + float(isa_offset_k)
    check_range("temperature_k", t)  # the offset and the altitude may each be in range alone
    rho = p / (R_AIR_J_KG_K * t)
    a = np.sqrt(GAMMA_AIR * R_AIR_J_KG_K * t)
    return Atmosphere(
        altitude_m=h,
        isa_offset_k=float(isa_offset_k),
        temperature_k=t,
        pressure_pa=p,
        density_kg_m3=rho,
        speed_of_sound_m_s=float(a),
        relative_humidity=float(relative_humidity),
    )
