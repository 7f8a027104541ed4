"""Time-marching multi-rotor nonlinear lifting line with a vortex-lattice wake (issue 6).

Model (see docs/interaction.md for the derivations and the choices):

* Every blade is a lifting line on its quarter-chord line, cut into ``n_elements`` spanwise
  elements (half-cosine spacing, root cut-out of the blade).  Each element carries a bound vortex
  segment of circulation Gamma = 0.5 W c cl(alpha), with W the section velocity and alpha the
  local effective angle of attack from the engine's polars.  The collocation point is the
  element's midpoint on the bound line.
* At every time step each blade leaves a row of wake nodes (its bound-line nodes).  Consecutive
  rows form a vortex-ring lattice; the ring whose newer edge is the row emitted at step s carries
  the bound circulation of step s.  In segment form this gives trailed vorticity (spanwise
  differences of Gamma) along the rows and shed vorticity (temporal differences) across them.
* The circulation of all blades of all rotors at the new step is solved together by a relaxed
  fixed-point iteration on Gamma = 0.5 W c cl(alpha): the velocity at the collocation points is
  free stream + blade motion + the induced velocity of all older wake (computed once per step,
  the hot loop) + the induced velocity of the unknown rings (bound vortex, near-wake trailers
  and shed segment; an influence matrix per step).  The iteration stops when
  max |Delta Gamma| <= ``tolerance`` * max |Gamma|.
* Wake convection is prescribed (rotor-averaged): every wake node moves with the free stream
  plus its own rotor's momentum-theory induced velocity along the rotor axis, developing with
  the distance travelled s like the actuator disc's axial field, w(s) = v_i (1 + s/sqrt(R^2+s^2))
  (v_i at the disc, 2 v_i far downstream).  v_i follows the rotor's simulated thrust averaged
  over the last revolution (Glauert's momentum formula with the free stream through the disc).
  No wake-on-wake (free-wake) induction: the cost target rules it out (docs).
* The wake is cut ``wake_cutoff_diameters`` rotor diameters behind the rearmost disc edge in
  forward flight; in hover it is kept whole.
* Vortex cores: Vatistas n = 2, radius 0.8 c75 by default, optional Squire growth with age.

Frames: the simulation runs in the acoustic frame (local horizontal frame, x forward, z up, the
vehicle at rest and the air streaming at -V).  Body-frame geometry is rotated by the roll and
pitch attitude (pitch positive nose-up).  Rotor i's blade k sits at azimuth
Psi_i + chi_i (2 pi k / B + Omega t) about its hub (``Rotor.blade_azimuths_rad``), so the phase
vector enters through ``Vehicle.with_phases`` (paper eq. 2).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..aero.polars import BladePolars, default_blade_polars
from ..flight import FlightCondition
from ..geometry import Vehicle
from . import biot_savart as bs


def _single_thread_blas():
    """Context limiting BLAS/OpenMP pools to one thread (no-op without threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


def attitude_matrix(pitch_rad: float = 0.0, roll_rad: float = 0.0) -> np.ndarray:
    """Rotation from body-frame components to the local horizontal (acoustic) frame.

    Pitch positive nose-up (body x tilts towards +z), roll positive starboard-down... applied as
    R = R_y(pitch) R_x(roll) with v_h = R v_b.  Body z maps to (-sin pitch, ., cos pitch) for
    zero roll, so a nose-down pitch tilts the rotor thrust forward.
    """
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    r_pitch = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])
    r_roll = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return r_pitch @ r_roll


