"""``rotorphase footprint``: the ground footprint of a phase vector, sector by sector."""

from __future__ import annotations

import numpy as np

from engine import __version__
from engine.acoustics.metrics import energy_mean_db, mean_db, spl_db
from engine.phases import wrap_phase_rad

from .common import (
    add_case_arguments,
    atmosphere_meta,
    case_from_args,
    field_with_progress,
    parse_phases_deg,
    write_bytes,
    write_json,
)


def register(sub) -> None:
    p = sub.add_parser("footprint", help="ground footprint and sector means for a phase vector")
    add_case_arguments(p, model_default="fast")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--phases",
        help="phase vector Delta Psi in degrees, one per rotor, rotor 1 first (e.g. 0,90,0,90)",
    )
    group.add_argument(
        "--unsynchronized",
        action="store_true",
        help="the unsynchronised reference (random phases, energy sum)",
    )
    p.add_argument("--json", dest="json_path", help="write the grid and the table as JSON")
    p.add_argument("--png", dest="png_path", help="write the contour map as PNG")
    p.add_argument(
        "--csv",
        dest="csv_path",
        help="write the grid as long CSV: x_m, y_m, z_m, spl_db, unsynchronized_spl_db",
    )
    p.add_argument(
        "--netcdf",
        dest="netcdf_path",
        help="write the grid as netCDF (CF-1.8 units and attributes)",
    )
    p.set_defaults(handler=run)


def run(args) -> int:
    case = case_from_args(args)
    vehicle = case.vehicle
    phases = None if args.unsynchronized else parse_phases_deg(args.phases, vehicle.n_rotors)
    field = field_with_progress(case)
    unsync = spl_db(field.spectra.unsynchronized_mean_square_pa2())
    sync = unsync if phases is None else spl_db(field.spectra.mean_square_pa2(phases))
    points = case.plane.points_m
    rows = []
    for sector in case.sectors:
        m = sector.mask(points)
        rows.append(
            {
                "label": sector.label,
                "az_min_deg": sector.az_min_deg,
                "az_max_deg": sector.az_max_deg,
                "r_max_m": None if np.isinf(sector.r_max_m) else sector.r_max_m,
                "synchronized_mean_db": float(mean_db(sync[m])),
                "unsynchronized_mean_db": float(mean_db(unsync[m])),
                "synchronized_energy_mean_db": float(energy_mean_db(sync[m])),
                "synchronized_max_db": float(sync[m].max()),
                "synchronized_min_db": float(sync[m].min()),
                "n_observers": int(m.sum()),
            }
        )
    title = (
        "unsynchronized"
        if phases is None
        else "phases " + ", ".join(f"{v:.1f}" for v in np.degrees(phases)) + " deg"
    )
    print(f"{vehicle.name}, {args.flight}, model {case.model}, {title}")
    print(f"{'sector [deg]':<16} {'synchronized dB':>16} {'unsynchronized dB':>18}")
    for r in rows:
        print(
            f"{r['label']:<16} {r['synchronized_mean_db']:>16.1f} "
            f"{r['unsynchronized_mean_db']:>18.1f}"
        )
    print(f"{'plane mean':<16} {float(mean_db(sync)):>16.1f} {float(mean_db(unsync)):>18.1f}")
    shape = case.plane.shape
    if args.json_path or args.csv_path or args.netcdf_path:
        doc = {
            "x_m": case.plane.x_m.tolist(),
            "y_m": case.plane.y_m.tolist(),
            "z_m": case.plane.z_m,
            "spl_db": sync.reshape(shape).tolist(),
            "unsynchronized_spl_db": unsync.reshape(shape).tolist(),
            "sectors": rows,
            "meta": {
                "engine_version": __version__,
                "preset": vehicle.name,
                "flight": args.flight,
                "airspeed_m_s": case.flight.airspeed_m_s,
                "model": case.model,
                "n_harmonics": case.n_harmonics,
                "harmonics_kept": case.harmonics.tolist(),
                "atmosphere": atmosphere_meta(case.flight.atmosphere),
                "phases_deg": None if phases is None else np.degrees(phases).tolist(),
                "phases_wrapped_deg": None
                if phases is None
                else np.degrees(wrap_phase_rad(phases - phases[0], vehicle.n_blades)).tolist(),
                "synchronized": phases is not None,
                "grid_spacing_m": float(case.plane.x_m[1] - case.plane.x_m[0]),
                "a_weighting": case.a_weighting,
                "absorption": case.absorption,
                "ground_reflection": case.ground_reflection,
                "spec_hash": field.meta["spec_hash"],
            },
        }
        if args.json_path:
            write_json(args.json_path, doc)
        if args.csv_path:
            from studies.exports import footprint_csv

            write_bytes(args.csv_path, footprint_csv(doc).encode())
        if args.netcdf_path:
            from studies.exports import footprint_netcdf

            write_bytes(args.netcdf_path, footprint_netcdf(doc))
    if args.png_path:
        from studies.render import footprint_png

        footprint_png(
            args.png_path,
            case.plane.x_m,
            case.plane.y_m,
            sync.reshape(shape),
            hubs_m=vehicle.hubs_m,
            rotor_radius_m=vehicle.rotors[0].radius_m,
            sectors=case.sectors,
            title=f"{vehicle.name} {args.flight}: {title}",
            z_m=float(case.plane.z_m),
            a_weighting=bool(case.a_weighting),
        )
    return 0
