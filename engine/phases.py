"""Phase-vector conventions (paper eq. 1 and 2, conventions file).

Delta Psi_i = chi_i * Psi_i, rotor 1 is the reference (Delta Psi_1 = 0), a positive value
advances the rotor in its own direction of rotation, and B equally spaced blades make the phase
periodic with period 2*pi/B; the canonical range is [-pi/B, +pi/B).
"""

from __future__ import annotations

import numpy as np

from .typing import ArrayLike, FloatArray


def phase_period_rad(n_blades: int) -> float:
    return float(2 * np.pi / n_blades)


def wrap_phase_rad(phase_rad: ArrayLike, n_blades: int) -> FloatArray:
    """Wrap phase(s) into [-pi/B, pi/B)."""
    period = phase_period_rad(n_blades)
    out: FloatArray = np.mod(np.asarray(phase_rad, dtype=float) + period / 2, period) - period / 2
    return out


def rereference(phases_rad: ArrayLike, k: int, n_blades: int) -> FloatArray:
    """Re-reference a phase vector to rotor k (0-based): Delta Psi'_i = wrap(Delta Psi_i -
    Delta Psi_k). Leaves every sound field unchanged."""
    ph = np.asarray(phases_rad, dtype=float)
    return wrap_phase_rad(ph - ph[..., k : k + 1], n_blades)


def initial_azimuths_rad(phases_rad: ArrayLike, directions: ArrayLike) -> FloatArray:
    """Eq. 2: the blade-0 azimuth Psi_i = chi_i * Delta Psi_i each rotor starts at."""
    out: FloatArray = np.asarray(directions) * np.asarray(phases_rad, dtype=float)
    return out


def phases_from_azimuths_rad(azimuths_rad: ArrayLike, directions: ArrayLike) -> FloatArray:
    """Eq. 1: Delta Psi_i = chi_i * Psi_i."""
    out: FloatArray = np.asarray(directions) * np.asarray(azimuths_rad, dtype=float)
    return out


def mirrored_phases_rad(
    phases_rad: ArrayLike, mirror_index: ArrayLike, n_blades: int
) -> FloatArray:
    """Phase vector of the mirror-image vehicle: rotor i takes the phase of its mirror partner
    ``mirror_index[i]`` (paper 4.3: inverting the values side to side mirrors the field)."""
    ph = np.asarray(phases_rad, dtype=float)
    return wrap_phase_rad(ph[..., np.asarray(mirror_index)], n_blades)