@dataclass(frozen=True)
class InteractionSettings:
    """Settings of the time-marching simulation.

    Parameters
    ----------
    n_elements : spanwise elements per blade (>= 16 for the issue's model).
    time_step_deg : rotor rotation per time step [deg]; None = 6 in hover, 2 in forward flight
        (paper Tables 3 and 5).  360 / time_step_deg must be an integer.
    n_revolutions : simulated revolutions (the last one is recorded), >= 1.
    core_radius_over_c75 : vortex core radius / chord at 0.75 R (paper: 0.8).
    eddy_viscosity_factor : Squire core-growth factor delta (0 = no growth).
    wake_cutoff_diameters : in forward flight, wake rows whose nodes all lie this many rotor
        diameters behind the rearmost disc edge are dropped; None keeps the wake whole.
        Hover never cuts.
    tolerance : circulation iteration stops at max|dGamma| <= tolerance * max|Gamma|.
    max_iterations : cap of the circulation iteration per step.
    relaxation : under-relaxation factor of the fixed-point update, in (0, 1].
    backend : Biot-Savart back-end ("auto", "numpy", "numba").
    progress : print a line per revolution on stderr.
    interaction : True: every element sees all bound and wake vorticity of all rotors; False:
        each rotor sees only its own (isolated rotors in one run, the no-interaction
        reference).
    near_core_radius_over_c75, core_ramp_deg : core radius of the bound vortices and the
        newest wake ring / c75, ramped linearly to ``core_radius_over_c75`` over
        ``core_ramp_deg`` of wake age (default: the paper's 0.8 c75 everywhere, no ramp).
    wake_coarsening : wake rows older than ``fine_wake_deg`` are merged this many at a time
        (mean ring strength, circulation conserved); None = 1 in hover, 3 in forward flight
        (2-deg steps -> 6-deg far-wake rows).
    fine_wake_deg : wake age [deg of rotation] kept at full time resolution.
    wake_model : prescribed convection along the rotor axis on top of the free stream:
        "landgrebe" (default): Landgrebe's (1972) descent rates, k1 = 0.25 (C_T/sigma +
        0.001 theta_tw) Omega R until the next blade passes, then k2 = (1.41 + 0.0141 theta_tw)
        sqrt(C_T/2) Omega R, with C_T the rotor's simulated thrust coefficient (theta_tw in
        deg); "momentum": v_i (f0 + (f1 - f0) s / sqrt(R^2 + s^2)), s the distance travelled,
        v_i Glauert's momentum value (f0 = f1 = 1: the undistorted wake).
    disc_convection_factor, far_convection_factor : f0, f1 of the "momentum" model.
    """

    n_elements: int = 16
    time_step_deg: float | None = None
    n_revolutions: int = 12
    core_radius_over_c75: float = bs.CORE_RADIUS_OVER_C75
    eddy_viscosity_factor: float = 0.0
    wake_cutoff_diameters: float | None = 2.0
    tolerance: float = 1e-4
    max_iterations: int = 60
    relaxation: float = 0.5
    backend: str = "auto"
    progress: bool = False
    interaction: bool = True
    near_core_radius_over_c75: float = bs.CORE_RADIUS_OVER_C75
    core_ramp_deg: float = 0.0
    wake_coarsening: int | None = None
    fine_wake_deg: float = 60.0
    wake_model: str = "landgrebe"
    disc_convection_factor: float = 1.0
    far_convection_factor: float = 1.0

    def __post_init__(self):
        if self.n_elements < 2:
            raise ValueError("n_elements must be >= 2")
        if self.n_revolutions < 1:
            raise ValueError("n_revolutions must be >= 1")
        if self.time_step_deg is not None:
            n = 360.0 / self.time_step_deg
            if self.time_step_deg <= 0 or abs(n - round(n)) > 1e-9:
                raise ValueError(
                    f"360 / time_step_deg must be a positive integer, "
                    f"got time_step_deg = {self.time_step_deg}"
                )
        if self.core_radius_over_c75 < 0 or self.eddy_viscosity_factor < 0:
            raise ValueError("core radius and eddy-viscosity factor must be non-negative")
        if self.wake_cutoff_diameters is not None and self.wake_cutoff_diameters <= 0:
            raise ValueError("wake_cutoff_diameters must be positive or None")
        if not 0 < self.relaxation <= 1:
            raise ValueError("relaxation must lie in (0, 1]")
        if self.wake_coarsening is not None and self.wake_coarsening < 1:
            raise ValueError("wake_coarsening must be >= 1 or None")
        if self.fine_wake_deg < 0:
            raise ValueError("fine_wake_deg must be >= 0")
        if self.wake_model not in ("landgrebe", "momentum"):
            raise ValueError(
                f"wake_model must be 'landgrebe' or 'momentum', got {self.wake_model!r}"
            )
        if self.tolerance <= 0 or self.max_iterations < 1:
            raise ValueError("tolerance must be positive and max_iterations >= 1")

    def step_deg(self, flight: FlightCondition) -> float:
        if self.time_step_deg is not None:
            return float(self.time_step_deg)
        return 6.0 if _is_hover(flight) else 2.0


def _is_hover(flight: FlightCondition) -> bool:
    return flight.airspeed_m_s == 0.0


@dataclass
class InteractionResult:
    """Outcome of a simulation.

    Attributes
    ----------
    time_s : (n_t,) times of the recorded (last) revolution [s], uniform over one period.
    positions_m : (n_rotors, n_t, B * n_elem, 3) element collocation points, acoustic frame.
    force_on_fluid_n : (n_rotors, n_t, B * n_elem, 3) element forces on the fluid [N].
    volume_m3 : (n_rotors, B * n_elem) element volumes (section area x width) [m^3].
    thrust_n, torque_nm, power_w : (n_rotors,) means over the recorded revolution; thrust along
        the rotor axis, torque = power / Omega.
    hub_force_n, hub_moment_nm : (n_rotors, 3) mean aerodynamic force on each rotor and its
        moment about the hub, body-frame components [N, N m].
    hubs_m, directions : hub positions in the acoustic frame and rotation directions.
    pitch_rad, roll_rad, collectives_rad : the controls of the recorded revolution.
    thrust_history_n : (n_steps, n_rotors) thrust at every step.
    gamma_m2_s : (n_t, n_rotors, B, n_elem) bound circulation (lift-positive) over the last rev.
    alpha_rad : (n_t, n_rotors, B, n_elem) effective angle of attack over the last revolution.
    iterations_max, unconverged_steps : the circulation iteration's worst count and the number of
        steps that hit ``max_iterations``.
    wall_time_s : aerodynamics wall time.
    settings : the settings used; step_deg the time step actually used.
    """

    time_s: np.ndarray
    positions_m: np.ndarray
    force_on_fluid_n: np.ndarray
    volume_m3: np.ndarray
    thrust_n: np.ndarray
    torque_nm: np.ndarray
    power_w: np.ndarray
    hub_force_n: np.ndarray
    hub_moment_nm: np.ndarray
    thrust_history_n: np.ndarray
    gamma_m2_s: np.ndarray
    alpha_rad: np.ndarray
    iterations_max: int
    unconverged_steps: int
    wall_time_s: float
    step_deg: float
    omega_rad_s: float
    settings: InteractionSettings
    hubs_m: np.ndarray = None
    directions: np.ndarray = None
    pitch_rad: float = 0.0
    roll_rad: float = 0.0
    collectives_rad: np.ndarray = None
    meta: dict = field(default_factory=dict)


