"""The frozen-interaction model as a product model (``model="frozen"``).

* :func:`frozen_case_field`: the frozen field of a case, from one full-interaction simulation
  at the given phases (default: the reference, every phase 0, whose unsynchronised map is the
  unsynchronised reference), run as a ``studies.executor`` task (a local pool or Dask) and
  cached by its ``field_hash`` (``engine.interaction.frozen.frozen_hash``). Footprints,
  sector problems and sweeps then run on it as on the fast path's field; every result records
  ``frozen_from`` and ``frozen_phase_distance_deg`` (``studies.meta.frozen_provenance``).
* :func:`optimize_sector_frozen`: optimise on the frozen field, re-freeze at the optimum and
  repeat until the phases stop moving (the fixed point mfsbo's low fidelity iterates to): a
  middle way between the fast path (no simulation) and mfsbo (16 simulations per sector).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from engine.case import Case, CaseField
from engine.interaction.frozen import cached_frozen_field, frozen_field, frozen_hash, remember

from .executor import Executor, make_executor, raise_if_cancelled
from .multifidelity import SimulationSettings
from .sector import Row, SectorLike, optimize_sector

#: The phases stop moving when no rotor's phase (relative to rotor 1) changes by more [deg].
PHASE_TOLERANCE_DEG = 1.0
#: At most this many simulations per frozen optimisation.
MAX_FREEZES = 6


def _frozen_task(
    phases_rad: ArrayLike,
    case: Case,
    simulation: SimulationSettings,
    on_progress: Callable[[float, str], object] | None = None,
) -> CaseField:
    """One frozen field as an executor task (the phase vector is the item)."""
    return frozen_field(
        case,
        phases_rad,
        simulation.interaction_settings(),
        simulation.trim_iterations,
        on_progress=on_progress or (lambda _f, _m: raise_if_cancelled()),
    )


def frozen_case_fields(
    case: Case,
    simulation: SimulationSettings,
    phases_rad: Sequence[ArrayLike],
    executor: Executor | None = None,
    on_progress: Callable[[float, str], object] | None = None,
) -> list[CaseField]:
    """The frozen fields of ``case`` at each phase vector: the cached ones from the cache, the
    others one simulation each, in parallel on ``executor`` (default: this process, where
    ``on_progress`` sees every revolution)."""
    settings, k = simulation.interaction_settings(), simulation.trim_iterations
    keys = [frozen_hash(case, p, settings, k) for p in phases_rad]
    out: list[CaseField | None] = [cached_frozen_field(key) for key in keys]
    todo = [i for i, f in enumerate(out) if f is None]
    if todo:
        ex = executor or make_executor(1)
        local = ex.kind == "serial"
        if on_progress is not None and not local:
            on_progress(0.0, f"{len(todo)} full-interaction simulation(s) on {ex.describe()}")
        extra: dict[str, Any] = {"on_progress": on_progress} if local and on_progress else {}
        try:
            done = ex.map(
                _frozen_task,
                [np.asarray(phases_rad[i], dtype=float) for i in todo],
                case=case,
                simulation=simulation,
                **extra,
            )
        finally:
            if executor is None:
                ex.close()
        for i, f in zip(todo, done, strict=True):
            out[i] = remember(f)
    return [f for f in out if f is not None]


def frozen_case_field(
    case: Case,
    simulation: SimulationSettings | None = None,
    phases_rad: ArrayLike | None = None,
    executor: Executor | None = None,
    on_progress: Callable[[float, str], object] | None = None,
) -> CaseField:
    """The frozen field of ``case`` from one simulation at ``phases_rad`` (default: all 0)."""
    phases = np.zeros(case.vehicle.n_rotors) if phases_rad is None else phases_rad
    (field,) = frozen_case_fields(
        case, simulation or SimulationSettings(), [phases], executor, on_progress
    )
    return field


def optimize_sector_frozen(
    case: Case,
    sector: SectorLike,
    simulation: SimulationSettings | None = None,
    phases_rad: ArrayLike | None = None,
    executor: Executor | None = None,
    tolerance_deg: float = PHASE_TOLERANCE_DEG,
    max_freezes: int = MAX_FREEZES,
    on_progress: Callable[[float, str], object] | None = None,
    **options: Any,
) -> Row:
    """Optimise one sector on the frozen-interaction model, re-freezing at the optimum.

    The first field is frozen at ``phases_rad`` (default all 0); the optimum on it (``options``
    go to :func:`studies.sector.optimize_sector`, same seed each time) becomes the next
    simulation's phases, until the optimum lies within ``tolerance_deg`` of the phases it was
    frozen at (``frozen_phase_distance_deg``), or ``max_freezes`` simulations.

    Returns the last optimisation's row (the frozen model's figures, ``frozen_from`` its
    simulation) plus ``frozen_converged`` and ``freezes``: one entry per simulation with its
    phases, the optimum found on it and the distance between the two.
    """
    simulation = simulation or SimulationSettings()
    phases = np.zeros(case.vehicle.n_rotors) if phases_rad is None else np.asarray(phases_rad)
    freezes: list[dict[str, Any]] = []
    row: Row = {}
    converged = False
    for n in range(int(max_freezes)):
        if on_progress is not None:
            shown = ", ".join(f"{v:.1f}" for v in np.degrees(phases))
            on_progress(n / max_freezes, f"frozen model: simulation {n + 1} at {shown} deg")
        field = frozen_case_field(case, simulation, phases, executor)
        row = optimize_sector(field, sector, **options)
        distance = float(row["frozen_phase_distance_deg"])
        freezes.append(
            {
                "simulated_phases_deg": np.degrees(phases).tolist(),
                "field_hash": field.meta["field_hash"],
                "optimized_phases_deg": list(row["phases_deg"]),
                "optimized_mean_db": float(row["optimized_mean_db"]),
                "phase_distance_deg": distance,
            }
        )
        if distance <= tolerance_deg:
            converged = True
            break
        phases = np.radians(row["phases_deg"])
    row.update(
        {
            "frozen_converged": converged,
            "freezes": freezes,
            "simulation": simulation.to_dict(case.flight),
            "full_evaluations": len(freezes),
        }
    )
    return row
