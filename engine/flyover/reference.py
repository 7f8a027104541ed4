"""Time-domain reference of a pass: compact Farassat 1A sources moving along the path.

Every rotor's compact sources (the fast path's, engine/acoustics/sources.py) are carried along
the straight path in air at rest, with the phase schedule applied as a time shift of the
periodic rotor motion and loads:

    Y(tau) = y(tau) + C^T y_i(s),   s = tau + psi_i(tau) / Omega,

(C: ground -> acoustic frame, y_i the periodic source positions relative to the vehicle). With
psi_i piecewise linear, s' = 1 + psi_i'/Omega and s'' = 0 between knots, so the velocity,
acceleration and jerk are v + C^T y_i' s', C^T y_i'' s'^2, C^T y_i''' s'^3 and the force rate
C^T f_i' s'. For each receiver sample t the emission time of every source is solved by Newton's
method on t = tau + |x - Y(tau)| / c (started from the exact emission time of the vehicle
centre) and formulation 1A is evaluated there (engine/acoustics/timedomain.py).

:func:`pass_metrics` band-limits the history to the harmonics the quasi-steady method keeps
(brick wall between the Doppler bands), applies the IEC 61672-1 A-weighting as the analog
filter's complex response in the frequency domain, and returns SEL and the slow-weighted
maximum of both.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..acoustics.metrics import a_weighting_db, spl_db
from ..acoustics.sources import CompactSources
from ..acoustics.timedomain import f1a_terms
from ..typing import ArrayLike, FloatArray
from .levels import exponential_time_weighting, exposure_pa2s
from .path import StraightPath

_CHUNK = 256
PhaseFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _truncated_series(
    samples: np.ndarray, period_s: float, rel_tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
    """Fourier coefficients (K, S, 3) of periodic samples (n, S, 3), cut where they fall below
    rel_tol of the largest (an exact interpolant to that tolerance)."""
    n = samples.shape[0]
    spec = np.fft.rfft(samples, axis=0) / n
    weight = np.full(spec.shape[0], 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    coef = spec * weight[:, None, None]
    mag = np.abs(coef).reshape(coef.shape[0], -1).max(axis=1)
    keep = int(np.nonzero(mag > rel_tol * mag.max())[0][-1]) + 1
    omega_k = 2 * np.pi * np.arange(keep) / period_s
    return coef[:keep], omega_k


def _basis(sarg: np.ndarray, omega_k: np.ndarray) -> np.ndarray:
    """(S, C, 2K) real basis [cos(omega_k s), sin(omega_k s)] at times sarg (C, S), with
    omega_k = k omega_1 (powers of exp(i omega_1 s) by a running product)."""
    k = omega_k.size
    z = np.exp(1j * omega_k[1] * sarg.T) if k > 1 else np.ones(sarg.T.shape, dtype=complex)
    powers = np.empty(z.shape + (k,), dtype=complex)
    powers[..., 0] = 1.0
    if k > 1:
        powers[..., 1:] = z[..., None]
        np.cumprod(powers[..., 1:], axis=-1, out=powers[..., 1:])
    return np.concatenate([powers.real, powers.imag], axis=-1)


def _evaluate(coef: np.ndarray, omega_k: np.ndarray, basis: np.ndarray, order: int) -> FloatArray:
    """Derivative ``order`` of the series at times whose :func:`_basis` is ``basis``:
    Re sum_k (i omega_k)^order c_k exp(i omega_k s), as one batched real product over sources."""
    c = coef * ((1j * omega_k) ** order)[:, None, None]  # (K, S, 3)
    stacked = np.concatenate([c.real, -c.imag], axis=0).transpose(1, 0, 2)  # (S, 2K, 3)
    out: FloatArray = np.matmul(basis, stacked).transpose(1, 0, 2)  # (C, S, 3)
    return out


def pass_pressure(
    rotor_sources: Sequence[CompactSources],
    path: StraightPath,
    phases: PhaseFn,
    receivers_m: ArrayLike,
    t_s: ArrayLike,
    density_kg_m3: float,
    speed_of_sound_m_s: float,
    newton_tol_s: float = 1e-10,
    max_newton: int = 30,
    on_progress: Callable[[float, str], None] | None = None,
) -> FloatArray:
    """Acoustic pressure (R, T) [Pa] at receivers (R, 3) and reception times t (T,).

    ``rotor_sources``: each rotor's sources at Delta Psi = 0, acoustic frame, relative to the
    vehicle centre; ``phases(tau)`` -> (psi, dpsi/dtau), each (..., n_rot) [rad, rad/s]."""
    x_all = np.atleast_2d(np.asarray(receivers_m, dtype=float))
    t_all = np.asarray(t_s, dtype=float)
    c = float(speed_of_sound_m_s)
    rot_t = path.ground_to_acoustic().T  # acoustic -> ground
    v_path = path.velocity_m_s
    series = []
    for src in rotor_sources:
        s = src.all_blades()
        series.append(
            (
                _truncated_series(s.position_m, s.period_s),
                _truncated_series(s.force_on_fluid_n, s.period_s),
                s.volume_m3,
                s.omega_rad_s,
            )
        )
    out = np.zeros((x_all.shape[0], t_all.size))
    n_steps = x_all.shape[0] * len(series)
    step = 0
    for ir, x in enumerate(x_all):
        tau_c = path.emission_time_s(x[None], t_all, c)[0]
        for i, ((pc, pw), (fc, fw), vol, omega) in enumerate(series):
            for a in range(0, t_all.size, _CHUNK):
                t = t_all[a : a + _CHUNK]
                tau = np.repeat(tau_c[a : a + _CHUNK, None], pc.shape[1], axis=1)  # (C, S)
                for _ in range(max_newton):
                    psi, dpsi = phases(tau)
                    sarg = tau + psi[..., i] / omega
                    sdot = 1.0 + dpsi[..., i] / omega
                    basis = _basis(sarg, pw)
                    y = path.position_m(tau) + _evaluate(pc, pw, basis, 0) @ rot_t.T
                    vel = v_path + (_evaluate(pc, pw, basis, 1) * sdot[..., None]) @ rot_t.T
                    d = x - y
                    r = np.linalg.norm(d, axis=-1)
                    resid = tau + r / c - t[:, None]
                    slope = 1.0 - np.einsum("csi,csi->cs", vel, d) / (r * c)
                    delta = resid / slope
                    tau = tau - delta
                    if np.max(np.abs(delta)) < newton_tol_s:
                        break
                psi, dpsi = phases(tau)
                sarg = tau + psi[..., i] / omega
                sdot = (1.0 + dpsi[..., i] / omega)[..., None]
                basis = _basis(sarg, pw)
                y = path.position_m(tau) + _evaluate(pc, pw, basis, 0) @ rot_t.T
                vel = v_path + (_evaluate(pc, pw, basis, 1) * sdot) @ rot_t.T
                acc = (_evaluate(pc, pw, basis, 2) * sdot**2) @ rot_t.T
                jerk = (_evaluate(pc, pw, basis, 3) * sdot**3) @ rot_t.T
                fbasis = _basis(sarg, fw)
                f = _evaluate(fc, fw, fbasis, 0) @ rot_t.T
                fdot = (_evaluate(fc, fw, fbasis, 1) * sdot) @ rot_t.T
                p4pi, _, _, _ = f1a_terms(x - y, vel, acc, jerk, f, fdot, vol, density_kg_m3, c)
                out[ir, a : a + _CHUNK] += p4pi.sum(-1) / (4 * np.pi)
            step += 1
            if on_progress is not None:
                on_progress(
                    step / n_steps, f"time-domain reference: receiver {ir + 1}, rotor {i + 1}"
                )
    return out


def a_weighting_response(frequency_hz: ArrayLike) -> np.ndarray:
    """Complex response of the IEC 61672-1 A-weighting filter (its analog poles and zeros),
    with |H| = 10^(A(f)/20)."""
    f = np.asarray(frequency_hz, dtype=float)
    s = 1j * f
    poles = (20.598997, 20.598997, 107.65265, 737.86223, 12194.217, 12194.217)
    rational = s**4 / np.prod([s + p for p in poles], axis=0)
    mag = 10.0 ** (a_weighting_db(np.maximum(f, 1e-9)) / 20.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        phase = np.where(np.abs(rational) > 0, rational / np.abs(rational), 0.0)
    out: np.ndarray = mag * phase
    return out


def band_limit_cutoff_hz(
    max_harmonic: int, n_blades: int, omega_rad_s: float, max_mach: float
) -> float:
    """A cut-off between the highest kept harmonic's Doppler band and the next's; ValueError
    when the bands overlap (too high a harmonic for this Mach number)."""
    f0 = omega_rad_s / (2 * np.pi)
    hi = max_harmonic * f0 / (1.0 - max_mach)
    lo = (max_harmonic + n_blades) * f0 / (1.0 + max_mach)
    if lo <= hi:
        raise ValueError(
            f"harmonic {max_harmonic}'s Doppler band overlaps the next one at Mach {max_mach:.3f}"
        )
    return 0.5 * (hi + lo)


def pass_metrics(t_s: FloatArray, p_pa: FloatArray, cutoff_hz: float) -> dict[str, FloatArray]:
    """SEL, A-weighted SEL, Lmax and LAmax (slow) of uniformly sampled histories (R, T)."""
    dt = float(t_s[1] - t_s[0])
    spec = np.fft.rfft(p_pa, axis=-1)
    freq = np.fft.rfftfreq(p_pa.shape[-1], dt)
    spec[..., freq > cutoff_hz] = 0.0
    p = np.fft.irfft(spec, n=p_pa.shape[-1], axis=-1)
    p_a = np.fft.irfft(spec * a_weighting_response(freq), n=p_pa.shape[-1], axis=-1)
    ms, ms_a = p * p, p_a * p_a
    return {
        "sel_db": spl_db(exposure_pa2s(t_s, ms)),
        "sel_a_db": spl_db(exposure_pa2s(t_s, ms_a)),
        "lamax_db": spl_db(exponential_time_weighting(t_s, ms).max(-1)),
        "lamax_a_db": spl_db(exponential_time_weighting(t_s, ms_a).max(-1)),
        "p_pa": p,
        "p_a_pa": p_a,
    }