def _glauert_vi(thrust_n, rho, area_m2, v_par, v_perp_down):
    """Momentum induced velocity v_i = T / (2 rho A sqrt(V_par^2 + (V_perp + v_i)^2)).

    ``v_perp_down`` is the free-stream component through the disc, positive downward (along the
    wake); ``v_par`` the in-plane component.  Negative thrust is treated by its magnitude.
    """
    t = np.abs(np.asarray(thrust_n, dtype=float))
    vh = np.sqrt(t / (2 * rho * area_m2))
    vi = vh.copy()
    for _ in range(60):  # fixed-point on a contraction, vectorised over rotors
        vi_new = t / (2 * rho * area_m2 * np.sqrt(v_par**2 + (v_perp_down + vi) ** 2) + 1e-30)
        vi = 0.5 * (vi + vi_new)
    return vi


class _Problem:
    """Static data of one simulation (geometry in the acoustic frame)."""

    def __init__(
        self,
        vehicle: Vehicle,
        flight: FlightCondition,
        pitch_rad: float,
        roll_rad: float,
        polars: BladePolars,
        settings: InteractionSettings,
    ):
        self.vehicle = vehicle
        self.flight = flight
        self.settings = settings
        self.polars = polars
        self.n_rotors = vehicle.n_rotors
        self.n_b = vehicle.n_blades
        self.omega = vehicle.omega_rad_s
        self.rot = attitude_matrix(pitch_rad, roll_rad)
        self.atm = flight.atmosphere
        self.rho = self.atm.density_kg_m3
        self.step_deg = settings.step_deg(flight)
        self.dpsi = np.radians(self.step_deg)
        self.dt = self.dpsi / self.omega
        self.steps_per_rev = int(round(360.0 / self.step_deg))
        self.n_steps = self.steps_per_rev * settings.n_revolutions
        ne = settings.n_elements
        self.ne = ne
        blades = [r.blade for r in vehicle.rotors]
        # spanwise discretisation per rotor (rotors may in principle differ)
        edges = []
        for bl in blades:
            e = bl.root_cutout_m + (bl.radius_m - bl.root_cutout_m) * np.sin(
                0.5 * np.pi * np.linspace(0.0, 1.0, ne + 1)
            )
            edges.append(e)
        self.r_edge = np.array(edges)  # (nr, ne+1)
        self.r_mid = 0.5 * (self.r_edge[:, 1:] + self.r_edge[:, :-1])  # (nr, ne)
        self.dr = np.diff(self.r_edge, axis=1)
        self.radius = np.array([bl.radius_m for bl in blades])
        self.chord = np.array([bl.chord_m(rm) for bl, rm in zip(blades, self.r_mid, strict=False)])
        self.twist = np.array([bl.twist_at(rm) for bl, rm in zip(blades, self.r_mid, strict=False)])
        self.volume = (
            np.array([bl.section_area_m2(rm) for bl, rm in zip(blades, self.r_mid, strict=False)])
            * self.dr
        )
        self.collective = np.array([r.collective_rad for r in vehicle.rotors])
        self.pitch_angle = self.twist + self.collective[:, None]  # (nr, ne)
        self.chi = vehicle.directions.astype(float)
        self.psi0 = np.array([r.initial_azimuth_rad for r in vehicle.rotors])
        self.hub = vehicle.hubs_m @ self.rot.T  # (nr, 3) acoustic frame
        self.axis = np.tile(self.rot[:, 2], (self.n_rotors, 1))  # rotor axis (body z)
        c75 = np.array([bl.chord_m(0.75 * bl.radius_m) for bl in blades])
        self.core0 = settings.core_radius_over_c75 * c75  # (nr,)
        self.core_near = settings.near_core_radius_over_c75 * c75  # (nr,) at the blade
        self.v_air = flight.medium_velocity_m_s.astype(float)  # air velocity, acoustic frame
        self.area = np.pi * self.radius**2
        # free stream through the disc (positive downward along the axis) and in plane
        vperp = -(self.axis @ self.v_air)
        self.v_perp_down = vperp
        self.v_par = np.linalg.norm(self.v_air[None, :] + vperp[:, None] * self.axis, axis=1)
        self.hover = _is_hover(flight)
        if self.hover or settings.wake_cutoff_diameters is None:
            self.x_cut = -np.inf
        else:
            x_rear = np.min(self.hub[:, 0] - self.radius)
            self.x_cut = x_rear - settings.wake_cutoff_diameters * 2 * np.max(self.radius)
        self.nu = (
            1.458e-6 * self.atm.temperature_k**1.5 / (self.atm.temperature_k + 110.4) / self.rho
        )
        self.r_over_R = self.r_mid / self.radius[:, None]
        self.solidity = np.array([r.n_blades for r in vehicle.rotors]) * c75 / (np.pi * self.radius)
        self.twist_deg = np.degrees(
            [bl.twist_at(bl.radius_m) - bl.twist_at(bl.root_cutout_m) for bl in blades]
        )

    def set_controls(self, collectives_rad, pitch_rad: float, roll_rad: float):
        """Change collectives and attitude (geometry in the acoustic frame follows)."""
        self.collective = np.asarray(collectives_rad, dtype=float).copy()
        self.pitch_angle = self.twist + self.collective[:, None]
        self.rot = attitude_matrix(pitch_rad, roll_rad)
        self.hub = self.vehicle.hubs_m @ self.rot.T
        self.axis = np.tile(self.rot[:, 2], (self.n_rotors, 1))
        vperp = -(self.axis @ self.v_air)
        self.v_perp_down = vperp
        self.v_par = np.linalg.norm(self.v_air[None, :] + vperp[:, None] * self.axis, axis=1)

    # -- kinematics ------------------------------------------------------------------------
    def blade_frames(self, t_s: float):
        """Azimuths (nr, B) and body->acoustic unit vectors e_r, e_t (nr, B, 3) at time t."""
        k = np.arange(self.n_b)
        psi = self.psi0[:, None] + self.chi[:, None] * (
            2 * np.pi * k[None, :] / self.n_b + self.omega * t_s
        )
        zero = np.zeros_like(psi)
        er_b = np.stack([np.cos(psi), np.sin(psi), zero], -1)
        et_b = self.chi[:, None, None] * np.stack([-np.sin(psi), np.cos(psi), zero], -1)
        return psi, er_b @ self.rot.T, et_b @ self.rot.T

    def nodes(self, er):
        """Bound-line node positions (nr, B, ne+1, 3)."""
        return self.hub[:, None, None, :] + self.r_edge[:, None, :, None] * er[:, :, None, :]

    def colloc(self, er):
        return self.hub[:, None, None, :] + self.r_mid[:, None, :, None] * er[:, :, None, :]


