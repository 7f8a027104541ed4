"""``rotorphase rotor``: one isolated rotor in hover or axial flight, for measured-rotor
comparisons.

    rotorphase rotor --blade blade.csv --radius 0.12 --hub-radius 0.006 --blades 2 --rpm 5400
        (--thrust 2.0 | --collective 3 | --pitch-075 12) [--altitude 0 --isa-offset 0]
        [--climb-rate 0] --observers mics.csv
        --json out.json

The blade CSV has the columns ``r_over_R, chord_over_R, twist_deg`` (optionally
``thickness_over_chord``); ``--polar`` takes a CSV of ``alpha_deg, cl, cd`` (optionally
``r_over_R``), otherwise the built-in parametric polar is used. ``mics.csv`` has the columns
``x, y, z`` [m] in the rotor frame (hub at the origin, thrust along +z). The JSON keys are
documented in docs/aero.md.
"""

from __future__ import annotations

import numpy as np

from engine import __version__
from engine.acoustics.metrics import harmonic_spl_db, oaspl_db
from engine.acoustics.sources import rotor_sources
from engine.acoustics.spectra import harmonic_spectra
from engine.aero.bemt import solve_rotor
from engine.aero.collective import solve_rotor_for_thrust
from engine.aero.polars import blade_polars_from_csv_text, default_blade_polars
from engine.atmosphere import isa
from engine.geometry import Blade, Rotor
from engine.limits import check_tip_speed
from engine.tables import parse_csv_table
from studies.meta import atmosphere_json

from . import CliError
from .common import add_output_arguments, finite_float, write_json


def register(sub) -> None:
    p = sub.add_parser("rotor", help="an isolated rotor: BEMT loads and tonal noise at mics")
    p.add_argument(
        "--blade",
        required=True,
        help="blade CSV (r_over_R, chord_over_R, twist_deg[, thickness_over_chord, area_over_c2])",
    )
    p.add_argument("--radius", type=finite_float, required=True, help="tip radius R [m]")
    p.add_argument(
        "--hub-radius", type=finite_float, default=0.0, help="root cut-out radius [m] (default 0)"
    )
    p.add_argument("--blades", type=int, default=2, help="blade count B (default 2)")
    p.add_argument("--rpm", type=finite_float, required=True, help="shaft speed [rev/min]")
    p.add_argument(
        "--direction",
        choices=["ccw", "cw"],
        default="ccw",
        help="rotation seen from +z (default ccw)",
    )
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--thrust", type=finite_float, help="trim the collective to this thrust [N]")
    group.add_argument(
        "--collective", type=finite_float, help="collective pitch added to the twist [deg]"
    )
    group.add_argument(
        "--pitch-075",
        type=finite_float,
        help="blade pitch at 0.75 R [deg] (twist there + collective), as measured on a rotor",
    )
    p.add_argument(
        "--climb-rate",
        type=finite_float,
        default=0.0,
        help="axial climb speed [m/s] (default 0: hover)",
    )
    p.add_argument("--altitude", type=finite_float, default=0.0, help="altitude [m]")
    p.add_argument("--isa-offset", type=finite_float, default=0.0, help="ISA offset [K]")
    p.add_argument("--polar", help="airfoil polar CSV (alpha_deg, cl, cd[, r_over_R])")
    p.add_argument("--observers", required=True, help="microphone CSV with columns x, y, z [m]")
    p.add_argument(
        "--bpf-harmonics",
        type=int,
        default=10,
        help="blade-passing-frequency harmonics reported (default 10)",
    )
    p.add_argument("--elements", type=int, default=24, help="spanwise elements (>= 16)")
    add_output_arguments(p, json_path="write the result as JSON")
    p.set_defaults(handler=run)


def _read(path: str, what: str) -> str:
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except OSError as exc:
        raise CliError(f"cannot read {what} {path}: {exc.strerror}") from None


def parse_observers_csv(text: str) -> np.ndarray:
    """Observers from CSV text with a header naming the columns x, y, z (or x_m, y_m, z_m)."""
    data, names = parse_csv_table(text, "observer", (), CliError)
    cols: list[str] = []
    for c in ("x", "y", "z"):
        if c in names:
            cols.append(c)
        elif f"{c}_m" in names:
            cols.append(f"{c}_m")
        else:
            raise CliError(f"observer CSV lacks column {c!r} (header x,y,z in metres)")
    obs = np.stack([data[c] for c in cols], axis=1).astype(float)
    if obs.shape[0] == 0:
        raise CliError("observer CSV has no rows")
    if not np.all(np.isfinite(obs)):
        raise CliError("observer CSV contains NaN, inf or an empty cell")
    return obs


