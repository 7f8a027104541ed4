"""Compact acoustic source elements over one shaft period.

A :class:`CompactSources` holds, for one rotor, the positions of its compact (chordwise point)
source elements and the forces they exert on the fluid, sampled uniformly in source time over
one shaft revolution, together with each element's volume (for thickness noise). Every
aerodynamic model — the analytic hover estimate, blade-element theory, the vortex-wake model —
hands its loads to the acoustics through this one type.

Periodic data are band-limited in practice (circular motion is a single harmonic), so
trigonometric interpolation (:func:`fourier_resample`) moves them to any sampling exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import Rotor
from ..loads import RotorLoads
from ..typing import ArrayLike


def fourier_resample(samples: np.ndarray, n_out: int, axis: int = 0) -> np.ndarray:
    """Trigonometric interpolation of periodic, uniformly spaced real samples onto ``n_out``
    points over the same period.

    Exact for signals whose bandwidth is below both Nyquist limits. An even input's Nyquist bin
    is split evenly between +/- frequencies when upsampling, so real input stays real.
    """
    samples = np.asarray(samples, dtype=float)
    n_in = samples.shape[axis]
    if n_out == n_in:
        return samples.copy()
    spec = np.moveaxis(np.fft.rfft(samples, axis=axis), axis, 0)
    out = np.zeros((n_out // 2 + 1,) + spec.shape[1:], dtype=complex)
    if n_out > n_in:
        out[: spec.shape[0]] = spec
        if n_in % 2 == 0:
            out[n_in // 2] *= 0.5
    else:
        out[:] = spec[: n_out // 2 + 1]
        if n_out % 2 == 0:
            out[-1] = 2.0 * out[-1].real
    res = np.fft.irfft(out, n=n_out, axis=0) * (n_out / n_in)
    return np.moveaxis(res, 0, axis)


def fourier_derivative(
    samples: np.ndarray, period_s: float, order: int = 1, axis: int = 0
) -> np.ndarray:
    """Exact time derivative of a band-limited periodic signal sampled uniformly."""
    n = samples.shape[axis]
    spec = np.fft.rfft(samples, axis=axis)
    k = np.arange(spec.shape[axis])
    w = 1j * 2 * np.pi * k / period_s
    if n % 2 == 0:
        w[-1] = 0.0  # the Nyquist mode has no well-defined derivative
    shape = [1] * samples.ndim
    shape[axis] = -1
    return np.fft.irfft(spec * (w**order).reshape(shape), n=n, axis=axis)


@dataclass(frozen=True, eq=False)
class CompactSources:
    """Compact source elements of one rotor, sampled over one shaft period.

    Parameters
    ----------
    period_s : shaft period T = 2*pi/Omega [s]; samples sit at tau_j = j*T/n_t.
    position_m : (n_t, n_src, 3) element positions in the acoustic frame [m].
    force_on_fluid_n : (n_t, n_src, 3) force each element exerts on the fluid [N]
        (minus the aerodynamic force on the blade).
    volume_m3 : (n_src,) element volume, cross-section area x span width [m^3].
    mass_flux_kg_s : optional (n_t, n_src) point mass-source strength theta_p [kg/s] (the
        paper's eq. 6 monopole); None for blades, whose thickness noise comes from their volume.
    identical_blades : the sources describe blade 0 of this many identical, equally spaced
        blades (blade k is blade 0 advanced by k*T/B). 1 when every blade is listed.
    hub_m : (3,) rotor hub in the acoustic frame [m].
    direction : +1 counter-clockwise, -1 clockwise about +z.
    axisymmetric : the rotor axis is the acoustic z axis and loads are steady in the rotating
        frame, so the field at an observer rotated by alpha about the hub axis is the field at
        the original observer delayed by direction*alpha/Omega (hover symmetry).
    """

    period_s: float
    position_m: np.ndarray
    force_on_fluid_n: np.ndarray
    volume_m3: np.ndarray
    identical_blades: int = 1
    hub_m: np.ndarray = None  # type: ignore[assignment]  # None: the origin (set in __post_init__)
    direction: int = 1
    axisymmetric: bool = False
    mass_flux_kg_s: np.ndarray | None = None

    def __post_init__(self) -> None:
        pos = np.asarray(self.position_m, dtype=float)
        force = np.asarray(self.force_on_fluid_n, dtype=float)
        if pos.ndim != 3 or pos.shape[-1] != 3 or force.shape != pos.shape:
            raise ValueError("position_m and force_on_fluid_n must both be (n_t, n_src, 3)")
        vol = np.broadcast_to(np.asarray(self.volume_m3, dtype=float), (pos.shape[1],))
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(force))):
            raise ValueError("source data contain NaN or inf")
        object.__setattr__(self, "position_m", pos)
        object.__setattr__(self, "force_on_fluid_n", force)
        object.__setattr__(self, "volume_m3", np.array(vol))
        hub = np.zeros(3) if self.hub_m is None else np.asarray(self.hub_m, dtype=float)
        object.__setattr__(self, "hub_m", hub)
        if self.mass_flux_kg_s is not None:
            q = np.asarray(self.mass_flux_kg_s, dtype=float)
            if q.shape != pos.shape[:2] or not np.all(np.isfinite(q)):
                raise ValueError("mass_flux_kg_s must be finite with shape (n_t, n_src)")
            object.__setattr__(self, "mass_flux_kg_s", q)

    @property
    def n_samples(self) -> int:
        return int(self.position_m.shape[0])

    @property
    def n_sources(self) -> int:
        return int(self.position_m.shape[1])

    @property
    def omega_rad_s(self) -> float:
        return 2 * np.pi / self.period_s

    @property
    def tau_s(self) -> np.ndarray:
        return self.period_s * np.arange(self.n_samples) / self.n_samples

    def max_mach(
        self, speed_of_sound_m_s: float, medium_velocity_m_s: ArrayLike = (0.0, 0.0, 0.0)
    ) -> float:
        """Largest source Mach number relative to the medium."""
        v = fourier_derivative(self.position_m, self.period_s)
        rel = v - np.asarray(medium_velocity_m_s, dtype=float)
        return float(np.sqrt((rel**2).sum(-1)).max() / speed_of_sound_m_s)

    def resampled(self, n_t: int) -> CompactSources:
        """The same sources on ``n_t`` samples per period (exact trigonometric interpolation)."""
        if n_t == self.n_samples:
            return self
        return CompactSources(
            period_s=self.period_s,
            position_m=fourier_resample(self.position_m, n_t),
            force_on_fluid_n=fourier_resample(self.force_on_fluid_n, n_t),
            volume_m3=self.volume_m3,
            identical_blades=self.identical_blades,
            hub_m=self.hub_m,
            direction=self.direction,
            axisymmetric=self.axisymmetric,
            mass_flux_kg_s=None
            if self.mass_flux_kg_s is None
            else fourier_resample(self.mass_flux_kg_s, n_t),
        )

    def all_blades(self) -> CompactSources:
        """Expand ``identical_blades`` into explicit blades (time-shifted copies of blade 0)."""
        b = self.identical_blades
        if b == 1:
            return self
        n_t = self.n_samples
        if n_t % b:
            return self.resampled(b * (n_t // b + 1)).all_blades()
        step = n_t // b
        # blade k at tau is blade 0 at tau + k*T/B
        pos = np.concatenate([np.roll(self.position_m, -k * step, axis=0) for k in range(b)], 1)
        force = np.concatenate(
            [np.roll(self.force_on_fluid_n, -k * step, axis=0) for k in range(b)], 1
        )
        flux = (
            None
            if self.mass_flux_kg_s is None
            else np.concatenate(
                [np.roll(self.mass_flux_kg_s, -k * step, axis=0) for k in range(b)], 1
            )
        )
        return CompactSources(
            period_s=self.period_s,
            position_m=pos,
            force_on_fluid_n=force,
            volume_m3=np.tile(self.volume_m3, b),
            identical_blades=1,
            hub_m=self.hub_m,
            direction=self.direction,
            axisymmetric=self.axisymmetric,
            mass_flux_kg_s=flux,
        )


def _evaluate_periodic(samples: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """Trigonometric interpolant of samples at uniform angles 2*pi*m/n, evaluated at
    ``angles_rad`` (any values). samples: (n, ...) -> (len(angles), ...)."""
    n = samples.shape[0]
    if n == 1:
        return np.repeat(samples, len(angles_rad), axis=0)
    spec = np.fft.rfft(samples, axis=0) / n
    k = np.arange(spec.shape[0])
    weight = np.full(k.shape, 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    basis = np.exp(1j * np.outer(angles_rad, k)) * weight  # (n_angles, n_k)
    return np.real(np.tensordot(basis, spec, axes=(1, 0)))


def rotor_sources(
    rotor: Rotor,
    loads: RotorLoads,
    body_to_acoustic: np.ndarray | None = None,
    n_samples: int | None = None,
) -> CompactSources:
    """Compact sources of blade 0 of ``rotor`` carrying ``loads`` (B identical blades).

    Blade 0 sits at azimuth psi(tau) = initial_azimuth + direction * Omega * tau; its element at
    radius r is at hub + r (cos psi, sin psi, 0) in the body frame. Loads given at uniform blade
    azimuths are interpolated trigonometrically to psi(tau). ``body_to_acoustic`` (3x3) rotates
    body-frame vectors (positions about the origin, forces) into the acoustic frame.
    """
    n_t = int(n_samples or max(64, 2 * loads.n_azimuth))
    tau = rotor.period_s * np.arange(n_t) / n_t
    psi = rotor.initial_azimuth_rad + rotor.direction * rotor.omega_rad_s * tau
    radial = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=-1)  # (n_t, 3)
    pos = rotor.hub_m + loads.r_m[None, :, None] * radial[:, None, :]
    force_blade = _evaluate_periodic(loads.force_on_blade_n, np.mod(psi, 2 * np.pi))
    rot = np.eye(3) if body_to_acoustic is None else np.asarray(body_to_acoustic, dtype=float)
    tilted = not np.allclose(rot, np.eye(3))
    return CompactSources(
        period_s=rotor.period_s,
        position_m=pos @ rot.T,
        force_on_fluid_n=-(force_blade @ rot.T),
        volume_m3=loads.section_area_m2 * loads.dr_m,
        identical_blades=rotor.n_blades,
        hub_m=rot @ rotor.hub_m,
        direction=rotor.direction,
        axisymmetric=bool(loads.axisymmetric and not tilted),
    )
