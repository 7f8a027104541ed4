"""Regularised Biot-Savart law for straight vortex segments.

The velocity induced at a point x by a straight vortex segment from x1 to x2 of circulation
Gamma (positive by the right-hand rule about x1 -> x2) is, singular law (Katz & Plotkin eq. 2.72)::

    u = Gamma / (4 pi) * (r1 x r2) / |r1 x r2|^2 * r0 . (r1/|r1| - r2/|r2|),
    r0 = x2 - x1,  r1 = x - x1,  r2 = x - x2.

With the perpendicular distance h = |r1 x r2| / |r0|, the Vatistas (1991) core of index n = 2
multiplies it by the factor h^2 / sqrt(rc^4 + h^4), which turns the infinite line vortex's
Gamma/(2 pi h) into Gamma h / (2 pi sqrt(rc^4 + h^4)).  Substituting gives the form used here,
finite everywhere except at the segment's end points::

    u = Gamma / (4 pi) * (r1 x r2) * r0 . (r1/|r1| - r2/|r2|) / (|r0|^2 sqrt(rc^4 + h^4)).

With rc = 0 it is exactly the singular law; far from the core (h >> rc) the factor tends to 1
like 1 - rc^4 / (2 h^4).

Core growth with wake age follows Squire's (Lamb-Oseen) diffusion with an eddy-viscosity factor
delta (Bhagwat & Leishman 2002): rc(age)^2 = rc0^2 + 4 alpha_L delta nu age, alpha_L = 1.25643.

Two back-ends compute the same sum: numpy with chunks over (targets x segments) that bound the
temporary memory, and an optional numba loop (used when numba is importable).  Both are
deterministic: every target's sum runs over the segments in their given order, in one thread.
"""

from __future__ import annotations

import numpy as np

from ..accel import HAVE_NUMBA
from ..accel import njit as _njit
from ..accel import numba as _numba
from ..typing import ArrayLike, FloatArray

FOUR_PI = 4.0 * np.pi
#: Lamb-Oseen constant alpha_L in rc^2 = rc0^2 + 4 alpha_L delta nu t.
LAMB_OSEEN_ALPHA = 1.25643
#: Default core radius as a fraction of the 3/4-radius chord (paper Tables 3 and 5).
CORE_RADIUS_OVER_C75 = 0.8
#: Distances below this [m] from a segment end point give zero velocity (end-point guard).
END_POINT_EPS_M = 1e-9


def squire_core_radius_m(
    core_radius_m: float,
    age_s: ArrayLike,
    kinematic_viscosity_m2_s: float = 1.5e-5,
    eddy_viscosity_factor: float = 0.0,
) -> np.ndarray:
    """Vortex core radius [m] after diffusing for ``age_s`` seconds (Squire / Lamb-Oseen).

    Parameters
    ----------
    core_radius_m : initial core radius rc0 [m], >= 0.
    age_s : wake age(s) [s], >= 0 (any shape).
    kinematic_viscosity_m2_s : air kinematic viscosity nu [m^2/s].
    eddy_viscosity_factor : delta [-]; 0 disables growth (rc = rc0 at every age). Typical
        rotor tip vortices have delta ~ 1e2..1e3 (delta = 1 + a1 Gamma/nu, a1 ~ 2e-4).
    """
    if core_radius_m < 0 or eddy_viscosity_factor < 0 or kinematic_viscosity_m2_s <= 0:
        raise ValueError("core radius and eddy-viscosity factor must be >= 0, viscosity > 0")
    age = np.asarray(age_s, dtype=float)
    if np.any(age < 0):
        raise ValueError("wake age must be non-negative")
    return np.sqrt(
        core_radius_m**2
        + 4.0 * LAMB_OSEEN_ALPHA * eddy_viscosity_factor * kinematic_viscosity_m2_s * age
    )


