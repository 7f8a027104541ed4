"""Blade, rotor and vehicle geometry in the body frame.

Frames and angles follow ``shared/conventions.md``:

* body frame: x forward, y to port, z up, origin at the centre of the rotor plane;
* rotor direction ``direction`` (the paper's chi): +1 counter-clockwise, -1 clockwise, seen
  from above;
* blade azimuth psi: counter-clockwise from +x about the rotor's own hub. Blade k of B sits at
  ``initial_azimuth_rad + direction * 2*pi*k/B`` at t = 0 and turns with ``direction * omega``.

Everything is SI; angles are radians. Degrees appear only at the edges (CSV columns, CLI, API).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .limits import RangeError, check_range
from .tables import parse_csv_table
from .typing import ArrayLike, FloatArray

#: Section area of a conventional (NACA 4-digit) airfoil per unit t*c: A = 0.685 t c.
NACA_AREA_OVER_TC = 0.685


class GeometryError(ValueError):
    """Invalid geometry input; the message says which field and why."""


def _in_range(name: str, values: Any, key: str | None = None) -> None:
    try:
        check_range(name, values, key)
    except RangeError as exc:
        raise GeometryError(str(exc)) from None


def _finite_array(name: str, values: ArrayLike) -> FloatArray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size < 2:
        raise GeometryError(f"{name} must be a 1-D table with at least 2 entries")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} contains NaN or inf")
    return arr


def _finite_scalar(name: str, value: Any) -> float:
    v = float(value)
    if not np.isfinite(v):
        raise GeometryError(f"{name} is NaN or inf")
    return v


@dataclass(frozen=True, eq=False)
class Blade:
    """One rotor blade described by spanwise tables over r/R.

    Parameters
    ----------
    radius_m : tip radius R [m], > 0.
    root_cutout_m : hub radius [m], 0 <= root_cutout_m < radius_m: the root loss is taken
        from it. The lifting span starts at the larger of it and the table's first station (a
        measured table usually starts outboard of the hub).
    r_over_R : strictly increasing stations of the tables [-], within [0, 1] (a last station
        rounded above 1 by up to 1e-6 is taken as 1).
    chord_over_R : chord / R at each station [-].
    twist_rad : geometric pitch at each station, without collective [rad].
    thickness_over_chord : section thickness / chord [-] (default 0.12 everywhere).
    area_over_c2 : section cross-section area / chord^2 [-] for the thickness noise; default
        ``NACA_AREA_OVER_TC * t/c`` (A = 0.685 t c, a NACA 4-digit section).

    Ranges (``engine.limits.RANGES``): radius_m, chord_over_R, thickness_over_chord,
    area_over_c2.
    """

    radius_m: float
    root_cutout_m: float
    r_over_R: np.ndarray
    chord_over_R: np.ndarray
    twist_rad: np.ndarray
    thickness_over_chord: np.ndarray | None = None
    area_over_c2: np.ndarray | None = None

    def __post_init__(self) -> None:
        radius = _finite_scalar("radius_m", self.radius_m)
        if radius <= 0:
            raise GeometryError(f"radius_m must be positive, got {radius}")
        cut = _finite_scalar("root_cutout_m", self.root_cutout_m)
        _in_range("radius_m", radius)
        if not 0 <= cut < radius:
            raise GeometryError(f"root_cutout_m must lie in [0, radius_m), got {cut}")
        x = _finite_array("r_over_R", self.r_over_R)
        if np.any(np.diff(x) <= 0):
            raise GeometryError("r_over_R must be strictly increasing (monotonic table)")
        if x[0] < 0 or x[-1] > 1 + 1e-6:
            raise GeometryError("r_over_R must lie within [0, 1]")
        if x[-1] > 1:  # a tip station rounded up (e.g. to 6 decimals)
            x = x.copy()
            x[-1] = 1.0
        if x[0] >= 1:
            raise GeometryError("r_over_R needs stations inboard of the tip")
        chord = _finite_array("chord_over_R", self.chord_over_R)
        twist = _finite_array("twist_rad", self.twist_rad)
        tc = (
            np.full_like(x, 0.12)
            if self.thickness_over_chord is None
            else _finite_array("thickness_over_chord", self.thickness_over_chord)
        )
        area = (
            None if self.area_over_c2 is None else _finite_array("area_over_c2", self.area_over_c2)
        )
        for name, arr in (
            ("chord_over_R", chord),
            ("twist_rad", twist),
            ("thickness_over_chord", tc),
            ("area_over_c2", area),
        ):
            if arr is not None and arr.shape != x.shape:
                raise GeometryError(f"{name} has {arr.size} entries, r_over_R has {x.size}")
        if np.any(chord <= 0):
            raise GeometryError("chord_over_R must be positive")
        _in_range("chord_over_R", chord)
        _in_range("twist_deg", np.degrees(twist))
        if np.any(tc < 0):
            raise GeometryError("thickness_over_chord must be non-negative")
        _in_range("thickness_over_chord", tc)
        if area is not None:
            _in_range("area_over_c2", area)
        if cut / radius >= x[-1]:
            raise GeometryError("root_cutout_m lies outboard of the table's last station")
        object.__setattr__(self, "radius_m", radius)
        object.__setattr__(self, "root_cutout_m", cut)
        object.__setattr__(self, "r_over_R", x)
        object.__setattr__(self, "chord_over_R", chord)
        object.__setattr__(self, "twist_rad", twist)
        object.__setattr__(self, "thickness_over_chord", tc)
        object.__setattr__(self, "area_over_c2", area)

    # -- spanwise interpolation ------------------------------------------------------------
    def chord_m(self, r_m: ArrayLike) -> FloatArray:
        """Chord [m] at radius ``r_m`` (linear interpolation in r/R)."""
        out: FloatArray = self.radius_m * np.interp(
            np.asarray(r_m) / self.radius_m, self.r_over_R, self.chord_over_R
        )
        return out

    def twist_at(self, r_m: ArrayLike) -> FloatArray:
        """Geometric pitch without collective [rad] at radius ``r_m``."""
        out: FloatArray = np.interp(np.asarray(r_m) / self.radius_m, self.r_over_R, self.twist_rad)
        return out

    @property
    def thickness_table(self) -> FloatArray:
        """Thickness / chord at the table's stations (filled in by the constructor)."""
        tc = self.thickness_over_chord
        assert tc is not None
        return tc

    def thickness_ratio_at(self, r_m: ArrayLike) -> FloatArray:
        """Thickness-to-chord ratio [-] at radius ``r_m``."""
        out: FloatArray = np.interp(
            np.asarray(r_m) / self.radius_m, self.r_over_R, self.thickness_table
        )
        return out

    @property
    def lifting_start_m(self) -> float:
        """Inner end of the lifting span [m]: the hub radius, or the table's first station if
        the table starts further out."""
        return max(self.root_cutout_m, float(self.r_over_R[0]) * self.radius_m)

    def section_area_m2(self, r_m: ArrayLike) -> FloatArray:
        """Cross-section area [m^2] at radius ``r_m`` (the thickness source's volume per span).

        ``area_over_c2 * c^2`` when the blade has that column, else A = 0.685 t c, the area of
        a NACA 4-digit section per unit t*c (``NACA_AREA_OVER_TC``).
        """
        c = self.chord_m(r_m)
        if self.area_over_c2 is not None:
            x = np.asarray(r_m) / self.radius_m
            area: FloatArray = np.interp(x, self.r_over_R, self.area_over_c2) * c * c
            return area
        out: FloatArray = NACA_AREA_OVER_TC * self.thickness_ratio_at(r_m) * c * c
        return out

    def solidity(self, n_blades: int) -> float:
        """Rotor solidity B * (blade area over the lifting span) / (pi R^2)."""
        x0 = self.lifting_start_m / self.radius_m
        xs = np.concatenate([[x0], self.r_over_R[self.r_over_R > x0]])
        cs = np.interp(xs, self.r_over_R, self.chord_over_R)
        return float(n_blades * np.sum(0.5 * (cs[1:] + cs[:-1]) * np.diff(xs)) / np.pi)

    def elements(self, n_elements: int) -> tuple[np.ndarray, np.ndarray]:
        """Spanwise element centres and widths [m] over the lifting span.

        Half-cosine spacing clusters elements at the tip, where loading changes fastest. The
        span runs from :attr:`lifting_start_m` to the tip.
        Returns ``(r_m, dr_m)``, each of shape (n_elements,).
        """
        if n_elements < 1:
            raise GeometryError("n_elements must be >= 1")
        # half-cosine spacing: coarse near the root, fine near the tip
        r0 = self.lifting_start_m
        edges = r0 + (self.radius_m - r0) * np.sin(
            0.5 * np.pi * np.linspace(0.0, 1.0, n_elements + 1)
        )
        return 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)

    def with_twist(self, twist_rad: ArrayLike) -> Blade:
        return replace(self, twist_rad=np.asarray(twist_rad, dtype=float))

    # -- CSV --------------------------------------------------------------------------------
    @classmethod
    def from_csv_text(cls, text: str, radius_m: float, root_cutout_m: float) -> Blade:
        """Build a blade from CSV text with columns ``r_over_R, chord_over_R, twist_deg``
        and optionally ``thickness_over_chord`` and ``area_over_c2`` (section area / chord^2).
        Reading the file is the caller's job."""
        data, names = parse_csv_table(
            text, "blade", ("r_over_R", "chord_over_R", "twist_deg"), GeometryError
        )
        tc = data["thickness_over_chord"] if "thickness_over_chord" in names else None
        area = data["area_over_c2"] if "area_over_c2" in names else None
        return cls(
            radius_m=radius_m,
            root_cutout_m=root_cutout_m,
            r_over_R=data["r_over_R"],
            chord_over_R=data["chord_over_R"],
            twist_rad=np.radians(data["twist_deg"]),
            thickness_over_chord=tc,
            area_over_c2=area,
        )

    def to_csv_text(self) -> str:
        lines = ["r_over_R,chord_over_R,twist_deg,thickness_over_chord"]
        for x, c, t, tc in zip(
            self.r_over_R,
            self.chord_over_R,
            np.degrees(self.twist_rad),
            self.thickness_table,
            strict=False,
        ):
            lines.append(f"{x:.6f},{c:.6f},{t:.6f},{tc:.6f}")
        return "\n".join(lines) + "\n"


