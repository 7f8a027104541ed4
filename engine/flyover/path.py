"""A straight flight segment over flat ground and the exact retarded times to fixed receivers.

Ground frame: x, y horizontal (the project's frame: x forward along the track, y to port), z up,
ground at z = 0. The vehicle's reference point (the rotor-plane centre) moves uniformly,

    y(tau) = start + tau * v,    v = speed * (cos heading, sin heading, 0) + (0, 0, climb_rate),

for 0 <= tau <= duration. A receiver x hears at time t = tau + |x - y(tau)| / c what was emitted
at tau (medium at rest). For uniform motion this is a quadratic in tau, solved exactly:

    (|v|^2 - c^2) tau^2 + 2 (c^2 t - v.D) tau + |D|^2 - c^2 t^2 = 0,   D = x - start,

taking the root with tau <= t (the subsonic root is unique).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..flight import FlightCondition
from ..typing import ArrayLike, FloatArray


@dataclass(frozen=True)
class StraightPath:
    """A straight segment: level (climb_rate 0), climb (> 0) or descent (< 0).

    start_m : (3,) start point, z = height above ground [m].
    heading_rad : direction of the horizontal track from +x, counter-clockwise [rad].
    speed_m_s : horizontal speed (the airspeed in still air) [m/s].
    climb_rate_m_s : vertical speed, positive up [m/s].
    duration_s : time on the segment [s] (length / speed when moving).
    """

    start_m: tuple[float, float, float]
    heading_rad: float
    speed_m_s: float
    climb_rate_m_s: float
    duration_s: float

    def __post_init__(self) -> None:
        start = tuple(float(v) for v in self.start_m)
        if len(start) != 3 or not all(np.isfinite(start)):
            raise ValueError("start_m must be three finite coordinates")
        object.__setattr__(self, "start_m", start)
        for name in ("heading_rad", "speed_m_s", "climb_rate_m_s", "duration_s"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"{name} is NaN or inf")
        if self.speed_m_s < 0:
            raise ValueError("speed_m_s must be non-negative")
        if self.duration_s <= 0:
            raise ValueError("duration_s must be positive")
        end_z = start[2] + self.climb_rate_m_s * self.duration_s
        if start[2] <= 0 or end_z <= 0:
            raise ValueError("the path must stay above the ground (z > 0)")

    @classmethod
    def centred_track(
        cls,
        length_m: float,
        altitude_m: float,
        speed_m_s: float,
        climb_rate_m_s: float = 0.0,
        duration_s: float | None = None,
    ) -> StraightPath:
        """A track along +x centred on x = 0 (the CLI's path); ``duration_s`` only for hover."""
        if speed_m_s > 0:
            if not length_m > 0:
                raise ValueError("length_m must be positive")
            duration = length_m / speed_m_s
        elif duration_s is None:
            raise ValueError("a hovering pass (speed 0) needs duration_s")
        else:
            duration = float(duration_s)
        return cls(
            start_m=(-0.5 * speed_m_s * duration, 0.0, altitude_m),
            heading_rad=0.0,
            speed_m_s=speed_m_s,
            climb_rate_m_s=climb_rate_m_s,
            duration_s=duration,
        )

    @property
    def velocity_m_s(self) -> FloatArray:
        h = self.heading_rad
        return np.array(
            [self.speed_m_s * np.cos(h), self.speed_m_s * np.sin(h), self.climb_rate_m_s]
        )

    @property
    def length_m(self) -> float:
        return float(self.speed_m_s * self.duration_s)

    def position_m(self, tau_s: ArrayLike) -> FloatArray:
        """Vehicle reference point at time(s) tau: (...,) -> (..., 3) [m]."""
        tau = np.asarray(tau_s, dtype=float)
        out: FloatArray = np.asarray(self.start_m) + tau[..., None] * self.velocity_m_s
        return out

    def ground_to_acoustic(self) -> FloatArray:
        """Rotation taking ground-frame vectors to the acoustic frame (x along the track's
        heading, y to port, z up)."""
        c, s = np.cos(self.heading_rad), np.sin(self.heading_rad)
        return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])

    def flight_condition(self, isa_offset_k: float = 8.0) -> FlightCondition:
        """The steady flight state of the segment (one trim for the whole segment); the
        atmosphere is taken at the segment's mid height."""
        mid_z = self.start_m[2] + 0.5 * self.climb_rate_m_s * self.duration_s
        if self.speed_m_s == 0 and self.climb_rate_m_s == 0:
            mode = "hover"
        elif self.climb_rate_m_s == 0:
            mode = "level"
        else:
            mode = "climb"
        return FlightCondition(
            mode=mode,
            airspeed_m_s=self.speed_m_s,
            climb_rate_m_s=self.climb_rate_m_s,
            altitude_m=mid_z,
            isa_offset_k=isa_offset_k,
            height_above_ground_m=mid_z,
        )

    def emission_time_s(
        self, receivers_m: ArrayLike, t_s: ArrayLike, speed_of_sound_m_s: float
    ) -> FloatArray:
        """Exact emission time tau of the sound heard at receivers (R, 3) at times t (R, T)
        or (T,) (module docstring); the path is extended beyond its ends as a straight line."""
        x = np.asarray(receivers_m, dtype=float)
        t = np.broadcast_to(np.asarray(t_s, dtype=float), (x.shape[0], np.shape(t_s)[-1]))
        c = float(speed_of_sound_m_s)
        v = self.velocity_m_s
        d = x - np.asarray(self.start_m)
        a = float(v @ v) - c * c
        b = 2.0 * (c * c * t - (d @ v)[:, None])
        cc = (d * d).sum(-1)[:, None] - c * c * t * t
        if a == 0.0:  # (never for subsonic flight) kept for completeness
            raise ValueError("sonic path")
        disc = np.sqrt(np.maximum(b * b - 4 * a * cc, 0.0))
        # a < 0: the root with tau <= t is (-b + disc) / (2a)
        out: FloatArray = (-b + disc) / (2 * a)
        return out


