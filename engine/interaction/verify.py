"""Full-interaction verification of a phase vector: trim with interaction, the
time-marching simulation with the phases set, acoustics from its loads, and the fast-path
prediction for the same phase vector beside it.

``verify(case, phase_vector_rad)`` returns a dict: the full-model and fast-path SPL at the
case's observers (``spl_db``), ``rotors``, ``trim`` and ``meta``. Comparing them sector by
sector is the application's job (``studies.verification``).
"""

from __future__ import annotations

import time

import numpy as np

from .. import __version__
from ..acoustics.metrics import spl_db
from ..aero.trim import TrimSettings, body_to_horizontal, mapping_columns, vehicle_residuals
from ..constants import G_M_S2
from ..fastpath import FastPathSettings, fast_path
from ..geometry import Vehicle
from .acoustics import (
    interaction_spectra,
    synchronized_spl_db,
    unsynchronized_spl_db,
)
from .settings import InteractionSettings, ProgressCallback
from .simulation import InteractionResult, Simulation

RESIDUAL_KEYS = ("fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm")


def interaction_residuals(vehicle: Vehicle, flight, result: InteractionResult) -> np.ndarray:
    """[Fx, Fy, Fz, Mx, My, Mz] of the vehicle in the local horizontal frame about the CG
    [N, N m], with the rotor forces and hub moments of the interaction simulation's last
    revolution and the same airframe model (weight, fuselage drag at its centre of pressure,
    boom drag at the rotor-plane centre) as the blade-element trim (:mod:`engine.aero.trim`).
    """
    atm = flight.atmosphere
    c_bh = body_to_horizontal(result.pitch_rad, result.roll_rad)
    force_b = result.hub_force_n.sum(0)
    moment_b = np.cross(vehicle.hubs_m - vehicle.cg_m, result.hub_force_n).sum(
        0
    ) + result.hub_moment_nm.sum(0)
    u_air_h = -flight.velocity_m_s
    q_vec = 0.5 * atm.density_kg_m3 * np.linalg.norm(u_air_h) * u_air_h
    d_fus_b = c_bh.T @ (vehicle.fuselage_drag_area_m2 * q_vec)
    d_boom_b = c_bh.T @ (vehicle.boom_drag_area_m2 * q_vec)
    force_b = force_b + d_fus_b + d_boom_b
    moment_b = (
        moment_b
        + np.cross(vehicle.fuselage_cp_m - vehicle.cg_m, d_fus_b)
        + np.cross(-vehicle.cg_m, d_boom_b)
    )
    force_h = c_bh @ force_b + np.array([0.0, 0.0, -vehicle.mass_kg * G_M_S2])
    return np.concatenate([force_h, c_bh @ moment_b])


class _Controls:
    """The trim unknowns x mapped to collectives and attitude exactly as the blade-element trim
    does (eq. 4 mapping matrix): coll = m x1 + x2 (+ l x4 + chi x5), pitch = -x3 (roll = x6)."""

    def __init__(self, vehicle: Vehicle, dof: int):
        self.cols = mapping_columns(vehicle)
        self.dof = dof
        self.idx = [0, 2, 4] if dof == 3 else [0, 1, 2, 3, 4, 5]

    def __call__(self, x):
        coll = self.cols["pitch"] * x[0] + x[1]
        if self.dof == 3:
            return coll, -x[2], 0.0
        return coll + self.cols["roll"] * x[3] + self.cols["yaw"] * x[4], -x[2], x[5]

    def from_state(self, collectives_rad, pitch_rad, roll_rad):
        """Least-squares x for given controls (exact for states produced by the mapping)."""
        n = len(collectives_rad)
        cols = [self.cols["pitch"], np.ones(n)]
        if self.dof == 6:
            cols += [self.cols["roll"], self.cols["yaw"]]
        a = np.stack(cols, 1)
        sol, *_ = np.linalg.lstsq(a, np.asarray(collectives_rad, dtype=float), rcond=None)
        x = np.zeros(self.dof)
        x[0], x[1] = sol[0], sol[1]
        x[2] = -pitch_rad
        if self.dof == 6:
            x[3], x[4], x[5] = sol[2], sol[3], roll_rad
        return x