@dataclass(frozen=True, eq=False)
class Rotor:
    """A rotor: blade, blade count, speed, direction, hub position and settings.

    Parameters
    ----------
    blade : the blade shared by all B blades.
    n_blades : B >= 1.
    omega_rad_s : rotational speed magnitude [rad/s], > 0.
    direction : +1 counter-clockwise, -1 clockwise (seen from above).
    hub_m : hub position (x, y, z) in the body frame [m].
    collective_rad : collective pitch added to the blade twist [rad].
    initial_azimuth_rad : azimuth psi of blade 0 at t = 0 [rad] (the paper's Psi_i, eq. 2).
    """

    blade: Blade
    n_blades: int
    omega_rad_s: float
    direction: int
    hub_m: np.ndarray
    collective_rad: float = 0.0
    initial_azimuth_rad: float = 0.0

    def __post_init__(self) -> None:
        if int(self.n_blades) != self.n_blades or self.n_blades < 1:
            raise GeometryError(f"n_blades must be an integer >= 1, got {self.n_blades}")
        omega = _finite_scalar("omega_rad_s", self.omega_rad_s)
        if omega <= 0:
            raise GeometryError(f"omega_rad_s must be positive, got {omega}")
        _in_range("omega_rad_s", omega)
        if self.direction not in (1, -1):
            raise GeometryError(f"direction must be +1 (CCW) or -1 (CW), got {self.direction}")
        hub = np.asarray(self.hub_m, dtype=float)
        if hub.shape != (3,) or not np.all(np.isfinite(hub)):
            raise GeometryError("hub_m must be 3 finite coordinates")
        _in_range("hub_m", hub, "position_m")
        _in_range("solidity", self.blade.solidity(int(self.n_blades)))
        object.__setattr__(self, "n_blades", int(self.n_blades))
        object.__setattr__(self, "omega_rad_s", omega)
        object.__setattr__(self, "hub_m", hub)
        object.__setattr__(
            self, "collective_rad", _finite_scalar("collective_rad", self.collective_rad)
        )
        object.__setattr__(
            self,
            "initial_azimuth_rad",
            _finite_scalar("initial_azimuth_rad", self.initial_azimuth_rad),
        )

    @property
    def radius_m(self) -> float:
        return self.blade.radius_m

    @property
    def period_s(self) -> float:
        """Duration of one revolution [s]."""
        return 2 * np.pi / self.omega_rad_s

    def blade_azimuths_rad(self, t_s: ArrayLike) -> FloatArray:
        """Azimuth of every blade at times ``t_s``: shape (..., B)."""
        k = np.arange(self.n_blades)
        t = np.asarray(t_s, dtype=float)[..., None]
        out: FloatArray = self.initial_azimuth_rad + self.direction * (
            2 * np.pi * k / self.n_blades + self.omega_rad_s * t
        )
        return out


