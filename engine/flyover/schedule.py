"""A phase schedule: relative phases at knots, interpolated on the torus.

Between knots k and k+1 every rotor's phase moves along the shorter arc of its phase circle
(period 2 pi / B):

    psi(tau) = psi_k + s * wrap(psi_{k+1} - psi_k),   s = (tau - t_k) / (t_{k+1} - t_k),

so its rate is constant on each interval and the largest rate over the whole schedule is
max_k |wrap(psi_{k+1} - psi_k)| / (t_{k+1} - t_k): a slew limit that holds at the knots holds
between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..phases import phase_period_rad, wrap_phase_rad
from ..typing import ArrayLike, FloatArray


@dataclass(frozen=True, eq=False)
class PhaseSchedule:
    """knot_times_s (K,) increasing; phases_rad (K, n_rot); n_blades B."""

    knot_times_s: FloatArray
    phases_rad: FloatArray
    n_blades: int

    def __post_init__(self) -> None:
        t = np.asarray(self.knot_times_s, dtype=float)
        ph = np.atleast_2d(np.asarray(self.phases_rad, dtype=float))
        if t.ndim != 1 or ph.shape[0] != t.size or t.size < 1:
            raise ValueError("one phase vector per knot is needed")
        if np.any(np.diff(t) <= 0):
            raise ValueError("knot times must increase")
        if not np.all(np.isfinite(ph)):
            raise ValueError("phases contain NaN or inf")
        object.__setattr__(self, "knot_times_s", t)
        object.__setattr__(self, "phases_rad", ph)

    @classmethod
    def constant(
        cls, phases_rad: ArrayLike, knot_times_s: ArrayLike, n_blades: int
    ) -> PhaseSchedule:
        t = np.asarray(knot_times_s, dtype=float)
        ph = np.broadcast_to(np.asarray(phases_rad, dtype=float), (t.size, np.size(phases_rad)))
        return cls(t, ph.copy(), n_blades)

    def increments_rad(self) -> FloatArray:
        """Wrapped steps between consecutive knots (K-1, n_rot)."""
        out: FloatArray = wrap_phase_rad(np.diff(self.phases_rad, axis=0), self.n_blades)
        return out

    def max_slew_rad_s(self) -> float:
        """Largest |d psi / d tau| of the interpolated schedule (module docstring)."""
        if self.knot_times_s.size < 2:
            return 0.0
        rate = np.abs(self.increments_rad()) / np.diff(self.knot_times_s)[:, None]
        return float(rate.max())

    def at(self, tau_s: ArrayLike) -> FloatArray:
        """Phases at times tau (T,) -> (T, n_rot), unwrapped along the schedule (continuous);
        held constant before the first and after the last knot."""
        tau = np.clip(np.asarray(tau_s, dtype=float), self.knot_times_s[0], self.knot_times_s[-1])
        if self.knot_times_s.size == 1:
            return np.broadcast_to(self.phases_rad[0], tau.shape + self.phases_rad.shape[1:]).copy()
        cont = self.phases_rad[0] + np.concatenate(
            [np.zeros((1, self.phases_rad.shape[1])), np.cumsum(self.increments_rad(), axis=0)]
        )
        out: FloatArray = np.stack(
            [np.interp(tau, self.knot_times_s, cont[:, i]) for i in range(cont.shape[1])], axis=-1
        )
        return out

    def wrapped_at(self, tau_s: ArrayLike) -> FloatArray:
        return wrap_phase_rad(self.at(tau_s), self.n_blades)

    @property
    def period_rad(self) -> float:
        return phase_period_rad(self.n_blades)
