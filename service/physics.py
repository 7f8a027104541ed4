"""From a stored request to the engine and the optimiser: the physics job kinds' bodies.

* :func:`build_case` maps a validated :class:`~service.schemas.case.OptimizationRequest` onto
  :class:`engine.case.Case` (vehicle, flight, ground plane, model, harmonics). The case carries
  no sectors, so every sector of a sweep shares one case and one field.
* :func:`cached_field` computes ``engine.case.compute_field(case)`` once per case content hash
  and keeps it on disk under ``ROTORPHASE_CACHE_DIR`` (jobs run in separate child processes,
  so the engine's in-memory cache alone would not share spectra between a sweep's cases). A
  file lock makes concurrent jobs of the same case wait for one computation. The cache files
  are pickles written only by this module, named by the SHA-256 content hash; no request field
  becomes a path.
* :func:`run_optimization` calls ``studies.sector.optimize_sector`` with a callback that
  reports progress and carries cancellation (:class:`~service.progress.JobCancelled`); with
  ``ROTORPHASE_DASK_ADDRESS`` set the optimisation is a task on that Dask cluster instead
  (:func:`job_executor`; the field is scattered, cancellation reaches the running task).
* :func:`run_verification` re-evaluates a phase vector: with the full-interaction engine
  (``engine.interaction.verify.verify``) when this build has it, otherwise with the
  blade-element fast path (model ``fast``), and the result records which model ran
  (``verified_model``).
"""

from __future__ import annotations

import fcntl
import os
import pickle
import tempfile
from pathlib import Path

import numpy as np

from engine import __version__ as ENGINE_VERSION

from .schemas.case import OptimizationRequest
from .schemas.common import stored_payload
from .settings import get_settings

PHASE_CONVENTION = (
    "Delta Psi_i [deg] per rotor, rotor 1 the reference (0); a positive value "
    "advances the rotor in its own direction of rotation (paper eq. 1-2); "
    "period 360/B"
)


def build_case(req: OptimizationRequest):
    """The engine case of a request (no sectors: the field is shared by every sector)."""
    from engine.case import Case

    flight = req.flight.to_engine()
    plane = req.observers.plane.to_engine(flight.height_above_ground_m)
    return Case(
        vehicle=req.vehicle.to_engine(),
        flight=flight,
        plane=plane,
        sectors=(),
        model=req.model,
        n_harmonics=req.n_harmonics,
    )


def _cache_dir() -> Path | None:
    """This host's cache directory, or ``None`` when the cache is off or unusable."""
    root = get_settings().cache_dir
    if not root:
        return None
    d = Path(root).expanduser() / "fields"
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return d


def cached_field(case, progress=None):
    """``compute_field(case)``, shared between this host's processes through the on-disk cache.

    The cache is per host and optional: the file lock only orders the processes of one host,
    workers on other hosts have caches of their own, and a miss (or no cache, or a cache that
    cannot be written) recomputes. Returns ``(field, from_cache)``.
    """
    from engine.case import compute_field

    def compute():
        if progress is not None:
            progress(
                0.02,
                f"computing per-rotor spectra: {case.plane.n_points} observers, "
                f"{len(case.harmonics)} harmonics, model {case.model}",
            )
        return compute_field(case)

    key = case.content_hash()
    d = _cache_dir()
    if d is None:
        return compute(), False
    path, lock = d / f"{key}.pkl", d / f"{key}.lock"
    try:
        lk = open(lock, "a+b")
    except OSError:
        return compute(), False
    with lk:
        fcntl.flock(lk, fcntl.LOCK_EX)  # one computation per case on this host; the others wait
        try:
            if path.exists():
                try:
                    with open(path, "rb") as fh:
                        return pickle.load(fh), True
                except Exception:  # a truncated or stale file: recompute
                    path.unlink(missing_ok=True)
            field = compute()
            try:
                fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
                with os.fdopen(fd, "wb") as fh:
                    pickle.dump(field, fh, protocol=pickle.HIGHEST_PROTOCOL)
                os.replace(tmp, path)
            except OSError:  # a full or read-only disk: the result is still good
                pass
            return field, False
        finally:
            fcntl.flock(lk, fcntl.LOCK_UN)