def _descent_velocity(pb, settings, vi, thrust_n, dist_m, age_s):
    """(n_rows, nr, 1, 1) prescribed axial descent speed [m/s] of wake rows (see settings)."""
    if settings.wake_model == "momentum":
        f0, f1 = settings.disc_convection_factor, settings.far_convection_factor
        rr = pb.radius[None, :, None, None]
        return vi[None, :, None, None] * (f0 + (f1 - f0) * dist_m / np.sqrt(rr**2 + dist_m**2))
    tip_speed = pb.omega * pb.radius
    ct = np.abs(thrust_n) / (pb.rho * pb.area * tip_speed**2)
    k1 = np.maximum(0.25 * (ct / pb.solidity + 0.001 * pb.twist_deg), 0.0)
    k2 = np.maximum(1.41 + 0.0141 * pb.twist_deg, 0.0) * np.sqrt(ct / 2)
    lam = np.sqrt(ct / 2)
    # scale by Glauert's v_i / (Omega R sqrt(C_T/2)) so that forward flight keeps its inflow
    ratio = np.where(lam > 0, vi / np.maximum(tip_speed * lam, 1e-12), 0.0)
    young = np.asarray(age_s)[:, None] < 2 * np.pi / (pb.n_b * pb.omega)
    rate = np.where(young, k1[None, :], k2[None, :]) * (tip_speed * ratio)[None, :]
    return np.broadcast_to(rate[:, :, None, None], dist_m.shape)


def _core_radius(pb, settings, ages_s):
    """(n_rows, nr) core radius [m] of wake rows of the given ages [s].

    The core ramps linearly from the blade value (``near_core_radius_over_c75``) at age 0 to the
    wake value (``core_radius_over_c75``, paper 0.8 c75) at ``core_ramp_deg`` of rotation, then
    grows by Squire's law (``eddy_viscosity_factor``; 0 = constant).
    """
    ramp_s = np.radians(settings.core_ramp_deg) / pb.omega
    a = np.asarray(ages_s, dtype=float)[:, None]
    w = np.clip(a / ramp_s, 0.0, 1.0) if ramp_s > 0 else np.ones_like(a)
    base = pb.core_near[None, :] + (pb.core0 - pb.core_near)[None, :] * w
    return np.sqrt(
        base**2
        + 4
        * bs.LAMB_OSEEN_ALPHA
        * settings.eddy_viscosity_factor
        * pb.nu
        * np.maximum(a - ramp_s, 0.0)
    )


