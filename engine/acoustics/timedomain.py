"""Time-domain route: Farassat formulation 1A for compact sources, medium at rest.

For each observer time t the emission time tau of every source is found by Newton's method on
t = tau + |x - y(tau)| / c (paper eq. 10), and the acoustic pressure is evaluated there:

* loading (compact form of Farassat 1A, the paper's eq. 7 with f the force on the fluid)::

    4 pi p_L = [ Ldot_r / (c r (1-M_r)^2) + (L_r - L_M) / (r^2 (1-M_r)^2)
                 + L_r (r Mdot_r + c (M_r - M^2)) / (c r^2 (1-M_r)^3) ]_ret

* thickness (Lopes' compact thickness source)::

    4 pi p_T = rho0 V d^2/dt^2 [ 1 / (r (1 - M_r)) ]_ret,     d/dt = (1-M_r)^-1 d/dtau

* an optional point mass source theta (paper eq. 6): 4 pi p_Q = d/dt [theta / (r (1-M_r))]

Source motion and loads between samples come from their exact trigonometric interpolants, so
the route is independent of the source-time quadrature in :mod:`engine.acoustics.spectra` and
serves as its cross-check; it also gives pressure histories for plots.
"""

from __future__ import annotations

import numpy as np

from ..typing import ArrayLike, ComplexArray, FloatArray
from .sources import CompactSources


class _PeriodicSeries:
    """Trigonometric interpolant of samples (n, S, ...) along axis 0, with exact derivatives."""

    def __init__(self, samples: np.ndarray, period_s: float):
        n = samples.shape[0]
        self.rest = samples.shape[2:]
        flat = samples.reshape(n, samples.shape[1], -1)
        spec = np.fft.rfft(flat, axis=0) / n
        weight = np.full(spec.shape[0], 2.0)
        weight[0] = 1.0
        if n % 2 == 0:
            weight[-1] = 1.0
        self.coef = spec * weight[:, None, None]  # (K, S, R)
        self.omega_k = 2 * np.pi * np.arange(spec.shape[0]) / period_s

    def __call__(self, tau_s: np.ndarray, order: int = 0) -> np.ndarray:
        """Value (or time derivative of ``order``) at times tau_s of shape (..., S)."""
        phase = np.exp(1j * tau_s[..., None] * self.omega_k)  # (..., S, K)
        coef = self.coef * ((1j * self.omega_k) ** order)[:, None, None]
        res = np.real(np.einsum("...sk,ksr->...sr", phase, coef))
        out: FloatArray = res.reshape(tau_s.shape + self.rest)
        return out


def pressure_history(
    sources: CompactSources,
    observers_m: ArrayLike,
    n_times: int,
    density_kg_m3: float,
    speed_of_sound_m_s: float,
    t0_s: float = 0.0,
    newton_tol_s: float = 1e-13,
    max_newton: int = 50,
) -> tuple[FloatArray, FloatArray]:
    """Acoustic pressure over one period at ``n_times`` uniform observer times.

    Returns ``(t_s (n_times,), p_pa (n_obs, n_times))``. Medium at rest only.
    """
    src = sources.all_blades()
    obs = np.atleast_2d(np.asarray(observers_m, dtype=float))
    c = float(speed_of_sound_m_s)
    period = src.period_s
    t = t0_s + period * np.arange(n_times) / n_times
    pos = _PeriodicSeries(src.position_m, period)
    force = _PeriodicSeries(src.force_on_fluid_n, period)
    s = src.n_sources
    shape = (obs.shape[0], n_times, s)
    # initial guess: emission from the mean source position
    mean_pos = src.position_m.mean(axis=0)  # (S, 3)
    r0 = np.linalg.norm(obs[:, None, :] - mean_pos[None], axis=-1)  # (O, S)
    tau = np.broadcast_to(t[None, :, None] - r0[:, None, :] / c, shape).copy()
    x = obs[:, None, None, :]
    for _ in range(max_newton):
        y = pos(tau)
        v = pos(tau, 1)
        d = x - y
        r = np.linalg.norm(d, axis=-1)
        resid = tau + r / c - t[None, :, None]
        slope = 1.0 - np.einsum("otsi,otsi->ots", v, d) / (r * c)
        step = resid / slope
        tau -= step
        if np.max(np.abs(step)) < newton_tol_s:
            break
    y, v, a, j = (pos(tau, k) for k in range(4))
    f, fdot = force(tau), force(tau, 1)
    d = x - y
    p_total, q, gdot, one_m = f1a_terms(d, v, a, j, f, fdot, src.volume_m3, density_kg_m3, c)
    if src.mass_flux_kg_s is not None:  # paper eq. 6: d/dt [theta / (r (1 - M_r))]
        flux = _PeriodicSeries(src.mass_flux_kg_s[..., None], period)
        theta, theta_dot = flux(tau)[..., 0], flux(tau, 1)[..., 0]
        p_total = p_total + (theta_dot / q + theta * gdot) / one_m
    p = p_total.sum(axis=-1) / (4 * np.pi)
    return t, p


