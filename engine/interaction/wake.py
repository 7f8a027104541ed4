"""The vortex-lattice wake: its bookkeeping, far-wake merging, prescribed convection and cut-off.

Every blade leaves a row of nodes (its bound-line nodes) at every time step.  Consecutive rows
form a lattice of vortex rings; the ring whose newer edge is the row emitted at step s carries
the bound circulation of step s.  In segment form that is trailed vorticity (spanwise
differences of Gamma) along the rows and shed vorticity (temporal differences) across them.

Wake convection is prescribed (rotor-averaged): every node moves with the free stream plus a
descent along its rotor's axis (Landgrebe's rates or a momentum model, see
:class:`~engine.interaction.settings.InteractionSettings`), following the rotor's simulated
thrust averaged over the last revolution.  No wake-on-wake (free-wake) induction.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import biot_savart as bs
from .geometry import Problem
from .settings import InteractionSettings

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]
Segments = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


def glauert_vi(
    thrust_n: ArrayLike,
    rho: float,
    area_m2: FloatArray,
    v_par: FloatArray,
    v_perp_down: FloatArray,
) -> FloatArray:
    """Momentum induced velocity v_i = T / (2 rho A sqrt(V_par^2 + (V_perp + v_i)^2)).

    ``v_perp_down`` is the free-stream component through the disc, positive downward (along the
    wake); ``v_par`` the in-plane component.  Negative thrust is treated by its magnitude.
    """
    t = np.abs(np.asarray(thrust_n, dtype=float))
    c = t / (2 * rho * area_m2)
    vh = np.sqrt(c)
    vi: FloatArray = vh.copy()
    for _ in range(60):  # v = F(v) = c / s(v), vectorised over rotors
        w = v_perp_down + vi
        s = np.sqrt(v_par**2 + w**2) + 1e-30
        f = c / s
        slope = 1.0 + c * w / s**3  # d(v - F(v))/dv
        # Newton where it is well posed (v - F increasing, positive result), else the damped
        # fixed point of the earlier releases (it converges to the same root)
        newton = vi - (vi - f) / np.where(slope > 0.1, slope, 1.0)
        ok = (slope > 0.1) & (newton > 0)
        vi, previous = np.where(ok, newton, 0.5 * (vi + f)), vi
        if np.all(np.abs(vi - previous) <= 1e-13 * (vh + 1e-30)):
            break
    return vi


def descent_velocity(
    pb: Problem,
    settings: InteractionSettings,
    vi: FloatArray,
    thrust_n: FloatArray,
    dist_m: FloatArray,
    age_s: FloatArray,
) -> FloatArray:
    """Prescribed axial descent speed [m/s] of wake rows (see settings): (n_rows, nr, B, ne+1)
    with the "momentum" model, (n_rows, nr, 1, 1) (uniform over each row) with Landgrebe's."""
    if settings.wake_model == "momentum":
        f0, f1 = settings.disc_convection_factor, settings.far_convection_factor
        rr = pb.radius[None, :, None, None]
        out: FloatArray = vi[None, :, None, None] * (
            f0 + (f1 - f0) * dist_m / np.sqrt(rr**2 + dist_m**2)
        )
        return out
    tip_speed = pb.omega * pb.radius
    ct = np.abs(thrust_n) / (pb.rho * pb.area * tip_speed**2)
    k1 = np.maximum(0.25 * (ct / pb.solidity + 0.001 * pb.twist_deg), 0.0)
    k2 = np.maximum(1.41 + 0.0141 * pb.twist_deg, 0.0) * np.sqrt(ct / 2)
    lam = np.sqrt(ct / 2)
    # scale by Glauert's v_i / (Omega R sqrt(C_T/2)) so that forward flight keeps its inflow
    ratio = np.where(lam > 0, vi / np.maximum(tip_speed * lam, 1e-12), 0.0)
    young = np.asarray(age_s)[:, None] < 2 * np.pi / (pb.n_b * pb.omega)
    rate: FloatArray = np.where(young, k1[None, :], k2[None, :]) * (tip_speed * ratio)[None, :]
    return rate[:, :, None, None]  # the same for every node of a row


def core_radius(pb: Problem, settings: InteractionSettings, ages_s: ArrayLike) -> FloatArray:
    """(n_rows, nr) core radius [m] of wake rows of the given ages [s].

    The core ramps linearly from the blade value (``near_core_radius_over_c75``) at age 0 to the
    wake value (``core_radius_over_c75``, paper 0.8 c75) at ``core_ramp_deg`` of rotation, then
    grows by Squire's law (``eddy_viscosity_factor``; 0 = constant).
    """
    ramp_s = np.radians(settings.core_ramp_deg) / pb.omega
    a = np.asarray(ages_s, dtype=float)[:, None]
    w = np.clip(a / ramp_s, 0.0, 1.0) if ramp_s > 0 else np.ones_like(a)
    base = pb.core_near[None, :] + (pb.core0 - pb.core_near)[None, :] * w
    out: FloatArray = np.sqrt(
        base**2
        + 4
        * bs.LAMB_OSEEN_ALPHA
        * settings.eddy_viscosity_factor
        * pb.nu
        * np.maximum(a - ramp_s, 0.0)
    )
    return out