def _kept_rows(f: int, n: int, coarsen: int, fine_rows: int, offset: int = 0) -> np.ndarray:
    """Rows of the known wake used at step n: the oldest live row f, every row s with
    (s + offset) % coarsen == 0 (fixed emission indices, so the lattice does not flicker from
    step to step; ``offset`` locks the pattern to the rotor's own blade azimuth, so a phase
    shift moves the discretisation with the rotor) older than the fine window, and every row
    of the last ``fine_rows`` steps up to n-1."""
    s_f = max(f, n - fine_rows)
    start = ((f + offset) // coarsen + 1) * coarsen - offset
    coarse = np.arange(start, s_f, coarsen, dtype=int)
    return np.concatenate([[f], coarse[coarse > f], np.arange(max(s_f, f + 1), n)]).astype(int)


def _wake_segments(
    nodes_hist, gcum_hist, first, n, core_hist, coarsen=1, fine_rows=0, offsets=None
):
    """Segments of the known wake at step n (the unknown ring of step n excluded).

    nodes_hist : (n_steps, nr, B, ne+1, 3) row positions (row s emitted at step s); rows
        first[i]..n-1 of rotor i are live, row n is the current bound line.
    gcum_hist : (n_steps, nr, B, ne) cumulative sums over steps of the signed ring strengths
        G(s) (the ring with newer edge at row s carries G(s)).
    first : (nr,) oldest live row per rotor.
    core_hist : (n_steps, nr) core radius of each row [m].
    coarsen, fine_rows : rows older than ``fine_rows`` steps are merged ``coarsen`` at a time;
        a merged ring carries the mean strength of the rings it replaces, so the total shed and
        trailed circulation is conserved.
    offsets : (nr,) per-rotor offsets of the merge pattern (see :func:`_kept_rows`).

    Returns start (N,3), end (N,3), gamma (N,), core (N,).
    """
    starts, ends, gams, cores = [], [], [], []
    nr = nodes_hist.shape[1]
    for i in range(nr):  # loop over rotors only; everything inside is vectorised
        f = int(first[i])
        if n - f < 1:
            continue
        kept = _kept_rows(f, n, coarsen, fine_rows, 0 if offsets is None else int(offsets[i]))
        rows = nodes_hist[kept, i]  # (Q, B, ne+1, 3)
        cum = gcum_hist[kept, i]  # (Q, B, ne)
        span = np.diff(kept).astype(float)
        gr = (cum[1:] - cum[:-1]) / span[:, None, None]  # rings between kept rows (Q-1,..)
        zero = np.zeros((1,) + gr.shape[1:])
        gext = np.concatenate([zero, gr, zero])  # cut ring, rings, unknown ring (0 here)
        gs = gext[:-1] - gext[1:]  # spanwise at each kept row (Q, B, ne)
        core = core_hist[kept, i]
        starts.append(rows[:, :, :-1].reshape(-1, 3))
        ends.append(rows[:, :, 1:].reshape(-1, 3))
        gams.append(gs.reshape(-1))
        cores.append(np.broadcast_to(core[:, None, None], gs.shape).reshape(-1))
        if len(kept) >= 2:
            pad = np.zeros(gr.shape[:-1] + (1,))
            gt = np.concatenate([pad, gr], -1) - np.concatenate([gr, pad], -1)  # (Q-1,B,ne+1)
            starts.append(rows[1:].reshape(-1, 3))  # newer -> older
            ends.append(rows[:-1].reshape(-1, 3))
            gams.append(gt.reshape(-1))
            cc = 0.5 * (core[1:] + core[:-1])
            cores.append(np.broadcast_to(cc[:, None, None], gt.shape).reshape(-1))
    if not starts:
        z = np.zeros((0, 3))
        return z, z, np.zeros(0), np.zeros(0)
    return (
        np.concatenate(starts),
        np.concatenate(ends),
        np.concatenate(gams),
        np.concatenate(cores),
    )


def _ring_segments(bound_nodes, prev_nodes, core):
    """The four segments of each unknown ring (bound line at step n, older edge at row n-1).

    bound_nodes, prev_nodes : (nr, B, ne+1, 3); core : (nr,).
    Returns start, end (n_unknown, 4, 3) and core (n_unknown, 4), ordered bound, tip trailer,
    older spanwise edge, root trailer; unit circulation circulates bound root->tip.
    """
    a = bound_nodes[:, :, :-1]
    b = bound_nodes[:, :, 1:]
    a2 = prev_nodes[:, :, :-1]
    b2 = prev_nodes[:, :, 1:]
    start = np.stack([a, b, b2, a2], -2).reshape(-1, 4, 3)
    end = np.stack([b, b2, a2, a], -2).reshape(-1, 4, 3)
    c = np.broadcast_to(core[:, None, None, None], a.shape[:3] + (4,)).reshape(-1, 4)
    return start, end, c


def _solve_circulation(
    g_start, u_base, amat, et, en, theta, chord, chi, r_over_R, polars, settings
):
    """Solve G = chi * 0.5 W c cl(alpha) for all blade elements at once (damped Newton).

    g_start : (nr, B, ne) initial signed circulation; u_base : (nr, B, ne, 3) velocity of the air
    relative to each element without the unknown rings; amat : (n_col, n_unknown, 3) velocity
    per unit signed circulation of each unknown ring; et, en : (nr, B, ne or 1, 3) direction of
    motion and rotor axis; theta : pitch angle; chord; chi : direction per rotor.

    The residual R(G) = G - chi 0.5 W c cl(alpha(G)) is driven to
    max |R| <= tolerance * max |G| with the exact Jacobian of W and alpha and the polar's
    local lift slope (central difference); a step that does not reduce max |R| is halved (down
    to 1/16), then the relaxation factor is used as a fallback.
    Returns (G, iterations, converged).
    """
    shape = g_start.shape
    n_unk = int(np.prod(shape))
    a_t = -np.einsum("mnk,mk->mn", amat, et.reshape(-1, 3))  # d u_t / d G
    a_p = -np.einsum("mnk,mk->mn", amat, en.reshape(-1, 3))  # d u_p / d G
    et_f = et.reshape(-1, 3)
    en_f = en.reshape(-1, 3)
    coef = (chi * 0.5 * chord * np.ones(shape)).reshape(-1)
    th = (theta * np.ones(shape)).reshape(-1)
    rr = np.broadcast_to(r_over_R, shape).reshape(-1)
    ub = u_base.reshape(-1, 3)
    ut0 = -np.einsum("mk,mk->m", ub, et_f)
    up0 = -np.einsum("mk,mk->m", ub, en_f)
    da = 1e-4

    def evaluate(g):
        ut = ut0 + a_t @ g
        up = up0 + a_p @ g
        w = np.hypot(ut, up)
        alpha = th - np.arctan2(up, ut)
        cl, _ = polars.coefficients(alpha, rr)
        return g - coef * w * np.asarray(cl), ut, up, w, alpha, np.asarray(cl)

    g = g_start.reshape(-1).astype(float).copy()
    res, ut, up, w, alpha, cl = evaluate(g)
    eye = np.eye(n_unk)
    converged = False
    it = 0
    for it in range(1, settings.max_iterations + 1):  # noqa: B007 (returned)
        scale = max(np.max(np.abs(g)), np.max(np.abs(coef * w * cl)), 1e-12)
        if np.max(np.abs(res)) <= settings.tolerance * scale:
            converged = True
            break
        clp, _ = polars.coefficients(alpha + da, rr)
        clm, _ = polars.coefficients(alpha - da, rr)
        slope = (np.asarray(clp) - np.asarray(clm)) / (2 * da)
        w2 = np.maximum(w * w, 1e-12)
        dw = (ut[:, None] * a_t + up[:, None] * a_p) / np.sqrt(w2)[:, None]
        dalpha = -(ut[:, None] * a_p - up[:, None] * a_t) / w2[:, None]
        jac = eye - coef[:, None] * (dw * cl[:, None] + (w * slope)[:, None] * dalpha)
        try:
            step = np.linalg.solve(jac, -res)
        except np.linalg.LinAlgError:
            step = -settings.relaxation * res
        r0 = np.max(np.abs(res))
        lam = 1.0
        for _ in range(5):
            trial = evaluate(g + lam * step)
            if np.max(np.abs(trial[0])) < r0:
                break
            lam *= 0.5
        else:
            trial = evaluate(g - settings.relaxation * res)
            lam = None
        g = g + (lam * step if lam is not None else -settings.relaxation * res)
        res, ut, up, w, alpha, cl = trial
    return g.reshape(shape), it, converged


class Simulation:
    """A resumable time-marching simulation (the state of :func:`simulate`).

    ``advance(n_rev)`` marches whole revolutions; ``set_controls`` changes collectives and
    attitude in flight (the wake already shed stays where it is: the paper's "restart from the
    developed wake"); ``result()`` packages the last revolution.

    Parameters are those of :func:`simulate`.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        flight: FlightCondition,
        pitch_rad: float = 0.0,
        roll_rad: float = 0.0,
        settings: InteractionSettings | None = None,
        polars: BladePolars | None = None,
        log=None,
    ):
        self.settings = settings or InteractionSettings()
        self.polars = polars or default_blade_polars()
        self.vehicle = vehicle
        self.flight = flight
        self.log = log if log is not None else sys.stderr
        self.pb = _Problem(vehicle, flight, pitch_rad, roll_rad, self.polars, self.settings)
        self.pitch_rad, self.roll_rad = float(pitch_rad), float(roll_rad)
        pb = self.pb
        nr, nb, ne = pb.n_rotors, pb.n_b, pb.ne
        self.n_rev = pb.steps_per_rev
        cap = pb.n_steps + self.n_rev
        self.nodes_hist = np.zeros((cap, nr, nb, ne + 1, 3))
        self.dist_hist = np.zeros((cap, nr, nb, ne + 1))
        self.gcum_hist = np.zeros((cap, nr, nb, ne))
        self.thrust_hist = np.zeros((cap, nr))
        self.coarsen = (
            self.settings.wake_coarsening
            if self.settings.wake_coarsening
            else (1 if pb.hover else 3)
        )
        self.fine_rows = int(round(self.settings.fine_wake_deg / pb.step_deg))
        # merge pattern locked to each rotor's phase Delta Psi_i = chi_i Psi_i (in steps)
        self.offsets = np.round(pb.chi * pb.psi0 / pb.dpsi).astype(int)
        self.first = np.zeros(nr, dtype=int)
        self.n = 0
        self.gamma_prev = None
        self.it_max, self.n_unconv = 0, 0
        n_rev = self.n_rev
        self.rec = {
            "pos": np.zeros((n_rev, nr, nb, ne, 3)),
            "force": np.zeros((n_rev, nr, nb, ne, 3)),
            "gamma": np.zeros((n_rev, nr, nb, ne)),
            "alpha": np.zeros((n_rev, nr, nb, ne)),
            "power": np.zeros((n_rev, nr)),
            "hub_force": np.zeros((n_rev, nr, 3)),
            "hub_moment": np.zeros((n_rev, nr, 3)),
        }
        self.vi = _glauert_vi(
            np.full(nr, vehicle.mass_kg * 9.80665 / nr), pb.rho, pb.area, pb.v_par, pb.v_perp_down
        )
        self.aero_time_s = 0.0

    # -- controls --------------------------------------------------------------------------
    def set_controls(self, collectives_rad, pitch_rad: float, roll_rad: float = 0.0):
        """New collectives (n_rotors,) [rad] and attitude [rad] from the next step on."""
        coll = np.broadcast_to(np.asarray(collectives_rad, dtype=float), (self.pb.n_rotors,))
        self.vehicle = self.vehicle.with_collectives(coll)
        self.pitch_rad, self.roll_rad = float(pitch_rad), float(roll_rad)
        self.pb.set_controls(coll, self.pitch_rad, self.roll_rad)

    def _grow(self, need: int):
        cap = self.nodes_hist.shape[0]
        if need <= cap:
            return
        new = max(need, 2 * cap)
        for name in ("nodes_hist", "dist_hist", "gcum_hist", "thrust_hist"):
            old = getattr(self, name)
            arr = np.zeros((new,) + old.shape[1:])
            arr[:cap] = old
            setattr(self, name, arr)

    # -- marching --------------------------------------------------------------------------
    def advance(self, n_revolutions: int):
        """March ``n_revolutions`` whole revolutions."""
        if int(n_revolutions) < 1:
            raise ValueError("advance needs at least one revolution")
        t_wall = time.perf_counter()
        self._grow(self.n + int(n_revolutions) * self.n_rev + 1)
        with _single_thread_blas():  # small dense systems: BLAS threads only contend
            for _ in range(int(n_revolutions) * self.n_rev):
                self._step()
                if self.settings.progress and self.n % self.n_rev == 0:
                    tm = self.thrust_hist[self.n - self.n_rev : self.n].mean(0)
                    print(
                        f"interaction: revolution {self.n // self.n_rev}, thrust "
                        f"{np.array2string(tm, precision=0)} N, "
                        f"{self.aero_time_s + time.perf_counter() - t_wall:.1f} s",
                        file=self.log,
                        flush=True,
                    )
        self.aero_time_s += time.perf_counter() - t_wall
        return self

    def _step(self):
        pb, settings, polars = self.pb, self.settings, self.polars
        nr, nb, ne = pb.n_rotors, pb.n_b, pb.ne
        n, n_rev = self.n, self.n_rev
        nodes_hist, gcum_hist, first = self.nodes_hist, self.gcum_hist, self.first
        chi = pb.chi[:, None, None]
        chord = pb.chord[:, None, :]
        theta = pb.pitch_angle[:, None, :]
        rR = np.broadcast_to(pb.r_over_R[:, None, :], (nr, nb, ne))
        t = n * pb.dt
        psi, er, et = pb.blade_frames(t)
        bound = pb.nodes(er)
        nodes_hist[n] = bound
        xc = pb.colloc(er).reshape(-1, 3)
        en = pb.axis[:, None, :]
        v_blade = (pb.omega * pb.r_mid[:, None, :, None]) * et[:, :, None, :]  # (nr,B,ne,3)
        ages = np.maximum(t - np.arange(n + 1) * pb.dt, 0.0)
        core_hist = _core_radius(pb, settings, ages)
        if settings.interaction:
            s, e, g, c = _wake_segments(
                nodes_hist,
                gcum_hist,
                first,
                n,
                core_hist,
                self.coarsen,
                self.fine_rows,
                self.offsets,
            )
            u_wake = bs.induced_velocity(xc, s, e, g, c, backend=settings.backend)
        else:  # every rotor in its own wake only (the isolated-rotor reference)
            u_wake = np.zeros_like(xc)
            per = nb * ne
            for i in range(nr):  # loop over rotors; each sum is vectorised
                s, e, g, c = _wake_segments(
                    nodes_hist[:, i : i + 1],
                    gcum_hist[:, i : i + 1],
                    first[i : i + 1],
                    n,
                    core_hist[:, i : i + 1],
                    self.coarsen,
                    self.fine_rows,
                    self.offsets[i : i + 1],
                )
                u_wake[i * per : (i + 1) * per] = bs.induced_velocity(
                    xc[i * per : (i + 1) * per], s, e, g, c, backend=settings.backend
                )
        u_wake = u_wake.reshape(nr, nb, ne, 3)
        if n > 0:
            rs, re_, rc = _ring_segments(bound, nodes_hist[n - 1], pb.core_near)
            m = rs.shape[0]
            amat = bs.influence_matrix(
                xc, rs.reshape(-1, 3), re_.reshape(-1, 3), rc.reshape(-1), backend=settings.backend
            )
            amat = amat.reshape(xc.shape[0], m, 4, 3).sum(2)  # (n_col, n_unknown, 3)
            if not settings.interaction:
                owner = np.repeat(np.arange(nr), nb * ne)
                amat = amat * (owner[:, None] == owner[None, :])[..., None]
        else:
            amat = np.zeros((xc.shape[0], nr * nb * ne, 3))
        u_base = pb.v_air[None, None, None, :] - v_blade + u_wake
        g_start = np.zeros((nr, nb, ne)) if self.gamma_prev is None else self.gamma_prev
        g0, it, converged = _solve_circulation(
            g_start,
            u_base,
            amat,
            np.broadcast_to(et[:, :, None, :], u_base.shape),
            np.broadcast_to(en[:, :, None, :], u_base.shape),
            theta,
            chord,
            chi,
            rR,
            polars,
            settings,
        )
        self.it_max = max(self.it_max, it)
        self.n_unconv += not converged
        u = u_base + np.einsum("mnk,n->mk", amat, g0.reshape(-1)).reshape(nr, nb, ne, 3)
        ut = -np.einsum("ijek,ijk->ije", u, et)
        up = -np.einsum("ijek,ijk->ije", u, np.broadcast_to(en, et.shape))
        w = np.hypot(ut, up)
        alpha = theta - np.arctan2(up, ut)
        cl, cd = polars.coefficients(alpha, rR)
        gcum_hist[n] = g0 + (gcum_hist[n - 1] if n > 0 else 0.0)
        self.gamma_prev = g0
        # section forces: Kutta-Joukowski lift rho G (Us x e_r) and drag along Us
        us = u - np.einsum("ijek,ijk->ije", u, er)[..., None] * er[:, :, None, :]
        lift = pb.rho * (g0[..., None]) * np.cross(us, er[:, :, None, :])
        drag = 0.5 * pb.rho * (w * chord * cd)[..., None] * us
        f_blade = (lift + drag) * pb.dr[:, None, :, None]  # on the blade [N]
        self.thrust_hist[n] = np.einsum("ijek,ik->i", f_blade, pb.axis)
        k = n % n_rev
        xcr = xc.reshape(nr, nb, ne, 3)
        rec = self.rec
        rec["pos"][k] = xcr
        rec["force"][k] = -f_blade
        rec["gamma"][k] = chi * g0
        rec["alpha"][k] = alpha
        rec["power"][k] = -np.einsum("ijek,ijek->i", f_blade, v_blade)
        rec["hub_force"][k] = f_blade.sum(axis=(1, 2))
        rec["hub_moment"][k] = np.cross(xcr - pb.hub[:, None, None, :], f_blade).sum(axis=(1, 2))
        # convect the wake (rows first..n; row n leaves the blade), prescribed velocity
        lo = int(first.min())
        t_mean = self.thrust_hist[max(0, n - n_rev + 1) : n + 1].mean(0)
        self.vi = vi = _glauert_vi(t_mean, pb.rho, pb.area, pb.v_par, pb.v_perp_down)
        wdev = _descent_velocity(
            pb, settings, vi, t_mean, self.dist_hist[lo : n + 1], (n - np.arange(lo, n + 1)) * pb.dt
        )
        vel = pb.v_air + (-wdev[..., None]) * pb.axis[None, :, None, None, :]
        nodes_hist[lo : n + 1] += vel * pb.dt
        self.dist_hist[lo : n + 1] += np.linalg.norm(vel, axis=-1) * pb.dt
        if np.isfinite(pb.x_cut):  # wake cut-off: drop whole rows behind x_cut
            for i in range(nr):  # loop over rotors; rows are dropped oldest first
                while first[i] < n and np.max(nodes_hist[first[i], i, :, :, 0]) < pb.x_cut:
                    first[i] += 1
        self.n = n + 1

    # -- output ----------------------------------------------------------------------------
    def result(self) -> InteractionResult:
        """The last simulated revolution (the run must have covered at least one)."""
        pb, n_rev = self.pb, self.n_rev
        if self.n < n_rev or self.n % n_rev:
            raise ValueError("result() needs whole revolutions")
        nr, nb, ne = pb.n_rotors, pb.n_b, pb.ne
        nsrc = nb * ne
        rec = self.rec
        rot_t = pb.rot.T
        return InteractionResult(
            time_s=(self.n - n_rev + np.arange(n_rev)) * pb.dt,
            positions_m=rec["pos"].transpose(1, 0, 2, 3, 4).reshape(nr, n_rev, nsrc, 3).copy(),
            force_on_fluid_n=rec["force"]
            .transpose(1, 0, 2, 3, 4)
            .reshape(nr, n_rev, nsrc, 3)
            .copy(),
            volume_m3=np.repeat(pb.volume[:, None, :], nb, axis=1).reshape(nr, nsrc),
            thrust_n=self.thrust_hist[self.n - n_rev : self.n].mean(0),
            torque_nm=rec["power"].mean(0) / pb.omega,
            power_w=rec["power"].mean(0),
            hub_force_n=rec["hub_force"].mean(0) @ rot_t.T,
            hub_moment_nm=rec["hub_moment"].mean(0) @ rot_t.T,
            thrust_history_n=self.thrust_hist[: self.n].copy(),
            gamma_m2_s=rec["gamma"].copy(),
            alpha_rad=rec["alpha"].copy(),
            iterations_max=self.it_max,
            unconverged_steps=self.n_unconv,
            wall_time_s=self.aero_time_s,
            step_deg=pb.step_deg,
            omega_rad_s=pb.omega,
            settings=self.settings,
            hubs_m=pb.hub.copy(),
            directions=pb.chi.astype(int),
            pitch_rad=self.pitch_rad,
            roll_rad=self.roll_rad,
            collectives_rad=pb.collective.copy(),
            meta={
                "wake_rows_final": (self.n - self.first).tolist(),
                "x_cut_m": float(pb.x_cut),
                "core_radius_m": pb.core0.tolist(),
                "near_core_radius_m": pb.core_near.tolist(),
                "induced_velocity_m_s": self.vi.tolist(),
                "steps": int(self.n),
                "wake_coarsening": int(self.coarsen),
            },
        )


def simulate(
    vehicle: Vehicle,
    flight: FlightCondition,
    pitch_rad: float = 0.0,
    roll_rad: float = 0.0,
    settings: InteractionSettings | None = None,
    polars: BladePolars | None = None,
    log=None,
) -> InteractionResult:
    """Run the time-marching lifting-line / vortex-lattice simulation of the whole vehicle for
    ``settings.n_revolutions`` revolutions and return the last one.

    Parameters
    ----------
    vehicle : the vehicle with its collectives and initial azimuths (phases) set; every rotor
        must turn at the same Omega and have the same blade count.
    flight : flight condition (airspeed along +x of the local horizontal frame, climb rate,
        atmosphere).
    pitch_rad, roll_rad : vehicle attitude [rad] (pitch positive nose-up).
    settings : :class:`InteractionSettings` (defaults: the paper's).
    polars : section polars (default: the engine's built-in parametric polar).
    log : file-like for progress lines (default stderr when ``settings.progress``).
    """
    settings = settings or InteractionSettings()
    sim = Simulation(vehicle, flight, pitch_rad, roll_rad, settings, polars, log)
    return sim.advance(settings.n_revolutions).result()