def spectra_from_history(
    t_s: np.ndarray, p_pa: np.ndarray, omega_rad_s: float, harmonics: ArrayLike
) -> ComplexArray:
    """Harmonic amplitudes P_n of a one-period history on uniform times (FFT)."""
    n = p_pa.shape[-1]
    spec = np.fft.fft(p_pa, axis=-1) / n
    harm = np.asarray(harmonics, dtype=int)
    out: ComplexArray = spec[..., harm] * np.exp(-1j * harm * omega_rad_s * t_s[0])
    return out


def history_from_spectra(
    spectra: np.ndarray, harmonics: ArrayLike, omega_rad_s: float, t_s: np.ndarray
) -> FloatArray:
    """Synthesise p(t) = 2 Re sum_n P_n exp(i n Omega t) from one-sided amplitudes."""
    harm = np.asarray(harmonics)
    phase = np.exp(1j * omega_rad_s * np.outer(harm, t_s))  # (n_h, n_t)
    out: FloatArray = 2.0 * np.real(spectra @ phase)
    return out


def f1a_terms(
    d: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    j: np.ndarray,
    f: np.ndarray,
    fdot: np.ndarray,
    volume_m3: np.ndarray,
    density_kg_m3: float,
    c: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """4 pi times the loading + thickness pressure of compact sources at retarded time
    (module docstring), from d = x - y, the source velocity, acceleration and jerk, the force on
    the fluid and its rate, all (..., 3). Also returns q = r (1 - M_r), d/dt (1/q) and 1 - M_r
    for the optional mass source."""
    r = np.linalg.norm(d, axis=-1)
    rhat = d / r[..., None]
    mach = v / c
    m_r = np.einsum("...i,...i->...", mach, rhat)
    m2 = np.einsum("...i,...i->...", mach, mach)
    mdot_r = np.einsum("...i,...i->...", a / c, rhat)
    l_r = np.einsum("...i,...i->...", f, rhat)
    l_m = np.einsum("...i,...i->...", f, mach)
    ldot_r = np.einsum("...i,...i->...", fdot, rhat)
    one_m = 1.0 - m_r
    p_load = (
        ldot_r / (c * r * one_m**2)
        + (l_r - l_m) / (r * r * one_m**2)
        + l_r * (r * mdot_r + c * (m_r - m2)) / (c * r * r * one_m**3)
    )
    # thickness: g = 1/q, q = r (1 - M_r) = r - w/c with w = v . d
    w = np.einsum("...i,...i->...", v, d)
    wdot = np.einsum("...i,...i->...", a, d) - np.einsum("...i,...i->...", v, v)
    wddot = np.einsum("...i,...i->...", j, d) - 3 * np.einsum("...i,...i->...", a, v)
    rdot = -w / r
    rddot = (
        np.einsum("...i,...i->...", v, v) - np.einsum("...i,...i->...", a, d) - rdot * rdot
    ) / r
    q = r - w / c
    qdot = rdot - wdot / c
    qddot = rddot - wddot / c
    gdot = -qdot / q**2
    gddot = -qddot / q**2 + 2 * qdot**2 / q**3
    mdot_r_full = (wdot * r - w * rdot) / (c * r * r)  # d/dtau of M_r
    g_tt = (gddot / one_m + gdot * mdot_r_full / one_m**2) / one_m
    p_thick = density_kg_m3 * volume_m3 * g_tt
    p_total: FloatArray = p_load + p_thick
    return p_total, q, gdot, one_m