def job_executor(progress, settings=None):
    """The executor for a job's computation: the Dask cluster at ``ROTORPHASE_DASK_ADDRESS``,
    else the job's own process. Waiting re-reports the last progress, which is how a
    cancellation (``JobCancelled``) or a lost lease reaches the executor; a cluster unreachable
    for longer than a lease raises ``studies.executor.ExecutorLost`` (the job is requeued)."""
    from studies.executor import DaskExecutor, make_executor

    settings = settings or get_settings()

    def check():
        progress(progress.fraction, progress.message)

    if settings.dask_address:
        return DaskExecutor(settings.dask_address, check=check, lost_after_s=settings.lease_s)
    return make_executor(1, check=check)


def optimize_on(executor, field, sector, opt, callback=None) -> dict:
    """``optimize_sector`` as the executor's task (``callback`` reports progress when the task
    runs in this process); single-threaded BLAS either way, so the row is the same bit for bit."""
    from studies.executor import SerialExecutor
    from studies.sector import _sector_task, optimize_sector

    kw = dict(
        method=opt.method,
        budget=opt.budget,
        seed=opt.seed,
        batch_size=opt.batch_size,
        phase_jitter_deg=opt.phase_jitter_deg,
        max_increase_elsewhere_db=opt.max_increase_elsewhere_db,
    )
    if isinstance(executor, SerialExecutor) and callback is not None:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):
            return optimize_sector(field, sector, callback=callback, **kw)
    (row,) = executor.map(_sector_task, [sector], field=executor.scatter(field), **kw)
    return row


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return f if np.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def run_optimization(payload: dict, progress) -> tuple[dict, dict]:
    """Optimise the phases of the payload's request; returns ``(result, artifacts)``."""
    from studies.footprint import footprint

    with stored_payload():
        req = OptimizationRequest.model_validate(payload["request"])
    case = build_case(req)
    progress(0.0, "preparing the case")
    field, hit = cached_field(case, progress)
    progress(0.1, "spectra from the cache" if hit else "spectra computed")
    sector = req.sector.to_engine()
    opt = req.optimizer

    def callback(p):
        progress(
            0.1 + 0.88 * float(p.fraction_done),
            f"{p.nfev}/{p.budget} evaluations, best {p.best_fun:.2f} dB",
        )

    with job_executor(progress) as executor:
        if executor.kind == "dask":
            progress(0.11, f"optimising on {executor.describe()}")
        row = optimize_on(executor, field, sector, opt, callback)
    result = _jsonable(row)
    result.update(
        {
            "phase_convention": PHASE_CONVENTION,
            "verified_optimized_mean_db": None,
            "verified_unsynchronized_mean_db": None,
            "model": case.model,
            "n_harmonics": case.n_harmonics,
            "harmonics_kept": case.harmonics.tolist(),
            "vehicle": case.vehicle.name,
            "flight": req.flight.model_dump(mode="json"),
            "engine_version": ENGINE_VERSION,
            "spec_hash": req.spec_hash(),
            "case_hash": case.content_hash(),
            "spectra_from_cache": hit,
        }
    )
    fp = footprint(field, np.radians(row["phases_deg"]), target=sector)
    artifacts = {"footprint": fp.to_json()}
    progress(1.0, "done")
    return result, artifacts


def full_interaction_verify():
    """``engine.interaction.verify.verify`` when this build has it, else ``None``."""
    try:
        from engine.interaction.verify import verify
    except ImportError:
        return None
    return verify


def _sector_means(field, sector, phases_rad) -> tuple[float, float]:
    """(synchronised, unsynchronised) sector means of the SPL [dB] (paper eq. 12)."""
    from engine.acoustics.metrics import mean_db, spl_db

    m = sector.mask(field.plane.points_m)
    sync = float(mean_db(spl_db(field.spectra.mean_square_pa2(phases_rad))[m]))
    uns = float(mean_db(spl_db(field.spectra.unsynchronized_mean_square_pa2())[m]))
    return sync, uns