def kept_rows(
    f: int,
    n: int,
    coarsen: int,
    fine_rows: int,
    offset: int = 0,
    far_coarsen: int | None = None,
    far_rows: int | None = None,
) -> IntArray:
    """Rows of the known wake used at step n: the oldest live row f, every row s with
    (s + offset) % coarsen == 0 (fixed emission indices, so the lattice does not flicker from
    step to step; ``offset`` locks the pattern to the rotor's own blade azimuth, so a phase
    shift moves the discretisation with the rotor) older than the fine window, and every row
    of the last ``fine_rows`` steps up to n-1.  With ``far_coarsen`` (a multiple of
    ``coarsen``), rows older than ``far_rows`` steps are kept only where
    (s + offset) % far_coarsen == 0."""
    s_f = max(f, n - fine_rows)
    if far_coarsen is None or far_rows is None or far_coarsen <= coarsen:
        start = ((f + offset) // coarsen + 1) * coarsen - offset
        coarse = np.arange(start, s_f, coarsen, dtype=int)
        return np.concatenate([[f], coarse[coarse > f], np.arange(max(s_f, f + 1), n)]).astype(int)
    s_m = min(s_f, max(f, n - far_rows))
    start = ((f + offset) // far_coarsen + 1) * far_coarsen - offset
    far = np.arange(start, s_m, far_coarsen, dtype=int)
    start = -((-(s_m + offset)) // coarsen) * coarsen - offset  # first multiple >= s_m
    mid = np.arange(start, s_f, coarsen, dtype=int)
    return np.concatenate([[f], far[far > f], mid[mid > f], np.arange(max(s_f, f + 1), n)]).astype(
        int
    )


def lattice_segments(rows: FloatArray, gr: FloatArray, core: FloatArray) -> list[Segments]:
    """Segments of one lattice: rows (Q, B, K+1, 3), ring strengths gr (Q-1, B, K) between
    them, core (Q,) per row; closed by zero-strength rings at both ends."""
    zero = np.zeros((1,) + gr.shape[1:])
    gext = np.concatenate([zero, gr, zero])  # cut ring, rings, unknown ring (0 here)
    gs = gext[:-1] - gext[1:]  # spanwise at each kept row (Q, B, K)
    out = [
        (
            rows[:, :, :-1].reshape(-1, 3),
            rows[:, :, 1:].reshape(-1, 3),
            gs.reshape(-1),
            np.broadcast_to(core[:, None, None], gs.shape).reshape(-1),
        )
    ]
    if rows.shape[0] >= 2:
        pad = np.zeros(gr.shape[:-1] + (1,))
        gt = np.concatenate([pad, gr], -1) - np.concatenate([gr, pad], -1)  # (Q-1,B,K+1)
        cc = 0.5 * (core[1:] + core[:-1])
        out.append(  # trailers, newer -> older
            (
                rows[1:].reshape(-1, 3),
                rows[:-1].reshape(-1, 3),
                gt.reshape(-1),
                np.broadcast_to(cc[:, None, None], gt.shape).reshape(-1),
            )
        )
    return out


def lump_spanwise(rows: FloatArray, gr: FloatArray) -> tuple[FloatArray, FloatArray]:
    """One tip and one root vortex per blade in place of a lattice's spanwise elements.

    rows (Q, B, K+1, 3), ring strengths gr (Q-1, B, K) -> rows (Q, B, 2, 3), strengths
    (Q-1, B, 1).  Each ring keeps its peak circulation (signed, the element of largest
    |Gamma|): the total trailed vorticity outboard and inboard of the peak, so circulation is
    conserved.  At each row the root (tip) node sits at the centroid of the nodes inboard
    (outboard) of the peak, weighted by the magnitude of the trailed vorticity of the rings on
    either side; a row without circulation keeps the root and tip nodes.
    """
    k = gr.shape[-1]
    peak = np.take_along_axis(gr, np.argmax(np.abs(gr), -1)[..., None], -1)  # (Q-1, B, 1)
    pad = np.zeros(gr.shape[:-1] + (1,))
    gt = np.abs(np.concatenate([pad, gr], -1) - np.concatenate([gr, pad], -1))  # (Q-1,B,K+1)
    zero_t = np.zeros((1,) + gt.shape[1:])
    w = np.concatenate([zero_t, gt]) + np.concatenate([gt, zero_t])  # per row (Q, B, K+1)
    g_abs = np.abs(gr)
    zero_r = np.zeros((1,) + gr.shape[1:])
    split = np.argmax(np.concatenate([zero_r, g_abs]) + np.concatenate([g_abs, zero_r]), -1)
    inboard = np.arange(k + 1)[None, None, :] <= split[..., None]  # nodes 0..peak element
    out = np.empty(rows.shape[:2] + (2, 3))
    for side, mask, fallback in ((0, inboard, 0), (1, ~inboard, k)):
        ws = np.where(mask, w, 0.0)
        tot = ws.sum(-1)
        centroid = np.einsum("qbk,qbkx->qbx", ws, rows) / np.where(tot > 0, tot, 1.0)[..., None]
        out[:, :, side] = np.where((tot > 0)[..., None], centroid, rows[:, :, fallback])
    return out, peak


def wake_segments(
    nodes_hist: FloatArray,
    gcum_hist: FloatArray,
    first: IntArray,
    n: int,
    core_hist: FloatArray,
    coarsen: int = 1,
    fine_rows: int = 0,
    offsets: IntArray | None = None,
    far_coarsen: int | None = None,
    far_rows: int | None = None,
    far_lumped: bool = False,
) -> tuple[Segments, IntArray]:
    """Segments of the known wake at step n (the unknown ring of step n excluded), rotor by
    rotor.

    nodes_hist : (n_steps, nr, B, ne+1, 3) row positions (row s emitted at step s); rows
        first[i]..n-1 of rotor i are live, row n is the current bound line.
    gcum_hist : (n_steps, nr, B, ne) cumulative sums over steps of the signed ring strengths
        G(s) (the ring with newer edge at row s carries G(s)).
    first : (nr,) oldest live row per rotor.
    core_hist : (n_steps, nr) core radius of each row [m].
    coarsen, fine_rows : rows older than ``fine_rows`` steps are merged ``coarsen`` at a time;
        a merged ring carries the mean strength of the rings it replaces, so the total shed and
        trailed circulation is conserved.
    offsets : (nr,) per-rotor offsets of the merge pattern (see :func:`kept_rows`).
    far_coarsen, far_rows : the far tier (see :func:`kept_rows`).
    far_lumped : the rings between far-tier rows become one tip and one root vortex per blade
        (:func:`lump_spanwise`); the lumped lattice and the full one each close with their own
        spanwise segment at the newest far-tier row.

    Returns (start (N,3), end (N,3), gamma (N,), core (N,)) and the (nr + 1,) offsets of each
    rotor's segments (rotor i's are offsets[i]..offsets[i+1]-1).
    """
    parts: list[Segments] = []
    nr = nodes_hist.shape[1]
    counts = np.zeros(nr, dtype=int)
    for i in range(nr):  # loop over rotors only; everything inside is vectorised
        f = int(first[i])
        if n - f < 1:
            continue
        n_parts = len(parts)
        off = 0 if offsets is None else int(offsets[i])
        kept = kept_rows(f, n, coarsen, fine_rows, off, far_coarsen, far_rows)
        rows = nodes_hist[kept, i]  # (Q, B, ne+1, 3)
        cum = gcum_hist[kept, i]  # (Q, B, ne)
        span = np.diff(kept).astype(float)
        gr = (cum[1:] - cum[:-1]) / span[:, None, None]  # rings between kept rows (Q-1,..)
        core = core_hist[kept, i]
        # rows 0..n_lump of ``kept`` are far-tier rows: lump the rings between them
        n_lump = (
            int(np.count_nonzero(kept < n - far_rows)) - 1
            if far_lumped and far_rows is not None
            else 0
        )
        if n_lump >= 1:
            lrows, lgr = lump_spanwise(rows[: n_lump + 1], gr[:n_lump])
            parts += lattice_segments(lrows, lgr, core[: n_lump + 1])
            rows, gr, core = rows[n_lump:], gr[n_lump:], core[n_lump:]
        parts += lattice_segments(rows, gr, core)
        counts[i] = sum(p[2].size for p in parts[n_parts:])
    bounds = np.concatenate([[0], np.cumsum(counts)])
    if not parts:
        z = np.zeros((0, 3))
        return (z, z, np.zeros(0), np.zeros(0)), bounds
    s, e, g, c = zip(*parts, strict=True)
    segments = (np.concatenate(s), np.concatenate(e), np.concatenate(g), np.concatenate(c))
    return segments, bounds


class Wake:
    """The wake of all rotors: row positions, distances travelled (kept for the "momentum"
    model only, whose descent depends on them), cumulative ring strengths and the oldest live
    row of each rotor, over the steps of a run.

    Rows older than ``fine_rows`` steps are merged ``coarsen`` at a time with the pattern locked
    to each rotor's phase (``offsets``, in steps).
    """

    def __init__(self, pb: Problem, settings: InteractionSettings, capacity: int):
        nr, nb, ne = pb.n_rotors, pb.n_b, pb.ne
        self.pb, self.settings = pb, settings
        self.nodes = np.zeros((capacity, nr, nb, ne + 1, 3))
        self.dist = np.zeros((capacity, nr, nb, ne + 1))
        self.gcum = np.zeros((capacity, nr, nb, ne))
        self.coarsen = settings.coarsening(pb.flight)
        self.fine_rows = int(round(settings.fine_wake_deg / pb.step_deg))
        self.far_coarsen = settings.far_coarsening(pb.flight)
        self.far_rows = (
            None
            if settings.far_wake_deg is None
            else max(self.fine_rows, int(round(settings.far_wake_deg / pb.step_deg)))
        )
        # merge pattern locked to each rotor's phase Delta Psi_i = chi_i Psi_i (in steps)
        self.offsets: IntArray = np.round(pb.chi * pb.psi0 / pb.dpsi).astype(int)
        self.first: IntArray = np.zeros(nr, dtype=int)

    def grow(self, need: int) -> None:
        """Make room for ``need`` rows."""
        cap = self.nodes.shape[0]
        if need <= cap:
            return
        new = max(need, 2 * cap)
        for name in ("nodes", "dist", "gcum"):
            old = getattr(self, name)
            arr = np.zeros((new,) + old.shape[1:])
            arr[:cap] = old
            setattr(self, name, arr)

    def emit(self, n: int, bound_nodes: FloatArray) -> None:
        """Row n leaves the blades' bound lines (before the circulation of step n is known)."""
        self.nodes[n] = bound_nodes

    def segments(self, n: int, t_s: float) -> tuple[Segments, IntArray]:
        """Segments of the known wake at step n (time ``t_s``) and each rotor's offsets in
        them (:func:`wake_segments`)."""
        pb = self.pb
        ages = np.maximum(t_s - np.arange(n + 1) * pb.dt, 0.0)
        return wake_segments(
            self.nodes,
            self.gcum,
            self.first,
            n,
            core_radius(pb, self.settings, ages),
            self.coarsen,
            self.fine_rows,
            self.offsets,
            self.far_coarsen,
            self.far_rows,
            self.settings.far_wake_lumped,
        )

    def induced_velocity(
        self, n: int, t_s: float, targets_m: FloatArray, interaction: bool = True
    ) -> FloatArray:
        """(n_targets, 3) velocity of the known wake at step n.  Without ``interaction``, each
        rotor's targets (blocks of B * ne in rotor order) see only that rotor's wake."""
        (s, e, g, c), bounds = self.segments(n, t_s)
        backend = self.settings.backend
        if interaction:
            return bs.induced_velocity(targets_m, s, e, g, c, backend=backend)
        u = np.zeros_like(targets_m)
        per = self.pb.n_b * self.pb.ne
        for i in range(self.pb.n_rotors):  # loop over rotors; each sum is vectorised
            ts, ss = slice(i * per, (i + 1) * per), slice(bounds[i], bounds[i + 1])
            u[ts] = bs.induced_velocity(targets_m[ts], s[ss], e[ss], g[ss], c[ss], backend=backend)
        return u

    def shed(self, n: int, gamma: FloatArray) -> None:
        """The rings of row n carry the bound circulation of step n."""
        self.gcum[n] = gamma + (self.gcum[n - 1] if n > 0 else 0.0)

    def convect(self, n: int, vi: FloatArray, thrust_n: FloatArray) -> None:
        """Move rows first..n one time step with the prescribed velocity (free stream plus the
        axial descent of each rotor's wake model)."""
        pb = self.pb
        lo = int(self.first.min())
        wdev = descent_velocity(
            pb,
            self.settings,
            vi,
            thrust_n,
            self.dist[lo : n + 1],
            ((n - np.arange(lo, n + 1)) * pb.dt).astype(float),
        )
        vel = pb.v_air + (-wdev[..., None]) * pb.axis[None, :, None, None, :]
        self.nodes[lo : n + 1] += vel * pb.dt
        if self.settings.wake_model == "momentum":  # only its descent depends on the distance
            self.dist[lo : n + 1] += np.linalg.norm(vel, axis=-1) * pb.dt

    def cut(self, n: int) -> None:
        """Drop whole rows behind the cut-off plane x = ``pb.x_cut``, oldest first."""
        x_cut = self.pb.x_cut
        if not np.isfinite(x_cut):
            return
        first = self.first
        for i in range(self.pb.n_rotors):  # loop over rotors; rows are dropped oldest first
            while first[i] < n and np.max(self.nodes[first[i], i, :, :, 0]) < x_cut:
                first[i] += 1

    def rows_per_rotor(self, n: int) -> list[int]:
        """Live rows per rotor after n steps."""
        return [int(v) for v in (n - self.first)]
