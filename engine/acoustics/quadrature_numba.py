"""The numba kernel of the source-time quadrature in :mod:`engine.acoustics.spectra`.

One observer per thread-loop step, in two passes over the (sample, source) points k:

1. the integrand's coefficients at every k (the terms of ``spectra._kernel_numpy``, formula
   for formula, so at rest every coefficient is the numpy kernel's to the bit) and the phase
   factor z_k = exp(-i theta_k);
2. for each harmonic, the running powers z_k^n updated over all k at once and the two sums
   sum_k (d0_k - n^2 d2_k) z_k^n and sum_k d1_k z_k^n.

Pass 2 is plain arrays of doubles, so it vectorises; its sums may be reassociated (partial sums
in SIMD lanes), which changes them by round-off only (a few ulp of the sum of magnitudes).
``kernel_loop`` is None without numba.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..accel import HAVE_NUMBA
from ..accel import njit as _njit
from ..accel import numba as _numba

kernel_loop: Callable[..., np.ndarray] | None = None

if HAVE_NUMBA:

    @_njit(inline="always", fastmath=False)
    def _cpow(z: complex, n: int) -> complex:  # pragma: no cover
        """z**n for n >= 0 by binary powering (numpy's integer complex power)."""
        if n == 0:
            return 1.0 + 0.0j
        if n == 1:
            return z
        if n == 2:
            return z * z
        if n == 3:
            return z * (z * z)
        acc = 1.0 + 0.0j
        p = z
        mask = 1
        while True:
            if n & mask:
                acc = acc * p
            mask <<= 1
            if n < mask:
                break
            p = p * p
        return acc

    @_njit(cache=True, fastmath={"reassoc", "contract"})
    def _harmonic_sums(  # pragma: no cover
        c0: np.ndarray,
        c1: np.ndarray,
        c2: np.ndarray,
        zr: np.ndarray,
        zi: np.ndarray,
        sr: np.ndarray,
        si: np.ndarray,
        nn: float,
    ) -> tuple[float, float, float, float]:
        """z <- z * s over all k, then sum (c0 - nn c2) z and sum c1 z (real, imaginary)."""
        a0r = 0.0
        a0i = 0.0
        a1r = 0.0
        a1i = 0.0
        for k in range(c0.shape[0]):
            xr = zr[k] * sr[k] - zi[k] * si[k]
            xi = zr[k] * si[k] + zi[k] * sr[k]
            zr[k] = xr
            zi[k] = xi
            w = c0[k] - nn * c2[k]
            a0r += w * xr
            a0i += w * xi
            a1r += c1[k] * xr
            a1i += c1[k] * xi
        return a0r, a0i, a1r, a1i

    @_njit(parallel=True, cache=True, fastmath=False)
    def _kernel_loop(  # pragma: no cover
        obs: np.ndarray,
        pos: np.ndarray,
        force: np.ndarray,
        rho_v: np.ndarray,
        mass: np.ndarray,
        has_mass: bool,
        tau: np.ndarray,
        harm: np.ndarray,
        steps: np.ndarray,
        omega: float,
        c: float,
        u_vec: np.ndarray,
    ) -> np.ndarray:
        """(M, H) unnormalised sums of ``spectra._kernel_numpy``.  The three-term dot products
        pair (x, z) first, as numpy's einsum does; d.M0 and d.e_u (BLAS in numpy) may differ
        by an ulp."""
        n_obs = obs.shape[0]
        n_t = pos.shape[0]
        n_s = pos.shape[1]
        n_k = n_t * n_s
        n_h = harm.shape[0]
        u = np.sqrt(u_vec[0] * u_vec[0] + u_vec[1] * u_vec[1] + u_vec[2] * u_vec[2])
        m0x = u_vec[0] / c
        m0y = u_vec[1] / c
        m0z = u_vec[2] / c
        m = u / c
        beta2 = 1.0 - m * m
        ex = u_vec[0] / u if u > 0 else 0.0
        ey = u_vec[1] / u if u > 0 else 0.0
        ez = u_vec[2] / u if u > 0 else 0.0
        k_wave = omega / c
        out = np.empty((n_obs, n_h), dtype=np.complex128)
        for i in _numba.prange(n_obs):
            c0 = np.empty(n_k)
            c1 = np.empty(n_k)
            c2 = np.empty(n_k)
            z1r = np.empty(n_k)
            z1i = np.empty(n_k)
            for t in range(n_t):
                for j in range(n_s):
                    dx = obs[i, 0] - pos[t, j, 0]
                    dy = obs[i, 1] - pos[t, j, 1]
                    dz = obs[i, 2] - pos[t, j, 2]
                    fx = force[t, j, 0]
                    fy = force[t, j, 1]
                    fz = force[t, j, 2]
                    dd = (dx * dx + dz * dz) + dy * dy
                    a0 = 0.0
                    a1 = 0.0
                    if u > 0:
                        dm = dx * m0x + dy * m0y + dz * m0z
                        rs = np.sqrt(dm * dm + beta2 * dd)
                        re = (rs - dm) / beta2
                        gsx = (dm * m0x + beta2 * dx) / rs
                        gsy = (dm * m0y + beta2 * dy) / rs
                        gsz = (dm * m0z + beta2 * dz) / rs
                        f_grad_rs = (gsx * fx + gsz * fz) + gsy * fy
                        f_grad_re = ((gsx - m0x) / beta2 * fx + (gsz - m0z) / beta2 * fz) + (
                            gsy - m0y
                        ) / beta2 * fy
                    else:
                        rs = np.sqrt(dd)
                        re = rs
                        f_grad_rs = ((dx * fx + dz * fz) + dy * fy) / rs
                        f_grad_re = f_grad_rs
                    inv_rs = 1.0 / rs
                    d0 = f_grad_rs * inv_rs * inv_rs
                    d1 = k_wave * f_grad_re * inv_rs
                    if u > 0:
                        s = dx * ex + dy * ey + dz * ez
                        drs = s * inv_rs
                        dre = (drs - m) / beta2
                        d2rs = (rs * rs - s * s) * inv_rs**3
                        d2re = d2rs / beta2
                        a1 = -k_wave * dre
                        a0 = -drs * inv_rs
                        b1 = -k_wave * d2re
                        b0 = -d2rs * inv_rs + (drs * inv_rs) ** 2
                        t2 = (omega + u * a1) ** 2
                        t1 = 2 * u * a0 * (omega + u * a1) + u * u * b1
                        t0 = u * u * (a0 * a0 + b0)
                        d0 = d0 + rho_v[j] * t0 * inv_rs
                        d1 = d1 + rho_v[j] * t1 * inv_rs
                        d2_ = rho_v[j] * t2 * inv_rs
                    else:
                        d2_ = (rho_v[j] * omega * omega) * inv_rs
                    if has_mass:
                        q_rs = mass[t, j] * inv_rs
                        if u > 0:
                            d0 = d0 + q_rs * u * a0
                            d1 = d1 + q_rs * (omega + u * a1)
                        else:
                            d1 = d1 + q_rs * omega
                    theta = omega * (tau[t] + re / c)
                    kk = t * n_s + j
                    c0[kk] = d0
                    c1[kk] = d1
                    c2[kk] = d2_
                    z1r[kk] = np.cos(theta)
                    z1i[kk] = -np.sin(theta)
            # running powers z^n (start at z^0 = 1) and the step factors z^(n_h - n_{h-1})
            zr = np.ones(n_k)
            zi = np.zeros(n_k)
            sr = np.empty(n_k)
            si = np.empty(n_k)
            last = -1
            for h in range(n_h):
                if steps[h] != last:
                    last = steps[h]
                    for kk in range(n_k):
                        zs = _cpow(complex(z1r[kk], z1i[kk]), last)
                        sr[kk] = zs.real
                        si[kk] = zs.imag
                n = harm[h]
                a0r, a0i, a1r, a1i = _harmonic_sums(c0, c1, c2, zr, zi, sr, si, float(n * n))
                out[i, h] = complex(a0r, a0i) + 1j * n * complex(a1r, a1i)
        return out

    kernel_loop = _kernel_loop
