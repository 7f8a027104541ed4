"""Flight conditions: hover, level forward flight, steady climb or descent."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .atmosphere import Atmosphere, isa

FLIGHT_MODES = ("hover", "level", "climb")


@dataclass(frozen=True)
class FlightCondition:
    """A steady flight state of the vehicle.

    Parameters
    ----------
    mode : "hover", "level" or "climb" (climb also covers descent with a negative rate).
    airspeed_m_s : true airspeed along the flight path's horizontal direction (+x) [m/s].
    climb_rate_m_s : vertical speed, positive up [m/s].
    altitude_m : altitude of the vehicle for the atmosphere [m].
    isa_offset_k : ISA temperature offset [K] (the paper uses +8 K).
    height_above_ground_m : height of the rotor plane above the ground plane [m].
    """

    mode: str = "hover"
    airspeed_m_s: float = 0.0
    climb_rate_m_s: float = 0.0
    altitude_m: float = 25.0
    isa_offset_k: float = 8.0
    height_above_ground_m: float = 25.0

    def __post_init__(self) -> None:
        if self.mode not in FLIGHT_MODES:
            raise ValueError(f"flight mode must be one of {FLIGHT_MODES}, got {self.mode!r}")
        for name in (
            "airspeed_m_s",
            "climb_rate_m_s",
            "altitude_m",
            "isa_offset_k",
            "height_above_ground_m",
        ):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"{name} is NaN or inf")
        if self.airspeed_m_s < 0:
            raise ValueError("airspeed_m_s must be non-negative")
        if self.height_above_ground_m <= 0:
            raise ValueError("height_above_ground_m must be positive")
        if self.mode == "hover" and (self.airspeed_m_s != 0 or self.climb_rate_m_s != 0):
            raise ValueError("hover has zero airspeed and climb rate")

    @property
    def atmosphere(self) -> Atmosphere:
        return isa(self.altitude_m, self.isa_offset_k)

    @property
    def velocity_m_s(self) -> np.ndarray:
        """Vehicle velocity in the local horizontal frame (x forward, z up) [m/s]."""
        return np.array([self.airspeed_m_s, 0.0, self.climb_rate_m_s])

    @property
    def medium_velocity_m_s(self) -> np.ndarray:
        """Velocity of the air relative to the vehicle-fixed acoustic frame: -V (wind tunnel)."""
        return -self.velocity_m_s


def paper_hover() -> FlightCondition:
    """Paper Table 3: hover 25 m above ground, ISA + 8 K."""
    return FlightCondition(
        mode="hover", altitude_m=25.0, isa_offset_k=8.0, height_above_ground_m=25.0
    )


def paper_level(airspeed_m_s: float = 28.33) -> FlightCondition:
    """Paper Table 5: level flight at 28.33 m/s, 150 m above ground, ISA + 8 K."""
    return FlightCondition(
        mode="level",
        airspeed_m_s=airspeed_m_s,
        altitude_m=150.0,
        isa_offset_k=8.0,
        height_above_ground_m=150.0,
    )