def _segment_kernel_numpy(
    x: FloatArray, a: FloatArray, b: FloatArray, rc: FloatArray
) -> FloatArray:
    """Velocity per unit circulation: x (M,1,3), a/b (1,N,3), rc (1,N) -> (M,N,3)."""
    r0 = b - a
    r1 = x - a
    r2 = x - b
    cr = np.cross(r1, r2)
    cr2 = np.einsum("...k,...k->...", cr, cr)
    n1 = np.sqrt(np.einsum("...k,...k->...", r1, r1))
    n2 = np.sqrt(np.einsum("...k,...k->...", r2, r2))
    r02 = np.einsum("...k,...k->...", r0, r0)
    ok = (n1 > END_POINT_EPS_M) & (n2 > END_POINT_EPS_M) & (r02 > 0)
    n1 = np.where(ok, n1, 1.0)
    n2 = np.where(ok, n2, 1.0)
    r02s = np.where(ok, r02, 1.0)
    dot = np.einsum("...k,...k->...", r0, r1) / n1 - np.einsum("...k,...k->...", r0, r2) / n2
    h4 = (cr2 / r02s) ** 2
    denom = r02s * np.sqrt(rc**4 + h4)
    good = ok & (denom > 0)
    coef = np.where(good, dot / (FOUR_PI * np.where(good, denom, 1.0)), 0.0)
    out: FloatArray = cr * coef[..., None]
    return out


def _as_points(name: str, v: ArrayLike) -> FloatArray:
    arr = np.ascontiguousarray(np.asarray(v, dtype=float))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {arr.shape}")
    return arr