def _blade_element_jacobian(vehicle, flight, ctl: _Controls, x, settings: TrimSettings):
    """Finite-difference Jacobian d residual / d x of the blade-element model (the seed of the
    Broyden update)."""

    def res(xx):
        coll, pitch, roll = ctl(xx)
        return vehicle_residuals(vehicle, flight, coll, pitch, roll, None, settings)[0]

    r0 = res(x)
    jac = np.empty((len(ctl.idx), ctl.dof))
    for j in range(ctl.dof):
        xp = x.copy()
        xp[j] += settings.fd_step_rad
        jac[:, j] = (res(xp)[ctl.idx] - r0[ctl.idx]) / settings.fd_step_rad
    return jac


def trim_with_interaction(
    sim: Simulation,
    vehicle: Vehicle,
    flight,
    x0,
    ctl: _Controls,
    jac0,
    tol_f_n: float,
    tol_m_nm: float,
    max_iterations: int = 4,
    revolutions_per_iteration: int = 1,
    on_progress: ProgressCallback | None = None,
) -> dict:
    """Broyden trim on the interaction model, seeded with the blade-element Jacobian.

    The simulation must already hold a developed wake at the controls ``ctl(x0)``; every
    iteration changes the controls, marches ``revolutions_per_iteration`` revolutions from
    the developed wake and evaluates the residuals over the last one (paper 2.1.1: restart from
    the developed wake, one revolution per evaluation). The Jacobian is updated by Broyden's
    rank-one formula. Returns the final x, residuals, history and converged flag; the
    simulation is left at the final controls with the final revolution recorded.
    ``on_progress(fraction of max_iterations, message)`` after every iteration.
    """
    x = np.asarray(x0, dtype=float).copy()
    idx = ctl.idx
    scale = np.array([tol_f_n] * 3 + [tol_m_nm] * 3)
    res = interaction_residuals(vehicle, flight, sim.result())
    jac = np.array(jac0, dtype=float)
    history = [float(np.max(np.abs(res[idx]) / scale[idx]))]
    it = 0
    while np.any(np.abs(res[idx]) > scale[idx]) and it < max_iterations:
        it += 1
        dx = np.linalg.solve(jac / scale[idx, None], -res[idx] / scale[idx])
        big = np.max(np.abs(dx))
        if big > np.radians(4.0):
            dx *= np.radians(4.0) / big
        coll, pitch, roll = ctl(x + dx)
        sim.set_controls(coll, pitch, roll)
        sim.advance(revolutions_per_iteration)
        new = interaction_residuals(vehicle, flight, sim.result())
        dy = new[idx] - res[idx]
        jac = jac + np.outer(dy - jac @ dx, dx) / max(float(dx @ dx), 1e-300)
        x, res = x + dx, new
        history.append(float(np.max(np.abs(res[idx]) / scale[idx])))
        if on_progress is not None:
            on_progress(
                it / max_iterations,
                f"interaction trim: iteration {it}, max residual / tolerance {history[-1]:.3g}",
            )
    converged = bool(np.all(np.abs(res[idx]) <= scale[idx]))
    return {"x": x, "residuals": res, "history": history, "iterations": it, "converged": converged}