def run_verification(payload: dict, progress) -> dict:
    """Re-evaluate the payload's phase vector with a model other than the optimiser's.

    The full-interaction model (``engine.interaction.verify.verify``) when this build has it;
    otherwise the blade-element fast path (model ``fast``), or, without that either, the
    optimisation's own model. ``verified_model`` records which one ran.
    """
    from dataclasses import replace

    from .schemas.case import fast_path_available

    with stored_payload():
        req = OptimizationRequest.model_validate(payload["request"])
    phases_deg = [float(p) for p in payload["phases_deg"]]
    phases = np.radians(phases_deg)
    sector = req.sector.to_engine()
    case = build_case(req)
    requested = payload.get("requested_model", "full_interaction")
    progress(0.0, "preparing the case")
    field, _ = cached_field(case, progress)
    pred_opt, pred_uns = _sector_means(field, sector, phases)
    out = {
        "phases_deg": phases_deg,
        "phase_convention": PHASE_CONVENTION,
        "az_min_deg": sector.az_min_deg,
        "az_max_deg": sector.az_max_deg,
        "requested_model": requested,
        "prediction_model": case.model,
        "predicted_optimized_mean_db": pred_opt,
        "predicted_unsynchronized_mean_db": pred_uns,
        "optimization": payload.get("optimization"),
        "engine_version": ENGINE_VERSION,
        "spec_hash": req.spec_hash(),
        "case_hash": case.content_hash(),
        "fullinteraction_optimized_mean_db": None,
        "fullinteraction_unsynchronized_mean_db": None,
    }
    verify = full_interaction_verify() if requested == "full_interaction" else None
    if verify is None:
        model = "fast" if fast_path_available() else case.model
        vfield = field
        if model != case.model:
            progress(0.3, f"re-evaluating with model {model}")
            vfield, _ = cached_field(replace(case, model=model), progress)
        v_opt, v_uns = _sector_means(vfield, sector, phases)
        why = (
            "the full-interaction engine is not available in this build"
            if requested == "full_interaction"
            else f"model {requested!r} requested"
        )
        out.update(
            {
                "verified_model": model,
                "note": f"{why}; the phases were re-evaluated with model {model!r}"
                + (
                    " (the optimisation's own model: no independent check)"
                    if model == case.model
                    else ""
                ),
                "verified_optimized_mean_db": v_opt,
                "verified_unsynchronized_mean_db": v_uns,
            }
        )
    else:
        from engine.observers import sector_set

        mode = "level" if req.flight.mode == "level" else "hover"
        full_case = replace(case, sectors=tuple(sector_set(mode)))
        progress(0.05, "full-interaction verification: blade-element trim")
        from engine.interaction.settings import InteractionSettings

        sim = payload.get("simulation") or {}
        settings = InteractionSettings(
            **{
                k: v
                for k, v in (
                    ("n_revolutions", sim.get("revolutions")),
                    ("time_step_deg", sim.get("time_step_deg")),
                )
                if v is not None
            }
        )
        trim_iterations = int(sim.get("trim_iterations", 4))
        res = _jsonable(
            verify(
                full_case,
                phases,
                target_sector=sector,
                settings=settings,
                trim_interaction=trim_iterations > 0,
                trim_iterations=max(trim_iterations, 1),
                on_progress=progress,
            )
        )
        tgt = res.get("target", {})
        out.update(
            {
                "verified_model": "full_interaction",
                "full_interaction": res,
                "fullinteraction_optimized_mean_db": tgt.get("full_synchronized_mean_db"),
                "fullinteraction_unsynchronized_mean_db": tgt.get("full_unsynchronized_mean_db"),
                "verified_optimized_mean_db": tgt.get("full_synchronized_mean_db"),
                "verified_unsynchronized_mean_db": tgt.get("full_unsynchronized_mean_db"),
            }
        )
    v_o, v_u = out["verified_optimized_mean_db"], out["verified_unsynchronized_mean_db"]
    out["verified_reduction_db"] = None if v_o is None or v_u is None else v_u - v_o
    out["predicted_reduction_db"] = pred_uns - pred_opt
    progress(1.0, "done")
    return out