@dataclass(frozen=True, eq=False)
class PassGeometry:
    """Receivers (R, 3) sampled at emission times tau (T,) of a path.

    t_s (R, T): exact reception times tau + r / c; distance_m (R, T): the real path length
    |x - y(tau)|; mach_r (R, T): v . r_hat / c (dt/dtau = 1 - mach_r, received frequency
    f / (1 - mach_r)); relative_m (R, T, 3): the receiver relative to the vehicle *at the
    reception time*, in the acoustic frame (the position in the vehicle-fixed, wind-tunnel
    frame at which the receiver samples the periodic field).
    """

    path: StraightPath
    receivers_m: FloatArray
    tau_s: FloatArray
    t_s: FloatArray
    distance_m: FloatArray
    mach_r: FloatArray
    relative_m: FloatArray


def pass_geometry(
    path: StraightPath, receivers_m: ArrayLike, tau_s: ArrayLike, speed_of_sound_m_s: float
) -> PassGeometry:
    """Exact reception times, path lengths, Mach numbers and relative positions."""
    x = np.atleast_2d(np.asarray(receivers_m, dtype=float))
    if x.shape[-1] != 3 or not np.all(np.isfinite(x)):
        raise ValueError("receivers_m must be finite (R, 3) coordinates")
    tau = np.asarray(tau_s, dtype=float)
    c = float(speed_of_sound_m_s)
    y = path.position_m(tau)  # (T, 3)
    d = x[:, None, :] - y[None]  # (R, T, 3)
    r = np.linalg.norm(d, axis=-1)
    if np.any(r <= 0):
        raise ValueError("a receiver lies on the flight path")
    t = tau[None] + r / c
    mach_r = (d @ path.velocity_m_s) / (c * r)
    rel_ground = x[:, None, :] - path.position_m(t)
    rel = rel_ground @ path.ground_to_acoustic().T
    return PassGeometry(path, x, tau, t, r, mach_r, rel)