@dataclass(frozen=True, eq=False)
class Vehicle:
    """A multirotor: rotors, mass, centre of gravity and airframe drag data.

    Parameters
    ----------
    name : label.
    rotors : tuple of at least 2 rotors with non-overlapping discs.
    mass_kg : vehicle mass [kg], > 0.
    cg_m : centre of gravity in the body frame [m].
    fuselage_drag_area_m2 : equivalent flat-plate area f of the fuselage [m^2].
    fuselage_cp_m : fuselage centre of pressure in the body frame [m] (below the CG).
    boom_drag_area_m2 : total flat-plate area of the booms, acting at the rotor-plane centre.
    """

    name: str
    rotors: tuple[Rotor, ...]
    mass_kg: float
    cg_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    fuselage_drag_area_m2: float = 0.0
    fuselage_cp_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    boom_drag_area_m2: float = 0.0

    def __post_init__(self) -> None:
        rotors = tuple(self.rotors)
        if len(rotors) < 2:
            raise GeometryError(f"a multirotor needs at least 2 rotors, got {len(rotors)}")
        mass = _finite_scalar("mass_kg", self.mass_kg)
        if mass <= 0:
            raise GeometryError(f"mass_kg must be positive, got {mass}")
        _in_range("mass_kg", mass)
        for name in ("cg_m", "fuselage_cp_m"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise GeometryError(f"{name} must be 3 finite coordinates")
            _in_range(name, v, "position_m")
            object.__setattr__(self, name, v)
        for name in ("fuselage_drag_area_m2", "boom_drag_area_m2"):
            area = _finite_scalar(name, getattr(self, name))
            if area < 0:
                raise GeometryError(f"{name} must be non-negative")
            object.__setattr__(self, name, area)
        for i in range(len(rotors)):
            for j in range(i + 1, len(rotors)):
                a, b = rotors[i], rotors[j]
                d = np.linalg.norm(a.hub_m[:2] - b.hub_m[:2])
                if d < a.radius_m + b.radius_m - 1e-9 and abs(a.hub_m[2] - b.hub_m[2]) < 1e-9:
                    raise GeometryError(
                        f"rotor discs {i + 1} and {j + 1} overlap: hubs {d:.3f} m apart, "
                        f"radii {a.radius_m:.3f} + {b.radius_m:.3f} m"
                    )
        object.__setattr__(self, "rotors", rotors)
        object.__setattr__(self, "mass_kg", mass)

    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def n_blades(self) -> int:
        """Common blade count B (the phase period is 2*pi/B); error if rotors differ."""
        counts = {r.n_blades for r in self.rotors}
        if len(counts) != 1:
            raise GeometryError("rotors have different blade counts; no common phase period")
        return counts.pop()

    @property
    def omega_rad_s(self) -> float:
        """Common shaft speed; synchronisation needs every rotor at the same Omega."""
        speeds = np.array([r.omega_rad_s for r in self.rotors])
        if np.ptp(speeds) > 1e-9 * speeds.max():
            raise GeometryError("rotors turn at different speeds; phases cannot be held")
        return float(speeds[0])

    @property
    def directions(self) -> np.ndarray:
        return np.array([r.direction for r in self.rotors])

    @property
    def hubs_m(self) -> np.ndarray:
        return np.array([r.hub_m for r in self.rotors])

    def with_rotors(self, rotors: Iterable[Rotor]) -> Vehicle:
        return replace(self, rotors=tuple(rotors))

    def with_collectives(self, collectives_rad: ArrayLike) -> Vehicle:
        c = np.broadcast_to(np.asarray(collectives_rad, dtype=float), (self.n_rotors,))
        return self.with_rotors(
            replace(r, collective_rad=float(ci)) for r, ci in zip(self.rotors, c, strict=False)
        )

    def with_phases(self, phases_rad: ArrayLike) -> Vehicle:
        """Set each rotor's initial azimuth from a phase vector Delta Psi (paper eq. 2):
        Psi_i = chi_i * Delta Psi_i."""
        ph = np.asarray(phases_rad, dtype=float)
        if ph.shape != (self.n_rotors,):
            raise GeometryError(
                f"phase vector has {ph.size} entries, vehicle has {self.n_rotors} rotors"
            )
        return self.with_rotors(
            replace(r, initial_azimuth_rad=float(r.direction * p))
            for r, p in zip(self.rotors, ph, strict=False)
        )

    def mirrored(self) -> Vehicle:
        """Mirror image about the x-z plane (y -> -y, rotation reversed)."""
        flip = np.array([1.0, -1.0, 1.0])
        return replace(
            self,
            rotors=tuple(
                replace(
                    r,
                    hub_m=r.hub_m * flip,
                    direction=-r.direction,
                    initial_azimuth_rad=-r.initial_azimuth_rad,
                )
                for r in self.rotors
            ),
            cg_m=self.cg_m * flip,
            fuselage_cp_m=self.fuselage_cp_m * flip,
        )
