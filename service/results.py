"""A job's stored result in the shapes that leave the service: the footprint document of
``rotorphase footprint --json`` (keys ``x_m, y_m, z_m, spl_db, unsynchronized_spl_db, sectors,
meta``), the optimiser's history rows, and the vehicle layout, for :mod:`studies.exports` and
:mod:`studies.render`."""

from __future__ import annotations

from .models import Job


def footprint_document(job: Job) -> dict:
    """The job's footprint artifact as the CLI's footprint document (``Footprint.to_json``).

    Jobs stored before the one footprint type kept ``spl_db: {optimized, unsynchronized}``
    and one ``sector``; those are converted (the target sector's eq. 12 means from the
    result)."""
    assert job.artifacts is not None, "a finished footprint job stores its artifacts"
    fp = job.artifacts["footprint"]
    if "unsynchronized_spl_db" in fp:
        return fp
    res = job.result or {}
    req = (job.payload or {}).get("request") or {}
    flight = res.get("flight") or req.get("flight") or {}
    z_m = fp.get("z_m")
    if z_m is None and flight.get("height_above_ground_m") is not None:
        z_m = -float(flight["height_above_ground_m"])
    spl = fp["spl_db"]
    sec = dict(fp.get("sector") or {})
    bounds = {
        "label": sec.get("name") or sector_label(sec),
        "az_min_deg": sec.get("az_min_deg"),
        "az_max_deg": sec.get("az_max_deg"),
        "r_min_m": sec.get("r_min_m") or 0.0,
        "r_max_m": sec.get("r_max_m"),
    }
    sector = {
        **bounds,
        "synchronized_mean_db": res.get("optimized_mean_db"),
        "unsynchronized_mean_db": res.get("unsynchronized_mean_db"),
        "synchronized_energy_mean_db": res.get("optimized_energy_mean_db"),
        "unsynchronized_energy_mean_db": res.get("unsynchronized_energy_mean_db"),
        "synchronized_max_db": None,
        "synchronized_min_db": None,
        "n_observers": int(res.get("n_observers") or 0),
    }
    x = fp["x_m"]
    return {
        "x_m": x,
        "y_m": fp["y_m"],
        "z_m": z_m,
        "spl_db": spl["optimized"],
        "unsynchronized_spl_db": spl["unsynchronized"],
        "sectors": [sector],
        "meta": {
            "engine_version": res.get("engine_version"),
            "preset": res.get("vehicle") or (req.get("vehicle") or {}).get("preset"),
            "flight": flight.get("mode"),
            "airspeed_m_s": flight.get("airspeed_m_s"),
            "model": res.get("model"),
            "n_harmonics": res.get("n_harmonics"),
            "harmonics_kept": res.get("harmonics_kept"),
            "phases_deg": res.get("phases_deg"),
            "synchronized": True,
            "grid_spacing_m": float(x[1] - x[0]) if len(x) > 1 else None,
            "a_weighting": False,
            "field_hash": res.get("field_hash") or res.get("case_hash"),
            "target_sector": bounds if "az_min_deg" in sec else None,
        },
    }


def sector_label(sec: dict) -> str:
    if "az_min_deg" not in sec:
        return "target"
    return f"{sec['az_min_deg']:g} to {sec['az_max_deg']:g}"


def vehicle_layout(job: Job) -> tuple[list, float]:
    """``(hubs_m, rotor_radius_m)`` of the job's vehicle (from its footprint, else its stored
    request)."""
    meta = ((job.artifacts or {}).get("footprint") or {}).get("meta") or {}
    if meta.get("hubs_m") and meta.get("rotor_radius_m"):
        return meta["hubs_m"], float(meta["rotor_radius_m"])
    from .schemas.case import OptimizationRequest
    from .schemas.common import stored_payload

    with stored_payload():
        req = OptimizationRequest.model_validate(job.payload["request"])
    v = req.vehicle.to_engine()
    return [list(map(float, h)) for h in v.hubs_m], float(v.rotors[0].radius_m)
