"""Observers: ground-plane grids, hemispheres, point lists, and azimuthal sectors.

Azimuth phi = atan2(y, x): 0 on +x (forward), positive counter-clockwise seen from above. A
sector [phi_min, phi_max] may wrap through 0 (-20..20 deg equals 340..20 deg). Sector radii are
horizontal distances from the vehicle's vertical axis (the origin of the acoustic frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .typing import ArrayLike, BoolArray, FloatArray

TWO_PI = 2 * np.pi


@dataclass(frozen=True, eq=False)
class ObserverGrid:
    """A rectangular horizontal grid of observers at height ``z_m`` (ground plane).

    ``points_m`` is ordered row-major over (y, x), so ``values.reshape(shape)`` gives a
    (ny, nx) map with ``x_m`` along columns and ``y_m`` along rows.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: float

    @property
    def shape(self) -> tuple[int, int]:
        return (self.y_m.size, self.x_m.size)

    @property
    def points_m(self) -> np.ndarray:
        xx, yy = np.meshgrid(self.x_m, self.y_m)
        return np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, self.z_m)], axis=1)

    @property
    def n_points(self) -> int:
        return self.x_m.size * self.y_m.size


def _axis(lo: float, hi: float, spacing: float, name: str) -> np.ndarray:
    n = int(np.floor((hi - lo) / spacing + 1e-9)) + 1
    return lo + spacing * np.arange(n)


def ground_plane(
    x_min_m: float, x_max_m: float, y_min_m: float, y_max_m: float, spacing_m: float, depth_m: float
) -> ObserverGrid:
    """Observers every ``spacing_m`` on the rectangle [x_min, x_max] x [y_min, y_max] at
    ``depth_m`` below the rotor plane (z = -depth_m)."""
    vals = np.array([x_min_m, x_max_m, y_min_m, y_max_m, spacing_m, depth_m], dtype=float)
    if not np.all(np.isfinite(vals)):
        raise ValueError("ground plane parameters contain NaN or inf")
    if spacing_m <= 0:
        raise ValueError(f"grid spacing must be positive, got {spacing_m}")
    if x_max_m <= x_min_m or y_max_m <= y_min_m:
        raise ValueError("ground plane extent must have max > min in x and y")
    if depth_m <= 0:
        raise ValueError(f"plane depth below the vehicle must be positive, got {depth_m}")
    return ObserverGrid(
        _axis(x_min_m, x_max_m, spacing_m, "x"),
        _axis(y_min_m, y_max_m, spacing_m, "y"),
        -float(depth_m),
    )


#: The paper's ground planes [m]: (x_min, x_max, y_min, y_max, spacing, depth below the rotor
#: plane). The spacing is a choice (the paper does not state its grid).
PAPER_PLANES_M: dict[str, tuple[float, float, float, float, float, float]] = {
    "hover": (-50.0, 50.0, -50.0, 50.0, 1.0, 25.0),
    "level": (-200.0, 250.0, -150.0, 150.0, 10.0, 150.0),
}


def paper_plane(
    flight_mode: str, spacing_m: float | None = None, depth_m: float | None = None
) -> ObserverGrid:
    """The paper's ground planes (Tables 3 and 5, :data:`PAPER_PLANES_M`): hover 100 m x 100 m
    centred, 25 m below, 1 m spacing; forward flight x -200..250 m, y -150..150 m, 150 m below,
    10 m spacing."""
    x0, x1, y0, y1, spacing, depth = PAPER_PLANES_M["hover" if flight_mode == "hover" else "level"]
    return ground_plane(x0, x1, y0, y1, spacing_m or spacing, depth_m or depth)


@dataclass(frozen=True, eq=False)
class Hemisphere:
    """Observers on a (lower) hemisphere with the solid-angle area each represents."""

    points_m: np.ndarray
    area_m2: np.ndarray
    radius_m: float


def hemisphere(
    radius_m: float = 14.5, resolution_rad: float = np.radians(5.0), lower: bool = True
) -> Hemisphere:
    """Cell-centred observers on the lower (or upper) hemisphere of ``radius_m`` about the
    origin, at ``resolution_rad`` in polar angle and azimuth, with their areas (which sum to
    2 pi R^2) for sound-power integration."""
    if not (np.isfinite(radius_m) and radius_m > 0):
        raise ValueError("hemisphere radius must be positive")
    n_pol = max(1, int(round(0.5 * np.pi / resolution_rad)))
    n_az = max(4, int(round(TWO_PI / resolution_rad)))
    edges = np.linspace(0.0, 0.5 * np.pi, n_pol + 1)
    theta = 0.5 * (edges[1:] + edges[:-1])  # from the vertical axis
    phi = TWO_PI * (np.arange(n_az) + 0.5) / n_az
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    sign = -1.0 if lower else 1.0
    pts = radius_m * np.stack(
        [np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), sign * np.cos(th)], axis=-1
    ).reshape(-1, 3)
    band = radius_m**2 * (np.cos(edges[:-1]) - np.cos(edges[1:])) * TWO_PI / n_az
    area = np.repeat(band, n_az)
    return Hemisphere(points_m=pts, area_m2=area, radius_m=float(radius_m))


