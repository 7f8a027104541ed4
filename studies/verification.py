"""Verification: a phase vector chosen on one model, re-evaluated with another, sector by sector.

* :func:`full_interaction` runs the engine's full-interaction model
  (``engine.interaction.verify.verify``: trim with interaction, the time-marching lifting line,
  acoustics of its loads, and the fast path beside it) and compares the two models over the
  case's sector set and the target sector with :func:`studies.footprint.sector_levels`. Its
  :meth:`FullInteractionCheck.to_json` is the ``rotorphase verify --json`` document (keys in
  docs/interaction.md); its :attr:`FullInteractionCheck.footprint` is the full model's map.
* :func:`verification` is the verification study a job runs: the prediction of the case's own
  model, and the check by the full-interaction model or by the blade-element fast path.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine import __version__ as ENGINE_VERSION
from engine.aero.trim import TrimSettings
from engine.case import Case, CaseField
from engine.interaction.settings import InteractionSettings, ProgressCallback
from engine.interaction.verify import verify
from engine.observers import Sector

from .executor import Executor, make_executor, raise_if_cancelled
from .footprint import (
    Footprint,
    SectorLevels,
    footprint,
    footprint_from_spl,
    sector_levels,
)
from .meta import frozen_provenance
from .paper import paper_sectors

VerificationModel = Literal["full_interaction", "fast"]


def _diff(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a - b


@dataclass(frozen=True)
class SectorComparison:
    """The full model's and the fast path's levels over one sector."""

    full: SectorLevels
    fast: SectorLevels

    def to_json(self) -> dict[str, Any]:
        f, p = self.full, self.fast
        s = f.sector
        return {
            "label": s.label,
            "az_min_deg": s.az_min_deg,
            "az_max_deg": s.az_max_deg,
            "full_synchronized_mean_db": f.synchronized_mean_db,
            "full_unsynchronized_mean_db": f.unsynchronized_mean_db,
            "fast_synchronized_mean_db": p.synchronized_mean_db,
            "fast_unsynchronized_mean_db": p.unsynchronized_mean_db,
            "synchronized_difference_db": _diff(f.synchronized_mean_db, p.synchronized_mean_db),
            "unsynchronized_difference_db": _diff(
                f.unsynchronized_mean_db, p.unsynchronized_mean_db
            ),
            "full_reduction_db": f.reduction_db,
            "fast_reduction_db": p.reduction_db,
        }


def compare(
    sector: Sector, points_m: ArrayLike, spl_db: Mapping[str, NDArray[np.float64]]
) -> SectorComparison:
    """Both models' levels over ``sector`` from the SPL maps of
    ``engine.interaction.verify.verify`` (``full_synchronized`` ... ``fast_unsynchronized``)."""
    return SectorComparison(
        full=sector_levels(
            sector, points_m, spl_db["full_synchronized"], spl_db["full_unsynchronized"]
        ),
        fast=sector_levels(
            sector, points_m, spl_db["fast_synchronized"], spl_db["fast_unsynchronized"]
        ),
    )


@dataclass(frozen=True, eq=False)
class FullInteractionCheck:
    """The full-interaction model against the fast path for one phase vector."""

    sectors: tuple[SectorComparison, ...]
    target: SectorComparison | None
    footprint: Footprint
    details: Mapping[str, Any]

    def to_json(self) -> dict[str, Any]:
        """``sectors``, ``target``, ``phases_deg``, ``rotors``, ``trim``, ``meta``."""
        return {
            "sectors": [c.to_json() for c in self.sectors],
            "target": None if self.target is None else self.target.to_json(),
            **self.details,
        }


def full_interaction(
    case: Case,
    phases_rad: ArrayLike,
    target: Sector | None = None,
    settings: InteractionSettings | None = None,
    trim_interaction: bool = True,
    trim_iterations: int = 4,
    trim_settings: TrimSettings | None = None,
    on_progress: ProgressCallback | None = None,
) -> FullInteractionCheck:
    """Verify a phase vector with the full-interaction model.

    Parameters
    ----------
    case : vehicle, flight, ground plane and sector set (default: the paper's set for the
        flight mode when the case has none), n_harmonics.
    phases_rad : (n_rotors,) phase vector Delta Psi [rad], rotor 1 first.
    target : the sector the phases were optimised for (default: the first of the set).
    settings, trim_interaction, trim_iterations, trim_settings, on_progress : passed to
        ``engine.interaction.verify.verify``; ``on_progress(fraction, message)`` raising stops
        the run.
    """
    sectors = case.sectors or paper_sectors(case.flight.mode)
    target = target or (sectors[0] if sectors else None)
    out = verify(
        case,
        phases_rad,
        settings=settings,
        trim_interaction=trim_interaction,
        trim_iterations=trim_iterations,
        trim_settings=trim_settings,
        on_progress=on_progress,
    )
    spl = out.pop("spl_db")
    hubs = out.pop("hubs_m")
    points = case.plane.points_m
    fp = footprint_from_spl(
        case,
        spl["full_synchronized"],
        spl["full_unsynchronized"],
        phases_rad,
        sectors,
        target,
        hubs_m=hubs,
    )
    fp = replace(fp, meta={**fp.meta, "model": "full_interaction"})
    return FullInteractionCheck(
        sectors=tuple(compare(s, points, spl) for s in sectors),
        target=None if target is None else compare(target, points, spl),
        footprint=fp,
        details=out,
    )


def _full_interaction_task(
    phases_rad: ArrayLike,
    case: Case,
    target: Sector | None,
    settings: InteractionSettings | None,
    trim_iterations: int,
    on_progress: ProgressCallback | None = None,
) -> FullInteractionCheck:
    """:func:`full_interaction` as an executor task (the phase vector is the item); without
    ``on_progress`` the executor's cancellation stops it."""
    return full_interaction(
        case,
        phases_rad,
        target=target,
        settings=settings,
        trim_interaction=trim_iterations > 0,
        trim_iterations=max(trim_iterations, 1),
        on_progress=on_progress or (lambda _f, _m: raise_if_cancelled()),
    )


