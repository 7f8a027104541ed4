"""Phases optimised against the full-interaction model, with the fast path as low fidelity.

* High fidelity: the sector mean of the SPL (paper eq. 12) of the full-interaction model
  (``engine.interaction.verify.verify``: blade-element trim, time-marching lifting line with
  the phases set, Broyden trim with interaction, acoustics of the last revolution) at given
  simulation settings, with the acoustics computed only at the target sector's observers.
  The q evaluations of a batch are tasks of a ``studies.executor`` executor (a local
  process pool or a Dask cluster), so they run in parallel wherever the job's other parallel
  parts run.
* Low fidelity, ``low_fidelity="frozen"`` (default): the *frozen-interaction* superposition.
  Each rotor's full-model spectra (interaction harmonics included) from the best simulation
  so far are shifted to the new phases with the exact phase identity (``RotorSpectra``:
  harmonic n times exp(i n Delta Psi)). It is exact at the simulated phases and an
  approximation elsewhere, because the interaction loads depend on the relative phases.
  Before the first simulation, and with ``low_fidelity="fast"`` throughout, it is the
  isolated-rotor fast path of the case's field.
* :func:`optimize_sector_full` runs ``optimizer.minimize(method="mfsbo")`` on it and returns
  a result row; :func:`verify_row` adds the full model's figures to a row optimised on the
  fast path, for a side-by-side comparison.

Row fields that say where the numbers come from: ``model`` (the standard keys
``unsynchronized_mean_db``, ``optimized_mean_db``, ``reduction_db``: the case's model,
fast path or analytic), ``fidelity`` (the model the phases were optimised on),
``verified_model`` (``verified_*``: always ``full_interaction``).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from engine.acoustics.frozen import frozen_spectra
from engine.acoustics.metrics import mean_db, spl_db
from optimizer import minimize

from .executor import Executor, make_executor, raise_if_cancelled
from .sector import FloatArray, Row, SectorLike, SectorProblem, as_sector, model_history

if TYPE_CHECKING:
    from engine.case import Case, CaseField
    from engine.flight import FlightCondition
    from engine.interaction.settings import InteractionSettings

LOW_FIDELITIES = ("frozen", "fast")


@dataclass(frozen=True)
class SimulationSettings:
    """Full-interaction simulation settings; None takes the paper's (12 revolutions, 6 deg in
    hover / 2 deg in forward flight). ``trim_iterations`` = 0 keeps the blade-element trim."""

    revolutions: int | None = None
    time_step_deg: float | None = None
    trim_iterations: int = 4

    def __post_init__(self) -> None:
        if self.revolutions is not None and self.revolutions < 1:
            raise ValueError("revolutions must be >= 1")
        if self.trim_iterations < 0:
            raise ValueError("trim_iterations must be >= 0")
        self.interaction_settings()  # validates the time step

    def interaction_settings(self) -> InteractionSettings:
        from engine.interaction.settings import InteractionSettings

        kw: dict[str, Any] = {"time_step_deg": self.time_step_deg}
        if self.revolutions is not None:
            kw["n_revolutions"] = int(self.revolutions)
        return InteractionSettings(**kw)

    def to_dict(self, flight: FlightCondition | None = None) -> dict[str, Any]:
        """The settings as run (the time step resolved for ``flight`` when given)."""
        s = self.interaction_settings()
        step = s.step_deg(flight) if flight is not None else s.time_step_deg
        return {
            "revolutions": int(s.n_revolutions),
            "time_step_deg": None if step is None else float(step),
            "trim_iterations": int(self.trim_iterations),
        }


def full_sector_evaluation(
    case: Case,
    sector: SectorLike,
    phases_rad: ArrayLike,
    simulation: SimulationSettings,
    on_progress: Callable[[float, str], object] | None = None,
) -> dict[str, Any]:
    """One full-interaction simulation of ``case`` with the phase vector ``phases_rad`` (one per
    rotor), acoustics at the sector's observers only. Cancellation: ``on_progress`` raising,
    or the executor running this as a task (``studies.executor.raise_if_cancelled``).

    Returns ``phases_rad``, ``synchronized_mean_db`` and ``unsynchronized_mean_db`` over the
    sector (eq. 12), the per-rotor ``spectra`` (``RotorSpectra`` at the sector's observers,
    phases as simulated), ``trim_converged`` and ``wall_time_s``.
    """
    from engine.interaction.verify import verify

    t0 = time.perf_counter()
    sector = as_sector(sector)
    pts = case.plane.points_m
    obs = pts[sector.mask(pts)]
    k = int(simulation.trim_iterations)
    out = verify(
        case,
        np.asarray(phases_rad, dtype=float),
        settings=simulation.interaction_settings(),
        trim_interaction=k > 0,
        trim_iterations=max(k, 1),
        observers_m=obs,
        include_spectra=True,
        on_progress=on_progress or (lambda _f, _m: raise_if_cancelled()),
    )
    spl = out["spl_db"]  # every observer is in the sector: the sector means are plain means
    return {
        "phases_rad": np.asarray(phases_rad, dtype=float),
        "synchronized_mean_db": float(mean_db(spl["full_synchronized"])),
        "unsynchronized_mean_db": float(mean_db(spl["full_unsynchronized"])),
        "fast_synchronized_mean_db": float(mean_db(spl["fast_synchronized"])),
        "spectra": out["spectra"],
        "trim_converged": bool(out["trim"]["converged"]),
        "wall_time_s": time.perf_counter() - t0,
    }


def frozen_objective(
    evaluation: dict[str, Any], n_blades: int
) -> Callable[[ArrayLike], FloatArray | np.float64]:
    """The frozen-interaction sector mean [dB] for phase vectors (k, n_rotors) [rad]: the
    simulation's spectra frozen (``engine.acoustics.frozen``, the model ``"frozen"`` is made
    of): each rotor shifted by its phase change, wrapped into one blade passage. Exact at the
    simulated phases."""
    frozen = frozen_spectra(evaluation["spectra"], evaluation["phases_rad"])
    if frozen.n_blades != n_blades:
        raise ValueError(f"the simulation has {frozen.n_blades} blades per rotor, not {n_blades}")

    def objective(phases_rad: ArrayLike) -> FloatArray | np.float64:
        return mean_db(spl_db(frozen.mean_square_pa2(phases_rad)), axis=-1)

    return objective


def _evaluate_task(
    phases_rad: FloatArray, case: Case, sector: SectorLike, simulation: SimulationSettings
) -> dict[str, Any]:
    """One full evaluation as an executor task (the phase vector is the item)."""
    return full_sector_evaluation(case, sector, phases_rad, simulation)


def default_workers(batch_size: int) -> int:
    return max(1, min(int(batch_size), os.cpu_count() or 1))


def _fmt_eta(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


def optimize_sector_full(
    field: CaseField,
    sector: SectorLike,
    full_budget: int = 16,
    batch_size: int = 2,
    seed: int = 0,
    simulation: SimulationSettings | None = None,
    low_fidelity: str = "frozen",
    workers: int | None = None,
    progress: Callable[[float, str], object] | None = None,
    options: dict[str, Any] | None = None,
    include_history: bool = True,
    executor: Executor | None = None,
) -> Row:
    """Optimise the phases for one sector on the full-interaction model (``mfsbo``).

    Parameters
    ----------
    field : engine.case.CaseField
        The case's fast-path (or analytic) field: the low fidelity and the standard row keys.
    sector : engine.observers.Sector or (az_min_deg, az_max_deg)
    full_budget : int
        Full-interaction simulations allowed.
    batch_size : int
        Simulations chosen per iteration and run in parallel.
    seed : int
    simulation : SimulationSettings
        Revolutions, time step and trim iterations of every simulation.
    low_fidelity : {"frozen", "fast"}
        The low-fidelity model (module docstring).
    workers : int, optional
        Without ``executor``: local worker processes (default: ``min(batch_size,
        cpu_count)``; 1 runs in this process).
    executor : studies.executor.Executor, optional
        Where a batch's simulations run (a local pool or a Dask cluster; its ``check`` raising
        cancels them). Default: a local pool of ``workers`` processes for this run.
    progress : callable, optional
        ``progress(fraction, message)`` after every batch: full evaluations done, best value,
        the measured time per evaluation and the ETA. An exception raised there stops the run.
    options : dict, optional
        ``optimizer.mfsbo`` options.

    Returns
    -------
    dict
        The row of :meth:`studies.sector.SectorProblem.row` for the best simulated phases (the
        case model's figures), plus ``verified_unsynchronized_mean_db``,
        ``verified_optimized_mean_db``, ``verified_reduction_db`` (that simulation),
        ``full_evaluations``, ``fidelity`` ("full_interaction"), ``model``,
        ``verified_model``, ``low_fidelity``, ``simulation``, the run's fields and its history
        (each entry with the simulation's figures).
    """
    if low_fidelity not in LOW_FIDELITIES:
        raise ValueError(f"low_fidelity must be one of {', '.join(LOW_FIDELITIES)}")
    simulation = simulation or SimulationSettings()
    problem = SectorProblem(field, sector)
    case = field.case
    own = executor is None
    if executor is None:
        n = default_workers(batch_size) if workers is None else max(1, int(workers))
        executor = make_executor(n)
    evaluations: list[dict[str, Any]] = []
    t_start = time.perf_counter()

    def report(fraction: float, message: str) -> None:
        if progress is not None:
            progress(fraction, message)

    scattered_case = executor.scatter(case)
    try:

        def high(X: FloatArray) -> FloatArray:
            phases = problem.phases_rad(np.atleast_2d(X))
            done = len(evaluations)
            report(
                done / full_budget,
                f"full-interaction evaluation {done + 1}"
                + (f"-{done + len(phases)}" if len(phases) > 1 else "")
                + f" of {full_budget} running",
            )
            results = executor.map(
                _evaluate_task,
                list(phases),
                case=scattered_case,
                sector=problem.sector,
                simulation=simulation,
            )
            evaluations.extend(results)
            n = len(evaluations)
            elapsed = time.perf_counter() - t_start
            per_batch = elapsed / math.ceil(n / batch_size)
            eta = per_batch * math.ceil(max(full_budget - n, 0) / batch_size)
            best = min(e["synchronized_mean_db"] for e in evaluations)
            report(
                n / full_budget,
                f"{n}/{full_budget} full evaluations, best {best:.2f} dB, "
                f"{elapsed / n:.0f} s per evaluation, ETA {_fmt_eta(eta)}",
            )
            return np.array([r["synchronized_mean_db"] for r in results])

        def low(X: FloatArray) -> FloatArray | np.float64:
            if low_fidelity == "frozen" and evaluations:
                best = min(evaluations, key=lambda e: e["synchronized_mean_db"])
                return frozen_objective(best, problem.n_blades)(problem.phases_rad(X))
            return problem.objective_batch(X)

        res = minimize(
            fun_batch=high,
            n_vars=problem.n_vars,
            period_deg=problem.period_deg,
            method="mfsbo",
            budget=full_budget,
            seed=seed,
            batch_size=batch_size,
            low_fidelity=low,
            options=options,
        )
    finally:
        if own:
            executor.close()
    if not evaluations:
        raise ValueError(f"optimisation produced no result: {res.message}")
    best = min(evaluations, key=lambda e: e["synchronized_mean_db"])
    x_best = np.degrees(best["phases_rad"][1:])
    row = problem.row(x_best)
    row.update(_verified_fields(best))
    row.update(
        {
            "fidelity": "full_interaction",
            "model": case.model,
            "low_fidelity": low_fidelity,
            "full_evaluations": len(evaluations),
            "simulation": simulation.to_dict(case.flight),
            "method": "mfsbo",
            "seed": int(seed),
            "budget": int(full_budget),
            "batch_size": int(batch_size),
            "nfev": int(res.nfev),
            "success": bool(res.success),
            "status": res.status,
            "message": res.message,
            "full_wall_time_s": [float(e["wall_time_s"]) for e in evaluations],
            "elapsed_s": time.perf_counter() - t_start,
        }
    )
    if include_history:
        hist = model_history(res.history.to_dict(), "full_interaction")
        hist["full_unsynchronized_mean_db"] = [e["unsynchronized_mean_db"] for e in evaluations]
        hist["trim_converged"] = [e["trim_converged"] for e in evaluations]
        row["history"] = hist
    return row


def _verified_fields(evaluation: dict[str, Any]) -> dict[str, Any]:
    v_opt = float(evaluation["synchronized_mean_db"])
    v_uns = float(evaluation["unsynchronized_mean_db"])
    return {
        "verified_model": "full_interaction",
        "verified_unsynchronized_mean_db": v_uns,
        "verified_optimized_mean_db": v_opt,
        "verified_reduction_db": v_uns - v_opt,
        "verified_trim_converged": bool(evaluation["trim_converged"]),
    }


def verify_row(
    field: CaseField,
    sector: SectorLike,
    row: Row,
    simulation: SimulationSettings | None = None,
    executor: Executor | None = None,
) -> Row:
    """A row optimised on the case's own model for ``sector``, with the full model's figures
    for its phases beside them (``verified_*``, one simulation, a task of ``executor``;
    default: this process)."""
    simulation = simulation or SimulationSettings()
    ex = executor or make_executor(1)
    try:
        (ev,) = ex.map(
            _evaluate_task,
            [np.radians(row["phases_deg"])],
            case=field.case,
            sector=as_sector(sector),
            simulation=simulation,
        )
    finally:
        if executor is None:
            ex.close()
    out = dict(row)
    out.update(_verified_fields(ev))
    out.update(
        {
            "fidelity": row.get("fidelity", field.case.model),
            "model": field.case.model,
            "full_evaluations": 1,
            "simulation": simulation.to_dict(field.case.flight),
        }
    )
    return out


def sweep_full(
    field: CaseField, sectors: Sequence[SectorLike] | None = None, **kwargs: Any
) -> dict[str, Any]:
    """:func:`optimize_sector_full` for every sector (default: the case's sector set)."""
    sectors = list(field.sectors if sectors is None else sectors)
    rows = [optimize_sector_full(field, s, **kwargs) for s in sectors]
    return {
        "rows": rows,
        "mean_verified_reduction_db": float(np.mean([r["verified_reduction_db"] for r in rows])),
    }
