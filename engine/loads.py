"""Blade loads of one rotor over one revolution: the hand-over from aerodynamics to acoustics.

The aerodynamic models (the analytic hover estimate in :mod:`engine.analytic`, blade-element
theory in :mod:`engine.aero`) produce a :class:`RotorLoads`; :func:`engine.acoustics.sources.
rotor_sources` turns it into compact acoustic sources.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .typing import ArrayLike


@dataclass(frozen=True, eq=False)
class RotorLoads:
    """Loads on blade 0 of a rotor at uniformly spaced blade azimuths, in the body frame.

    In an isolated rotor's periodic state every blade sees the same loads at the same azimuth,
    so blade 0 describes the rotor.

    Parameters
    ----------
    r_m : (n_elem,) radial positions of the compact elements [m].
    dr_m : (n_elem,) spanwise widths of the elements [m].
    section_area_m2 : (n_elem,) airfoil cross-section area of each element [m^2] (thickness
        noise).
    force_on_blade_n : (n_az, n_elem, 3) aerodynamic force on each element [N], body-frame
        components, at blade azimuths psi_m = 2*pi*m/n_az (psi counter-clockwise from +x about
        the hub, whatever the rotation direction).
    axisymmetric : True when the loads are steady in the rotating frame (hover or axial
        flight): the acoustics may then use the rotor's azimuthal symmetry.
    """

    r_m: np.ndarray
    dr_m: np.ndarray
    section_area_m2: np.ndarray
    force_on_blade_n: np.ndarray
    axisymmetric: bool = False

    def __post_init__(self) -> None:
        r = np.atleast_1d(np.asarray(self.r_m, dtype=float))
        f = np.asarray(self.force_on_blade_n, dtype=float)
        if f.ndim != 3 or f.shape[1:] != (r.size, 3):
            raise ValueError(f"force_on_blade_n must have shape (n_az, {r.size}, 3), got {f.shape}")
        for name in ("dr_m", "section_area_m2"):
            v = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if v.shape != r.shape:
                raise ValueError(f"{name} must have shape {r.shape}")
            object.__setattr__(self, name, v)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(r))):
            raise ValueError("loads contain NaN or inf")
        object.__setattr__(self, "r_m", r)
        object.__setattr__(self, "force_on_blade_n", f)

    @property
    def n_azimuth(self) -> int:
        return int(self.force_on_blade_n.shape[0])

    @property
    def azimuth_rad(self) -> np.ndarray:
        return 2 * np.pi * np.arange(self.n_azimuth) / self.n_azimuth

    @classmethod
    def steady(
        cls,
        direction: int,
        r_m: ArrayLike,
        dr_m: ArrayLike,
        section_area_m2: ArrayLike,
        thrust_n: ArrayLike,
        drag_n: ArrayLike,
        radial_n: ArrayLike | None = None,
        n_azimuth: int = 72,
    ) -> RotorLoads:
        """Azimuth-independent loads in blade components (hover, axial flight), rotated into
        body-frame components for a rotor turning in ``direction`` (+1 CCW, -1 CW).

        ``thrust_n`` acts along +z, ``drag_n`` opposes the blade's motion, ``radial_n`` points
        outward; each is (n_elem,) or a scalar. The result has ``axisymmetric=True``.
        """
        r = np.atleast_1d(np.asarray(r_m, dtype=float))
        ones = np.ones_like(r)
        radial = (0.0 if radial_n is None else np.asarray(radial_n, float)) * ones
        drag = np.asarray(drag_n, float) * ones
        thrust = np.asarray(thrust_n, float) * ones
        psi = 2 * np.pi * np.arange(n_azimuth) / n_azimuth
        e_r = np.stack([np.cos(psi), np.sin(psi), 0 * psi], -1)[:, None, :]
        e_motion = direction * np.stack([-np.sin(psi), np.cos(psi), 0 * psi], -1)[:, None, :]
        f = (
            radial[None, :, None] * e_r
            - drag[None, :, None] * e_motion
            + thrust[None, :, None] * np.array([0.0, 0.0, 1.0])
        )
        return cls(
            r_m=r,
            dr_m=np.asarray(dr_m, dtype=float),
            section_area_m2=np.asarray(section_area_m2, dtype=float),
            force_on_blade_n=f,
            axisymmetric=True,
        )