def run_full_interaction(
    executor: Executor | None,
    case: Case,
    phases_rad: ArrayLike,
    target: Sector | None = None,
    settings: InteractionSettings | None = None,
    trim_iterations: int = 4,
    on_progress: ProgressCallback | None = None,
) -> FullInteractionCheck:
    """:func:`full_interaction` as one task of ``executor`` (default: this process). In this
    process ``on_progress`` sees every revolution; elsewhere (a pool, Dask) it is told where
    the simulation runs and the executor's ``check`` carries cancellation."""
    ex = executor or make_executor(1)
    local = ex.kind == "serial"
    if on_progress is not None and not local:
        on_progress(0.06, f"full-interaction simulation running on {ex.describe()}")
    try:
        extra: dict[str, Any] = {"on_progress": on_progress} if local else {}
        (check,) = ex.map(
            _full_interaction_task,
            [np.asarray(phases_rad, dtype=float)],
            case=case,
            target=target,
            settings=settings,
            trim_iterations=int(trim_iterations),
            **extra,
        )
    finally:
        if executor is None:
            ex.close()
    result: FullInteractionCheck = check
    return result


def verification(
    case: Case,
    sector: Sector,
    phases_rad: ArrayLike,
    field_of: Callable[[Case], CaseField],
    requested_model: VerificationModel = "full_interaction",
    settings: InteractionSettings | None = None,
    trim_iterations: int = 4,
    on_progress: ProgressCallback | None = None,
    executor: Executor | None = None,
) -> dict[str, Any]:
    """The verification study of an optimised phase vector (what a verification job returns).

    Parameters
    ----------
    case : the optimisation's case (its model made the prediction).
    sector : the target sector.
    phases_rad : (n_rotors,) phase vector [rad].
    field_of : the per-rotor field of a case (the caller's cache, e.g. the service's disk
        cache; ``engine.case.compute_field`` without one).
    requested_model : ``full_interaction`` (the time-marching model, minutes) or ``fast``
        (the blade-element fast path; for a fast-path optimisation, the same model: recorded
        in ``note``).
    settings, trim_iterations : the full-interaction simulation (0 iterations keeps the
        blade-element trim).
    on_progress : ``on_progress(fraction, message)``; raising stops the run.
    executor : where the full-interaction simulation runs (``studies.executor``; default this
        process).

    Returns the ``predicted_*`` sector means (the case's model), the ``verified_*`` ones (the
    model that ran: ``verified_model``), both reductions, and for the full-interaction model its
    whole comparison under ``full_interaction`` and the ``fullinteraction_*`` means.
    """
    phases = np.asarray(phases_rad, dtype=float)
    predicting = field_of(case)
    predicted = footprint(predicting, phases, sectors=[sector]).sectors[0]
    out: dict[str, Any] = {
        "phases_deg": np.degrees(phases).tolist(),
        "az_min_deg": sector.az_min_deg,
        "az_max_deg": sector.az_max_deg,
        "requested_model": requested_model,
        "prediction_model": case.model,
        "predicted_optimized_mean_db": predicted.synchronized_mean_db,
        "predicted_unsynchronized_mean_db": predicted.unsynchronized_mean_db,
        "predicted_reduction_db": predicted.reduction_db,
        "engine_version": ENGINE_VERSION,
        "field_hash": case.field_hash(),
        "fullinteraction_optimized_mean_db": None,
        "fullinteraction_unsynchronized_mean_db": None,
        **frozen_provenance(predicting, phases),  # model frozen: its simulation, the distance
    }
    if requested_model == "fast":
        if on_progress is not None:
            on_progress(0.3, "re-evaluating with model 'fast'")
        checked = footprint(field_of(replace(case, model="fast")), phases, sectors=[sector])
        levels = checked.sectors[0]
        out.update(
            {
                "verified_model": "fast",
                "note": "model 'fast' requested; the phases were re-evaluated with model 'fast'"
                + (
                    " (the optimisation's own model: no independent check)"
                    if case.model == "fast"
                    else ""
                ),
            }
        )
    else:
        if on_progress is not None:
            on_progress(0.05, "full-interaction verification: blade-element trim")
        check = run_full_interaction(
            executor,
            replace(case, sectors=paper_sectors(case.flight.mode)),
            phases,
            target=sector,
            settings=settings,
            trim_iterations=trim_iterations,
            on_progress=on_progress,
        )
        assert check.target is not None
        levels = check.target.full
        out.update(
            {
                "verified_model": "full_interaction",
                "full_interaction": check.to_json(),
                "fullinteraction_optimized_mean_db": levels.synchronized_mean_db,
                "fullinteraction_unsynchronized_mean_db": levels.unsynchronized_mean_db,
            }
        )
    out.update(
        {
            "verified_optimized_mean_db": levels.synchronized_mean_db,
            "verified_unsynchronized_mean_db": levels.unsynchronized_mean_db,
            "verified_reduction_db": levels.reduction_db,
        }
    )
    return out
