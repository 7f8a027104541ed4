"""``rotorphase trim``: trim a preset for hover, level flight or a steady climb/descent.

Prints the collectives and attitude, the residuals and each rotor's thrust and power; ``--json``
writes the stable keys documented in docs/aero.md. Exit code 0 when trimmed, 1 when the trim
did not converge, needs a collective outside 0..20 deg or leaves a rotor stalled (the result is
still printed and written, with ``converged``/``trimmed``/``status``), 2 for bad input.
"""

from __future__ import annotations

import numpy as np

from engine import __version__
from engine.aero.trim import TrimSettings, trim
from engine.flight import FlightCondition
from engine.presets import PRESETS, preset
from studies.meta import atmosphere_json

from . import CliError
from .common import add_output_arguments, finite_float, write_json


def register(sub) -> None:
    p = sub.add_parser("trim", help="trim a preset (collectives and attitude)")
    p.add_argument("--preset", default="quadrotor", help=f"one of: {', '.join(PRESETS)}")
    p.add_argument("--flight", default="hover", choices=["hover", "level", "climb"])
    p.add_argument(
        "--speed",
        type=finite_float,
        default=None,
        help="true airspeed [m/s] (default 28.33 in level flight, 0 otherwise)",
    )
    p.add_argument(
        "--climb-rate",
        type=finite_float,
        default=0.0,
        help="climb rate [m/s], negative for descent (flight 'climb')",
    )
    p.add_argument(
        "--altitude",
        type=finite_float,
        default=None,
        help="altitude [m] (default: the paper's 25 m in hover, 150 m otherwise)",
    )
    p.add_argument(
        "--isa-offset",
        type=finite_float,
        default=8.0,
        help="ISA temperature offset [K] (default +8, the paper's)",
    )
    p.add_argument("--mass", type=finite_float, default=None, help="override the vehicle mass [kg]")
    p.add_argument(
        "--dof",
        type=int,
        choices=[3, 6],
        default=None,
        help="3 or 6 degrees of freedom (default 6 in hover, 3 otherwise)",
    )
    add_output_arguments(p, json_path="write the trim result as JSON")
    p.set_defaults(handler=run)


def flight_from_args(mode: str, speed, climb_rate: float, altitude, isa_offset: float):
    """The FlightCondition the trim/rotor commands describe (paper defaults)."""
    if mode == "hover":
        if (speed or 0.0) != 0.0 or climb_rate != 0.0:
            raise CliError("hover has no airspeed or climb rate; use --flight level or climb")
        alt = 25.0 if altitude is None else altitude
        return FlightCondition(
            mode="hover",
            altitude_m=alt,
            isa_offset_k=isa_offset,
            height_above_ground_m=max(alt, 1e-3),
        )
    alt = 150.0 if altitude is None else altitude
    if speed is None:
        speed = 28.33 if mode == "level" else 0.0
    if speed < 0:
        raise CliError("--speed must be non-negative")
    if mode == "level" and climb_rate != 0.0:
        raise CliError("level flight has no climb rate; use --flight climb")
    return FlightCondition(
        mode=mode,
        airspeed_m_s=speed,
        climb_rate_m_s=climb_rate,
        altitude_m=alt,
        isa_offset_k=isa_offset,
        height_above_ground_m=max(alt, 1e-3),
    )


def trim_payload(result, vehicle) -> dict:
    """The JSON document of a trim result (keys documented in docs/aero.md)."""
    fl = result.flight
    return {
        "converged": bool(result.converged),
        "trimmed": bool(result.trimmed),
        "status": result.status,
        "message": result.message,
        "warnings": list(result.warnings),
        "iterations": int(result.iterations),
        "dof": int(result.dof),
        "preset": vehicle.name,
        "collectives_deg": [float(np.degrees(c)) for c in result.collectives_rad],
        "pitch_attitude_deg": float(np.degrees(result.pitch_rad)),
        "roll_attitude_deg": float(np.degrees(result.roll_rad)),
        "residuals": dict(result.residuals),
        "tolerances": {
            "force_n": result.tolerance_force_n,
            "moment_nm": result.tolerance_moment_nm,
        },
        "rotors": [
            {
                "index": i + 1,
                "direction": int(s.rotor.direction),
                "collective_deg": float(np.degrees(s.rotor.collective_rad)),
                "thrust_n": s.thrust_n,
                "torque_nm": s.torque_nm,
                "power_w": s.power_w,
                "h_force_n": s.h_force_n,
                "side_force_n": s.side_force_n,
                "roll_moment_nm": s.roll_moment_nm,
                "pitch_moment_nm": s.pitch_moment_nm,
                "mean_induced_velocity_m_s": s.mean_induced_velocity_m_s,
                "max_alpha_deg": float(np.degrees(s.max_alpha_rad)),
                "stalled_fraction": s.stalled_fraction,
                "stalled": bool(s.stalled),
            }
            for i, s in enumerate(result.rotors)
        ],
        "total_power_w": float(sum(s.power_w for s in result.rotors)),
        "flight": {
            "mode": fl.mode,
            "airspeed_m_s": fl.airspeed_m_s,
            "climb_rate_m_s": fl.climb_rate_m_s,
        },
        "meta": {
            "engine_version": __version__,
            "mass_kg": vehicle.mass_kg,
            "atmosphere": atmosphere_json(fl.atmosphere),
        },
    }


def run(args) -> int:
    if args.preset not in PRESETS:
        raise CliError(f"unknown preset {args.preset!r}; known: {', '.join(PRESETS)}")
    vehicle = preset(args.preset)
    if args.mass is not None:
        if args.mass <= 0:
            raise CliError("--mass must be positive")
        from dataclasses import replace

        vehicle = replace(vehicle, mass_kg=args.mass)
    flight = flight_from_args(
        args.flight, args.speed, args.climb_rate, args.altitude, args.isa_offset
    )
    result = trim(vehicle, flight, TrimSettings(dof=args.dof))
    payload = trim_payload(result, vehicle)
    print(
        f"{vehicle.name} {flight.mode} V={flight.airspeed_m_s:g} m/s "
        f"climb={flight.climb_rate_m_s:g} m/s: {result.status} ({result.message})"
    )
    print(
        f"pitch attitude {payload['pitch_attitude_deg']:+.3f} deg (nose-up positive), "
        f"roll {payload['roll_attitude_deg']:+.3f} deg"
    )
    res = result.residuals
    print(
        "residuals: "
        + ", ".join(f"{k}={v:+.3g}" for k, v in res.items())
        + f"  (tolerance {result.tolerance_force_n:.3g} N, "
        f"{result.tolerance_moment_nm:.3g} N m)"
    )
    print(
        f"{'rotor':>5} {'dir':>4} {'collective_deg':>14} {'thrust_n':>9} {'torque_nm':>9} "
        f"{'power_w':>9}"
    )
    for r in payload["rotors"]:
        print(
            f"{r['index']:>5} {'ccw' if r['direction'] > 0 else 'cw':>4} "
            f"{r['collective_deg']:>14.3f} {r['thrust_n']:>9.1f} {r['torque_nm']:>9.2f} "
            f"{r['power_w']:>9.0f}"
        )
    print(f"total power {payload['total_power_w'] / 1000:.2f} kW")
    for note in result.warnings:
        print(f"warning: {note}")
    if args.json_path:
        write_json(args.json_path, payload)
    return 0 if result.trimmed else 1