def _prepare(
    targets_m: ArrayLike,
    start_m: ArrayLike,
    end_m: ArrayLike,
    gamma_m2_s: ArrayLike,
    core_radius_m: ArrayLike,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    x = _as_points("targets_m", targets_m)
    a = _as_points("start_m", start_m)
    b = _as_points("end_m", end_m)
    if a.shape != b.shape:
        raise ValueError(f"start_m {a.shape} and end_m {b.shape} differ")
    n = a.shape[0]
    g = np.ascontiguousarray(np.broadcast_to(np.asarray(gamma_m2_s, dtype=float), (n,)))
    rc = np.ascontiguousarray(np.broadcast_to(np.asarray(core_radius_m, dtype=float), (n,)))
    if np.any(rc < 0):
        raise ValueError("core_radius_m must be non-negative")
    return x, a, b, g, rc


def influence_matrix(
    targets_m: ArrayLike,
    start_m: ArrayLike,
    end_m: ArrayLike,
    core_radius_m: ArrayLike,
    backend: str = "auto",
    group: int = 1,
) -> FloatArray:
    """Velocity [m/s] at each target per unit circulation [m^2/s] of each segment (or of each
    group of ``group`` consecutive segments carrying the same circulation, e.g. a ring's four).

    Parameters
    ----------
    targets_m : (M, 3) evaluation points [m].
    start_m, end_m : (N, 3) segment end points [m]; circulation is positive by the right-hand
        rule about start -> end.
    core_radius_m : scalar or (N,) Vatistas n=2 core radius [m]; 0 gives the singular law.
    backend : "auto" (numba when available), "numpy" or "numba".
    group : segments summed per column (N must be a multiple of it).

    Returns (M, N / group, 3).  Memory is M*N*3 doubles: meant for the small near-field
    systems.
    """
    x, a, b, _, rc = _prepare(targets_m, start_m, end_m, 0.0, core_radius_m)
    if backend == "numba" and not HAVE_NUMBA:
        raise ValueError("backend 'numba' requested but numba is not installed")
    if group < 1 or a.shape[0] % group:
        raise ValueError(f"{a.shape[0]} segments do not form groups of {group}")
    if backend == "numpy" or not HAVE_NUMBA or x.shape[0] == 0 or a.shape[0] == 0:
        per_segment = _segment_kernel_numpy(x[:, None, :], a[None], b[None], rc[None])
        if group == 1:
            return per_segment
        grouped: FloatArray = per_segment.reshape(x.shape[0], -1, group, 3).sum(2)
        return grouped
    _set_threads(x.shape[0] * a.shape[0])
    out: FloatArray = _influence_numba(*_columns(x, a, b), rc**4, group)
    return out


#: Target x segment pairs below which a numba sum runs in one thread (thread start-up and
#: contention on a shared machine cost more than they save).
PARALLEL_PAIRS = 2_000_000


def _set_threads(n_pairs: int) -> None:
    """One numba thread for small sums, all of them for large ones."""
    _numba.set_num_threads(1 if n_pairs < PARALLEL_PAIRS else _numba.config.NUMBA_NUM_THREADS)


def _columns(x: FloatArray, a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The contiguous coordinate rows the numba kernels take: targets (3, M) and segments
    (6, N), start then end point, each as (x, y, z)."""
    return np.ascontiguousarray(x.T), np.ascontiguousarray(np.concatenate([a, b], 1).T)


def _induced_numpy(
    x: FloatArray, a: FloatArray, b: FloatArray, g: FloatArray, rc: FloatArray, max_pairs: int
) -> FloatArray:
    m, n = x.shape[0], a.shape[0]
    out = np.zeros((m, 3))
    if m == 0 or n == 0:
        return out
    seg_chunk = int(max(1, min(n, max_pairs)))
    tgt_chunk = int(max(1, max_pairs // seg_chunk))
    for i0 in range(0, m, tgt_chunk):
        xi = x[i0 : i0 + tgt_chunk, None, :]
        acc = np.zeros((xi.shape[0], 3))
        for j0 in range(0, n, seg_chunk):
            sl = slice(j0, j0 + seg_chunk)
            k = _segment_kernel_numpy(xi, a[None, sl], b[None, sl], rc[None, sl])
            acc += np.einsum("mnk,n->mk", k, g[sl])
        out[i0 : i0 + tgt_chunk] = acc
    return out


if HAVE_NUMBA:

    @_njit(inline="always", fastmath=True)
    def _pair_numba(  # pragma: no cover
        xi: float,
        yi: float,
        zi: float,
        ax: float,
        ay: float,
        az: float,
        bx: float,
        by: float,
        bz: float,
        rc4: float,
    ) -> tuple[float, float, float]:
        """Velocity per unit circulation of one segment at one target (the arithmetic of
        _segment_kernel_numpy, scalar form)."""
        r1x = xi - ax
        r1y = yi - ay
        r1z = zi - az
        r2x = xi - bx
        r2y = yi - by
        r2z = zi - bz
        r0x = r1x - r2x
        r0y = r1y - r2y
        r0z = r1z - r2z
        cx = r1y * r2z - r1z * r2y
        cy = r1z * r2x - r1x * r2z
        cz = r1x * r2y - r1y * r2x
        n1 = np.sqrt(r1x * r1x + r1y * r1y + r1z * r1z)
        n2 = np.sqrt(r2x * r2x + r2y * r2y + r2z * r2z)
        r02 = r0x * r0x + r0y * r0y + r0z * r0z
        cr2 = cx * cx + cy * cy + cz * cz
        ok = (n1 > END_POINT_EPS_M) and (n2 > END_POINT_EPS_M) and (r02 > 0.0)
        n1s = n1 if ok else 1.0
        n2s = n2 if ok else 1.0
        r02s = r02 if ok else 1.0
        h2 = cr2 / r02s
        den = r02s * np.sqrt(rc4 + h2 * h2)
        ok = ok and (den > 0.0)
        dot = (r0x * r1x + r0y * r1y + r0z * r1z) / n1s - (r0x * r2x + r0y * r2y + r0z * r2z) / n2s
        coef = dot / (FOUR_PI * (den if ok else 1.0))
        coef = coef if ok else 0.0
        return cx * coef, cy * coef, cz * coef

    @_njit(parallel=True, cache=True, fastmath=True)
    def _influence_numba(  # pragma: no cover
        pts: FloatArray, seg: FloatArray, rc4: FloatArray, group: int
    ) -> FloatArray:
        """(M, N / group, 3) velocity per unit circulation; pts (3, M), seg (6, N).  One thread
        per target; each column's group is summed in order, in registers."""
        m = pts.shape[1]
        n_col = seg.shape[1] // group
        out = np.zeros((m, n_col, 3))
        for i in _numba.prange(m):
            px = pts[0, i]
            py = pts[1, i]
            pz = pts[2, i]
            for k in range(n_col):
                ux = 0.0
                uy = 0.0
                uz = 0.0
                for j in range(k * group, (k + 1) * group):
                    vx, vy, vz = _pair_numba(
                        px, py, pz, seg[0, j], seg[1, j], seg[2, j],
                        seg[3, j], seg[4, j], seg[5, j], rc4[j],
                    )  # fmt: skip
                    ux += vx
                    uy += vy
                    uz += vz
                out[i, k, 0] = ux
                out[i, k, 1] = uy
                out[i, k, 2] = uz
        return out

    @_njit(parallel=True, cache=True, fastmath=True)
    def _induced_numba(  # pragma: no cover
        pts: FloatArray, seg: FloatArray, g: FloatArray, rc4: FloatArray
    ) -> FloatArray:
        """Structure-of-arrays loop (pts (3, M), seg (6, N)); each target's sum runs in one
        thread in segment order (fastmath lets the compiler vectorise that fixed-order sum:
        repeatable run to run)."""
        m = pts.shape[1]
        n = seg.shape[1]
        ax, ay, az = seg[0], seg[1], seg[2]
        bx, by, bz = seg[3], seg[4], seg[5]
        out = np.zeros((m, 3))
        for i in _numba.prange(m):
            px = pts[0, i]
            py = pts[1, i]
            pz = pts[2, i]
            ux = 0.0
            uy = 0.0
            uz = 0.0
            for j in range(n):
                vx, vy, vz = _pair_numba(
                    px, py, pz, ax[j], ay[j], az[j], bx[j], by[j], bz[j], rc4[j]
                )
                ux += g[j] * vx
                uy += g[j] * vy
                uz += g[j] * vz
            out[i, 0] = ux
            out[i, 1] = uy
            out[i, 2] = uz
        return out


def induced_velocity(
    targets_m: ArrayLike,
    start_m: ArrayLike,
    end_m: ArrayLike,
    gamma_m2_s: ArrayLike,
    core_radius_m: ArrayLike = 0.0,
    backend: str = "auto",
    max_pairs: int = 1_000_000,
) -> FloatArray:
    """Velocity [m/s] induced at the targets by a set of straight vortex segments.

    Parameters
    ----------
    targets_m : (M, 3) evaluation points [m].
    start_m, end_m : (N, 3) segment end points [m]; Gamma > 0 turns right-handed about
        start -> end.
    gamma_m2_s : scalar or (N,) circulation of each segment [m^2/s].
    core_radius_m : scalar or (N,) Vatistas n=2 core radius [m]; 0 gives the singular law.
    backend : "numpy" (chunked), "numba" (compiled loop, error when numba is missing) or
        "auto" (numba when available).
    max_pairs : numpy back-end only: at most this many target x segment pairs are held in
        memory at once (about 200 bytes each).

    Returns (M, 3).  The result is deterministic for given inputs and back-end.
    """
    x, a, b, g, rc = _prepare(targets_m, start_m, end_m, gamma_m2_s, core_radius_m)
    if backend not in ("auto", "numpy", "numba"):
        raise ValueError(f"backend must be auto, numpy or numba, got {backend!r}")
    if backend == "numba" and not HAVE_NUMBA:
        raise ValueError("backend 'numba' requested but numba is not installed")
    if max_pairs < 1:
        raise ValueError("max_pairs must be >= 1")
    if backend == "numpy" or (backend == "auto" and not HAVE_NUMBA):
        return _induced_numpy(x, a, b, g, rc, max_pairs)
    if x.shape[0] == 0 or a.shape[0] == 0:
        return np.zeros((x.shape[0], 3))
    _set_threads(x.shape[0] * a.shape[0])
    out: FloatArray = _induced_numba(*_columns(x, a, b), g, rc**4)
    return out
