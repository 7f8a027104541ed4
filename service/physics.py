"""From a stored request to the engine and the optimiser: the physics job kinds' bodies.

* :func:`build_case` maps a validated :class:`~service.schemas.case.OptimizationRequest` onto
  :class:`engine.case.Case` (vehicle, flight, ground plane, model, harmonics). The case carries
  no sectors, so every sector of a sweep shares one case and one field.
* :func:`cached_field` computes ``engine.case.compute_field(case)`` once per case content hash
  and keeps it on disk under ``ROTORPHASE_CACHE_DIR`` (jobs run in separate child processes,
  so the engine's in-memory cache alone would not share spectra between a sweep's cases). A
  file lock makes concurrent jobs of the same case wait for one computation. An entry is a
  ``.npz`` of plain arrays plus a JSON header, read with ``allow_pickle=False`` (so a file
  planted in the cache directory cannot run code in the worker), named by the SHA-256 content
  hash (no request field becomes a path). Entries over ``ROTORPHASE_CACHE_ENTRY_MAX_MB`` are
  not kept; past ``ROTORPHASE_CACHE_MAX_MB`` the least recently used entries are evicted. A
  cache that cannot be written is an infrastructure error (the job is requeued).
* :func:`run_optimization` calls ``studies.sector.optimize_sector`` with a callback that
  reports progress and carries cancellation (:class:`~service.progress.JobCancelled`).
* :func:`run_verification` re-evaluates a phase vector: with the full-interaction engine
  (``engine.interaction.verify.verify``) when this build has it, otherwise with the
  blade-element fast path (model ``fast``), and the result records which model ran
  (``verified_model``).
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import tempfile
from pathlib import Path

import numpy as np

from engine import __version__ as ENGINE_VERSION

from .progress import InfrastructureError
from .schemas.case import OptimizationRequest
from .schemas.common import stored_payload
from .settings import get_settings

log = logging.getLogger("rotorphase.physics")
#: Version of the cache entry layout (arrays + JSON header).
CACHE_FORMAT = 1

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


def _cache_dir() -> Path:
    d = Path(get_settings().cache_dir).expanduser() / "fields"
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InfrastructureError(f"spectra cache {d} is not writable: {exc}") from None
    return d


def _save_field(path: Path, key: str, field) -> None:
    """Write ``field``'s plane spectra as ``.npz`` (plain arrays, a JSON header), atomically."""
    s = field.spectra
    header = {
        "format": CACHE_FORMAT,
        "case_hash": key,
        "omega_rad_s": float(s.omega_rad_s),
        "n_blades": int(s.n_blades),
        "meta": field.meta,
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(
                fh,
                header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
                spectra=s.spectra,
                harmonics=s.harmonics,
                observers_m=s.observers_m,
            )
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _load_field(path: Path, key: str, case):
    """The cached field of ``case`` (``ValueError`` if the entry is not one of ours)."""
    from engine.acoustics.superposition import RotorSpectra
    from engine.case import CaseField

    with np.load(path, allow_pickle=False) as z:
        header = json.loads(z["header"].tobytes().decode())
        if header.get("format") != CACHE_FORMAT or header.get("case_hash") != key:
            raise ValueError(f"{path.name} is not a cache entry of this case")
        spectra = RotorSpectra(
            z["spectra"],
            z["harmonics"],
            header["omega_rad_s"],
            z["observers_m"],
            header["n_blades"],
        )
    return CaseField(case=case, spectra=spectra, meta=header["meta"])


def _evict(d: Path, keep: Path, max_bytes: float) -> None:
    """Delete the least recently used entries (by mtime: a hit touches its file) until the
    cache fits in ``max_bytes``; ``keep`` (just written) stays."""
    entries = []
    for p in d.glob("*.npz"):
        try:
            st = p.stat()
        except FileNotFoundError:
            continue
        entries.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in entries)
    for _, size, p in sorted(entries):
        if total <= max_bytes:
            break
        if p == keep:
            continue
        p.unlink(missing_ok=True)
        total -= size
        log.info("spectra cache: evicted %s (%d bytes)", p.name, size)


def cached_field(case, progress=None):
    """``compute_field(case)``, shared between processes through the on-disk cache.

    Returns ``(field, from_cache)``.
    """
    from engine.case import compute_field

    settings = get_settings()
    key = case.content_hash()
    d = _cache_dir()
    path, lock = d / f"{key}.npz", d / f"{key}.lock"
    try:
        lk = open(lock, "a+b")
    except OSError as exc:
        raise InfrastructureError(f"spectra cache {d} is not writable: {exc}") from None
    with lk:
        fcntl.flock(lk, fcntl.LOCK_EX)  # one computation per case; the others wait
        try:
            if path.exists():
                try:
                    field = _load_field(path, key, case)
                    os.utime(path)  # recently used
                    return field, True
                except Exception as exc:  # truncated, stale or foreign: recompute
                    log.warning("spectra cache: dropping %s (%s)", path.name, exc)
                    path.unlink(missing_ok=True)
            if progress is not None:
                progress(
                    0.02,
                    f"computing per-rotor spectra: {case.plane.n_points} observers, "
                    f"{len(case.harmonics)} harmonics, model {case.model}",
                    force=True,
                )
            field = compute_field(case)
            size = field.spectra.spectra.nbytes + field.spectra.observers_m.nbytes
            if field.hemisphere is not None or size > settings.cache_entry_max_mb * 2**20:
                log.info("spectra cache: %s not kept (%d bytes)", key, size)
                return field, False
            try:
                _save_field(path, key, field)
                _evict(d, path, settings.cache_max_mb * 2**20)
            except OSError as exc:
                raise InfrastructureError(f"spectra cache {d} is not writable: {exc}") from None
            return field, False
        finally:
            fcntl.flock(lk, fcntl.LOCK_UN)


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
    from studies.sector import optimize_sector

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

    row = optimize_sector(
        field,
        sector,
        method=opt.method,
        budget=opt.budget,
        seed=opt.seed,
        batch_size=opt.batch_size,
        phase_jitter_deg=opt.phase_jitter_deg,
        max_increase_elsewhere_db=opt.max_increase_elsewhere_db,
        callback=callback,
    )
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