def point_list(points_m: ArrayLike) -> FloatArray:
    """Validate an explicit (n, 3) list of observer positions [m]."""
    pts = np.atleast_2d(np.asarray(points_m, dtype=float))
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError("observer points must be (n, 3) coordinates x, y, z in metres")
    if not np.all(np.isfinite(pts)):
        raise ValueError("observer points contain NaN or inf")
    return pts


def azimuth_rad(points_m: ArrayLike) -> FloatArray:
    pts = np.atleast_2d(points_m)
    out: FloatArray = np.arctan2(pts[:, 1], pts[:, 0])
    return out


@dataclass(frozen=True)
class Sector:
    """An azimuthal sector of the ground, possibly wrapping through 0.

    Parameters
    ----------
    az_min_rad, az_max_rad : bounds, counter-clockwise from +x; the sector runs
        counter-clockwise from az_min to az_max.
    r_min_m, r_max_m : horizontal-distance bounds from the vehicle axis [m].
    label : a name for tables.
    """

    az_min_rad: float
    az_max_rad: float
    r_min_m: float = 0.0
    r_max_m: float = np.inf
    label: str = ""

    def __post_init__(self) -> None:
        for name in ("az_min_rad", "az_max_rad", "r_min_m"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"sector {name} is NaN or inf")
        if np.isnan(self.r_max_m) or self.r_max_m <= self.r_min_m or self.r_min_m < 0:
            raise ValueError("sector radii need 0 <= r_min_m < r_max_m")
        if self.width_rad <= 0:
            raise ValueError("sector has zero width")

    @classmethod
    def from_degrees(
        cls,
        az_min_deg: float,
        az_max_deg: float,
        r_min_m: float = 0.0,
        r_max_m: float = np.inf,
        label: str | None = None,
    ) -> Sector:
        if not (np.isfinite(az_min_deg) and np.isfinite(az_max_deg)):
            raise ValueError("sector azimuths must be finite numbers")
        if abs(az_max_deg - az_min_deg) > 360:
            raise ValueError("a sector spans at most 360 degrees")
        return cls(
            np.radians(az_min_deg),
            np.radians(az_max_deg),
            r_min_m,
            r_max_m,
            label if label is not None else f"{az_min_deg:g} to {az_max_deg:g}",
        )

    @property
    def width_rad(self) -> float:
        w = np.mod(self.az_max_rad - self.az_min_rad, TWO_PI)
        if w == 0 and self.az_max_rad != self.az_min_rad:
            w = TWO_PI
        return float(w)

    @property
    def az_min_deg(self) -> float:
        return float(np.degrees(self.az_min_rad))

    @property
    def az_max_deg(self) -> float:
        return float(np.degrees(self.az_max_rad))

    def contains(self, points_m: ArrayLike) -> BoolArray:
        """Boolean mask of the observers inside the sector (boundaries included)."""
        pts = np.atleast_2d(np.asarray(points_m, dtype=float))
        rel = np.mod(azimuth_rad(pts) - self.az_min_rad, TWO_PI)
        in_az = (rel <= self.width_rad + 1e-12) | (rel >= TWO_PI - 1e-12)
        r = np.hypot(pts[:, 0], pts[:, 1])
        out: BoolArray = in_az & (r >= self.r_min_m) & (r <= self.r_max_m)
        return out

    def mask(self, points_m: ArrayLike) -> BoolArray:
        """Like :meth:`contains`, but an empty selection is an error."""
        m = self.contains(points_m)
        if not m.any():
            raise ValueError(
                f"sector {self.label or ''} [{self.az_min_deg:g}, "
                f"{self.az_max_deg:g}] deg contains no observer of the plane"
            )
        return m


def sector_set(name: str) -> list[Sector]:
    """The paper's sector sets: ``"hover"`` (nine 40-degree sectors [-20 + 40k, 20 + 40k] out
    to the plane's edge, Table 4) and ``"level"`` (front [-20, 20], port [70, 110] and
    starboard [-110, -70] within 200 m, Table 6)."""
    if name == "hover":
        return [Sector.from_degrees(-20 + 40 * k, 20 + 40 * k) for k in range(9)]
    if name in ("level", "forward", "climb"):
        return [
            Sector.from_degrees(-20, 20, r_max_m=200.0, label="front"),
            Sector.from_degrees(70, 110, r_max_m=200.0, label="port"),
            Sector.from_degrees(-110, -70, r_max_m=200.0, label="starboard"),
        ]
    raise KeyError(f"unknown sector set {name!r}; known: hover, level")