def run(args) -> int:
    if args.radius <= 0:
        raise CliError("--radius must be positive")
    if args.blades < 1:
        raise CliError("--blades must be >= 1")
    if args.rpm <= 0:
        raise CliError("--rpm must be positive")
    if args.bpf_harmonics < 1:
        raise CliError("--bpf-harmonics must be >= 1")
    if args.elements < 16:
        raise CliError("--elements must be >= 16")
    blade = Blade.from_csv_text(
        _read(args.blade, "blade CSV"), radius_m=args.radius, root_cutout_m=args.hub_radius
    )
    polars = (
        blade_polars_from_csv_text(_read(args.polar, "polar CSV"))
        if args.polar
        else default_blade_polars()
    )
    observers = parse_observers_csv(_read(args.observers, "observer CSV"))
    atm = isa(args.altitude, args.isa_offset)
    if args.pitch_075 is not None:  # collective = pitch at 0.75 R minus the twist there
        collective_rad = np.radians(args.pitch_075) - float(blade.twist_at(0.75 * args.radius))
    else:
        collective_rad = np.radians(args.collective or 0.0)
    rotor = Rotor(
        blade=blade,
        n_blades=args.blades,
        omega_rad_s=args.rpm * np.pi / 30.0,
        direction=1 if args.direction == "ccw" else -1,
        hub_m=np.zeros(3),
        collective_rad=collective_rad,
    )
    check_tip_speed(
        rotor.omega_rad_s, args.radius, atm.speed_of_sound_m_s, axial_m_s=args.climb_rate
    )
    w = np.array([0.0, 0.0, -args.climb_rate])  # the air relative to the hub
    # the section Mach numbers enter the polar (Prandtl-Glauert on the parametric polar)
    opts = dict(n_elements=args.elements, speed_of_sound_m_s=atm.speed_of_sound_m_s)
    if args.thrust is not None:
        sol = solve_rotor_for_thrust(rotor, args.thrust, w, atm.density_kg_m3, polars, **opts)
    else:
        sol = solve_rotor(rotor, w, atm.density_kg_m3, polars, **opts)
    harmonics = args.blades * np.arange(1, args.bpf_harmonics + 1)
    spec = harmonic_spectra(
        rotor_sources(sol.rotor, sol.loads),
        observers,
        harmonics,
        atm.density_kg_m3,
        atm.speed_of_sound_m_s,
        medium_velocity_m_s=w,  # climbing: the air streams down through the rotor
    )
    spl = harmonic_spl_db(spec)
    oaspl = oaspl_db(spec)
    area = np.pi * args.radius**2
    fm = (
        (max(sol.thrust_n, 0.0) ** 1.5 / np.sqrt(2 * atm.density_kg_m3 * area) / sol.power_w)
        if sol.power_w > 0 and args.climb_rate == 0
        else None
    )
    payload = {
        "thrust_n": sol.thrust_n,
        "torque_nm": sol.torque_nm,
        "power_w": sol.power_w,
        "collective_deg": float(np.degrees(sol.rotor.collective_rad)),
        "pitch_075_deg": float(
            np.degrees(sol.rotor.collective_rad + blade.twist_at(0.75 * args.radius))
        ),
        "target_thrust_n": args.thrust,
        "figure_of_merit": fm,
        "mean_induced_velocity_m_s": sol.mean_induced_velocity_m_s,
        "max_alpha_deg": float(np.degrees(sol.max_alpha_rad)),
        "stalled": bool(sol.stalled),
        "bpf_hz": float(args.blades * args.rpm / 60.0),
        "observers": [
            {
                "x_m": float(o[0]),
                "y_m": float(o[1]),
                "z_m": float(o[2]),
                "harmonic_spl_db": [float(v) for v in row],
                "oaspl_db": float(oa),
            }
            for o, row, oa in zip(observers, spl, oaspl, strict=False)
        ],
        "meta": {
            "engine_version": __version__,
            "model": "bemt",
            "n_blades": args.blades,
            "rpm": args.rpm,
            "radius_m": args.radius,
            "hub_radius_m": args.hub_radius,
            "climb_rate_m_s": args.climb_rate,
            "n_elements": args.elements,
            "polar": args.polar or "parametric",
            "compressibility": "none (table polar)"
            if args.polar
            else "Prandtl-Glauert up to the drag-divergence Mach number",
            "atmosphere": atmosphere_json(atm),
        },
    }
    print(
        f"thrust {sol.thrust_n:.4g} N, torque {sol.torque_nm:.4g} N m, power "
        f"{sol.power_w:.4g} W, collective {payload['collective_deg']:.3f} deg"
        + (f", FM {fm:.3f}" if fm else "")
        + (" (STALLED)" if sol.stalled else "")
    )
    print(f"{'x_m':>8} {'y_m':>8} {'z_m':>8} {'oaspl_db':>9}  BPF1..BPF{args.bpf_harmonics} [dB]")
    for o in payload["observers"]:
        print(
            f"{o['x_m']:>8.3f} {o['y_m']:>8.3f} {o['z_m']:>8.3f} {o['oaspl_db']:>9.1f}  "
            + " ".join(f"{v:.1f}" for v in o["harmonic_spl_db"][:6])
        )
    if args.json_path:
        write_json(args.json_path, payload)
    return 0
