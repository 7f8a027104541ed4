"""Trim with interaction: the vehicle's residuals from a simulation's last revolution and a
Broyden iteration on the eq. 4 unknowns, seeded with the blade-element Jacobian."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..aero.trim import TrimSettings, body_to_horizontal, mapping_columns, vehicle_residuals
from ..constants import G_M_S2
from ..flight import FlightCondition
from ..geometry import Vehicle
from ..typing import ArrayLike, FloatArray
from .settings import ProgressCallback
from .simulation import InteractionResult, Simulation

RESIDUAL_KEYS = ("fx_n", "fy_n", "fz_n", "mx_nm", "my_nm", "mz_nm")


def interaction_residuals(
    vehicle: Vehicle, flight: FlightCondition, result: InteractionResult
) -> FloatArray:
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
    out: FloatArray = np.concatenate([force_h, c_bh @ moment_b])
    return out


class Controls:
    """The trim unknowns x mapped to collectives and attitude exactly as the blade-element trim
    does (eq. 4 mapping matrix): coll = m x1 + x2 (+ l x4 + chi x5), pitch = -x3 (roll = x6)."""

    def __init__(self, vehicle: Vehicle, dof: int):
        self.cols = mapping_columns(vehicle)
        self.dof = dof
        self.idx = [0, 2, 4] if dof == 3 else [0, 1, 2, 3, 4, 5]

    def __call__(self, x: FloatArray) -> tuple[FloatArray, float, float]:
        coll = self.cols["pitch"] * x[0] + x[1]
        if self.dof == 3:
            return coll, -x[2], 0.0
        return coll + self.cols["roll"] * x[3] + self.cols["yaw"] * x[4], -x[2], x[5]

    def from_state(
        self, collectives_rad: FloatArray, pitch_rad: float, roll_rad: float
    ) -> FloatArray:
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


def blade_element_jacobian(
    vehicle: Vehicle, flight: FlightCondition, ctl: Controls, x: FloatArray, settings: TrimSettings
) -> FloatArray:
    """Finite-difference Jacobian d residual / d x of the blade-element model (the seed of the
    Broyden update)."""

    def res(xx: FloatArray) -> FloatArray:
        coll, pitch, roll = ctl(xx)
        return vehicle_residuals(vehicle, flight, coll, pitch, roll, None, settings)[0]

    r0 = res(x)
    jac = np.empty((len(ctl.idx), ctl.dof))
    for j in range(ctl.dof):
        xp = x.copy()
        xp[j] += settings.fd_step_rad
        jac[:, j] = (res(xp)[ctl.idx] - r0[ctl.idx]) / settings.fd_step_rad
    return jac


class BroydenTrim:
    """Broyden's method on the interaction model, one revolution per evaluation.

    :meth:`step` sets the next controls on the simulation; after the caller has marched it,
    :meth:`update` takes the new residuals over the last revolution and updates the Jacobian by
    Broyden's rank-one formula; :meth:`refresh` takes them without a step (the wake developing
    under fixed controls).
    """

    def __init__(
        self,
        sim: Simulation,
        vehicle: Vehicle,
        flight: FlightCondition,
        x0: ArrayLike,
        ctl: Controls,
        jac0: ArrayLike,
        tol_f_n: float,
        tol_m_nm: float,
    ):
        self.vehicle, self.flight, self.ctl = vehicle, flight, ctl
        self.x: FloatArray = np.asarray(x0, dtype=float).copy()
        self.idx = ctl.idx
        self.scale = np.array([tol_f_n] * 3 + [tol_m_nm] * 3)
        self.res = interaction_residuals(vehicle, flight, sim.result())
        self.jac: FloatArray = np.array(jac0, dtype=float)
        self.history = [self.max_ratio]
        self.iterations = 0
        self._dx: FloatArray | None = None

    @property
    def max_ratio(self) -> float:
        """Largest residual over its tolerance."""
        return float(np.max(np.abs(self.res[self.idx]) / self.scale[self.idx]))

    @property
    def converged(self) -> bool:
        return bool(np.all(np.abs(self.res[self.idx]) <= self.scale[self.idx]))

    def step(self, sim: Simulation) -> None:
        """Set the controls of the next Broyden iterate (steps limited to 4 deg)."""
        idx = self.idx
        dx = np.linalg.solve(self.jac / self.scale[idx, None], -self.res[idx] / self.scale[idx])
        big = np.max(np.abs(dx))
        if big > np.radians(4.0):
            dx *= np.radians(4.0) / big
        coll, pitch, roll = self.ctl(self.x + dx)
        sim.set_controls(coll, pitch, roll)
        self._dx = dx
        self.iterations += 1

    def update(self, sim: Simulation) -> None:
        """Residuals of the revolution marched after :meth:`step`; Broyden update."""
        assert self._dx is not None, "update() follows step()"
        dx, idx = self._dx, self.idx
        new = interaction_residuals(self.vehicle, self.flight, sim.result())
        dy = new[idx] - self.res[idx]
        self.jac = self.jac + np.outer(dy - self.jac @ dx, dx) / max(float(dx @ dx), 1e-300)
        self.x, self.res = self.x + dx, new
        self._dx = None
        self.history.append(self.max_ratio)

    def refresh(self, sim: Simulation) -> None:
        """Residuals of the last revolution at unchanged controls."""
        self.res = interaction_residuals(self.vehicle, self.flight, sim.result())

    def summary(self) -> dict[str, Any]:
        return {
            "x": self.x,
            "residuals": self.res,
            "history": self.history,
            "iterations": self.iterations,
            "converged": self.converged,
        }


def trim_with_interaction(
    sim: Simulation,
    tr: BroydenTrim,
    max_iterations: int = 4,
    revolutions_per_iteration: int = 1,
    on_progress: ProgressCallback | None = None,
) -> dict[str, Any]:
    """Broyden trim ``tr`` (seeded with the blade-element Jacobian) on the interaction model.

    The simulation must already hold a developed wake at the trim's starting controls; every
    iteration changes the controls, marches ``revolutions_per_iteration`` revolutions from
    the developed wake and evaluates the residuals over the last one (paper 2.1.1: restart from
    the developed wake, one revolution per evaluation). Returns the final x, residuals, history
    and converged flag; the simulation is left at the final controls with the final revolution
    recorded. ``on_progress(fraction of max_iterations, message)`` after every iteration.
    """
    while not tr.converged and tr.iterations < max_iterations:
        tr.step(sim)
        sim.advance(revolutions_per_iteration)
        tr.update(sim)
        if on_progress is not None:
            on_progress(
                tr.iterations / max_iterations,
                f"interaction trim: iteration {tr.iterations}, max residual / tolerance "
                f"{tr.history[-1]:.3g}",
            )
    return tr.summary()