def verify(
    case,
    phase_vector_rad,
    settings: InteractionSettings | None = None,
    trim_interaction: bool = True,
    trim_iterations: int = 4,
    trim_settings: TrimSettings | None = None,
    on_progress: ProgressCallback | None = None,
    observers_m=None,
    include_spectra: bool = False,
) -> dict:
    """Verify a phase vector with the full-interaction model .

    Parameters
    ----------
    case : :class:`engine.case.Case` (vehicle, flight, ground plane, n_harmonics).
    phase_vector_rad : (n_rotors,) phase vector Delta Psi [rad] (rotor 1 the reference).
    settings : :class:`InteractionSettings` (defaults: the paper's 12 revolutions and time step).
    trim_interaction : correct the blade-element trim with the interaction model (Broyden).
    trim_iterations : cap of the Broyden iterations (one revolution each).
    trim_settings : settings of the blade-element trim (its tolerances).
    on_progress : ``on_progress(fraction, message)`` after the blade-element trim, every
        simulated revolution and every trim iteration; an exception it raises stops the run
        (cancellation).
    observers_m : (n_obs, 3) observers for the acoustics instead of ``case.plane.points_m``
        (e.g. only a target sector's: the acoustics cost is proportional to their number).
    include_spectra : add ``spectra``, the full model's per-rotor
        :class:`~engine.acoustics.superposition.RotorSpectra` at the observers, with the
        phases as simulated (the synchronised field is ``spectra.mean_square_pa2(zeros)``).

    Returns a dict with ``spl_db`` (``full_synchronized``, ``full_unsynchronized``,
    ``fast_synchronized``, ``fast_unsynchronized``: (n_obs,) arrays of the tonal SPL [dB] at
    ``case.plane.points_m``; the sector comparison is ``studies.verification``'s), ``hubs_m``
    (the hubs in the acoustic frame), ``phases_deg``, ``rotors`` (thrust_n, power_w, fast_thrust_n,
    fast_power_w), ``trim`` (converged, residuals, iterations, history, blade-element trim) and
    ``meta`` (settings, wall times, engine version).
    """
    t0 = time.perf_counter()
    vehicle = case.vehicle
    flight = case.flight
    phases = np.asarray(phase_vector_rad, dtype=float)
    if phases.shape != (vehicle.n_rotors,) or not np.all(np.isfinite(phases)):
        raise ValueError(f"phase vector must have {vehicle.n_rotors} finite entries")
    settings = settings or InteractionSettings()
    ts = trim_settings or TrimSettings()
    dof = ts.dof if ts.dof is not None else (6 if flight.mode == "hover" else 3)
    # 1. blade-element trim and the fast path beside it (engine.fastpath, cached)
    obs = case.plane.points_m if observers_m is None else np.atleast_2d(observers_m)
    n_h = int(case.n_harmonics)
    harmonics_fast = np.arange(1, n_h + 1)
    harmonics_fast = harmonics_fast[harmonics_fast % vehicle.n_blades == 0]
    fast_result = fast_path(
        vehicle, flight, obs, harmonics_fast, settings=FastPathSettings(trim=ts)
    )
    be = fast_result.trim
    # progress: 5 % for the blade-element trim, 85 % for the simulated revolutions (the
    # development and one per trim iteration), the rest for the acoustics
    n_planned = settings.n_revolutions + (trim_iterations if trim_interaction else 0)

    def report(message: str) -> None:
        if on_progress is not None:
            done = min(1.0, sim.n / (sim.n_rev * n_planned))
            on_progress(0.05 + 0.85 * done, message)

    if on_progress is not None:
        on_progress(
            0.05,
            f"verify: blade-element trim {be.status}, collectives "
            f"{np.round(np.degrees(be.collectives_rad), 2).tolist()} deg, pitch "
            f"{np.degrees(be.pitch_rad):.2f} deg",
        )
    t_trim = time.perf_counter() - t0
    # 2. interaction simulation with the phases set, from the blade-element trim
    sim_vehicle = be.vehicle.with_phases(phases)
    sim = Simulation(
        sim_vehicle,
        flight,
        be.pitch_rad,
        be.roll_rad,
        settings,
        on_progress=None if on_progress is None else lambda _f, m: report(m),
    )
    sim.advance(settings.n_revolutions)
    weight = vehicle.mass_kg * G_M_S2
    radius = max(r.radius_m for r in vehicle.rotors)
    tol_f, tol_m = ts.force_tolerance * weight, ts.moment_tolerance * weight * radius
    ctl = _Controls(vehicle, dof)
    x0 = ctl.from_state(be.collectives_rad, be.pitch_rad, be.roll_rad)
    if trim_interaction:
        jac0 = _blade_element_jacobian(be.vehicle, flight, ctl, x0, ts)
        tr = trim_with_interaction(
            sim,
            vehicle,
            flight,
            x0,
            ctl,
            jac0,
            tol_f,
            tol_m,
            trim_iterations,
            1,
            None if on_progress is None else lambda _f, m: report(m),
        )
    else:
        res = interaction_residuals(vehicle, flight, sim.result())
        scale = np.array([tol_f] * 3 + [tol_m] * 3)
        tr = {
            "x": x0,
            "residuals": res,
            "history": [],
            "iterations": 0,
            "converged": bool(np.all(np.abs(res[ctl.idx]) <= scale[ctl.idx])),
        }
    result = sim.result()
    t_aero = sim.aero_time_s
    # 3. acoustics from the interaction loads; fast path beside it
    if on_progress is not None:
        on_progress(0.9, f"verify: acoustics at {obs.shape[0]} observers")
    t1 = time.perf_counter()
    full = interaction_spectra(
        result, result.hubs_m, result.directions, obs, flight, n_h, vehicle.n_blades
    )
    full_sync = synchronized_spl_db(full)
    full_unsync = unsynchronized_spl_db(full)
    fast = fast_result.spectra
    fast_sync = spl_db(fast.mean_square_pa2(phases))
    fast_unsync = spl_db(fast.unsynchronized_mean_square_pa2())
    t_ac = time.perf_counter() - t1

    rotors = [
        {
            "thrust_n": float(result.thrust_n[i]),
            "power_w": float(result.power_w[i]),
            "torque_nm": float(result.torque_nm[i]),
            "collective_deg": float(np.degrees(result.collectives_rad[i])),
            "fast_thrust_n": float(be.rotors[i].thrust_n),
            "fast_power_w": float(be.rotors[i].power_w),
            "fast_collective_deg": float(np.degrees(be.collectives_rad[i])),
        }
        for i in range(vehicle.n_rotors)
    ]
    res = tr["residuals"]
    wall = time.perf_counter() - t0
    extra = {"spectra": full} if include_spectra else {}
    return {
        **extra,
        "spl_db": {
            "full_synchronized": full_sync,
            "full_unsynchronized": full_unsync,
            "fast_synchronized": fast_sync,
            "fast_unsynchronized": fast_unsync,
        },
        "hubs_m": result.hubs_m.tolist(),
        "phases_deg": np.degrees(phases).tolist(),
        "rotors": rotors,
        "trim": {
            "converged": bool(tr["converged"]),
            "residuals": {k: float(v) for k, v in zip(RESIDUAL_KEYS, res, strict=False)},
            "tolerance_force_n": float(tol_f),
            "tolerance_moment_nm": float(tol_m),
            "iterations": int(tr["iterations"]),
            "history_max_residual_over_tolerance": tr["history"],
            "with_interaction": bool(trim_interaction),
            "pitch_attitude_deg": float(np.degrees(result.pitch_rad)),
            "roll_attitude_deg": float(np.degrees(result.roll_rad)),
            "collectives_deg": np.degrees(result.collectives_rad).tolist(),
            "blade_element": {
                "status": be.status,
                "converged": bool(be.converged),
                "pitch_attitude_deg": float(np.degrees(be.pitch_rad)),
                "collectives_deg": np.degrees(be.collectives_rad).tolist(),
                "residuals": dict(be.residuals),
            },
        },
        "meta": {
            "engine_version": __version__,
            "wall_time_s": wall,
            "aero_time_s": t_aero,
            "acoustics_time_s": t_ac,
            "trim_time_s": t_trim,
            "settings": {
                "n_elements": settings.n_elements,
                "time_step_deg": result.step_deg,
                "n_revolutions": settings.n_revolutions,
                "trim_revolutions": int(tr["iterations"]),
                "core_radius_over_c75": settings.core_radius_over_c75,
                "near_core_radius_over_c75": settings.near_core_radius_over_c75,
                "wake_cutoff_diameters": (
                    None if flight.airspeed_m_s == 0 else settings.wake_cutoff_diameters
                ),
                "wake_coarsening": result.meta["wake_coarsening"],
                "tolerance": settings.tolerance,
                "n_harmonics": n_h,
                "harmonics_full": "all 1..n_harmonics",
                "harmonics_fast": "multiples of B",
                "wake_convection": "prescribed momentum (rotor-averaged)",
            },
            "circulation_iterations_max": int(result.iterations_max),
            "circulation_unconverged_steps": int(result.unconverged_steps),
            "n_observers": int(obs.shape[0]),
        },
    }
