"""``rotorphase verify``: full-interaction verification of a phase vector.

Runs the blade-element trim, the time-marching lifting-line / vortex-wake simulation of the
whole vehicle with the phases set (trim corrected with interaction), and the acoustics of its
last revolution, beside the fast path's prediction for the same phases. Progress goes to
stderr; the JSON keys are documented in docs/interaction.md.
"""

from __future__ import annotations

import sys

import numpy as np

from engine.interaction.settings import InteractionSettings
from studies.verification import run_full_interaction

from . import CliError
from .common import (
    add_case_arguments,
    add_executor_arguments,
    add_output_arguments,
    case_from_args,
    executor_from_args,
    finite_float,
    parse_phases_deg,
    write_bytes,
    write_json,
)


def register(sub) -> None:
    p = sub.add_parser("verify", help="verify a phase vector with the full-interaction model")
    add_case_arguments(p, model=False, propagation=False)
    add_executor_arguments(p, concurrency=False)
    p.add_argument(
        "--phases",
        required=True,
        help="phase vector Delta Psi in degrees, one per rotor, rotor 1 first",
    )
    p.add_argument(
        "--model",
        choices=("fast", "frozen"),
        default="fast",
        help="the prediction the full model checks: fast (the fast path, always shown) or "
        "also frozen (the frozen model of one more simulation at zero phases, same settings)",
    )
    p.add_argument(
        "--revolutions",
        type=int,
        default=12,
        help="at most this many revolutions to develop the wake; it stops earlier once the "
        "sector means are periodic (default 12)",
    )
    p.add_argument(
        "--time-step-deg",
        type=finite_float,
        default=None,
        help="rotation per time step [deg] (default 6 in hover, 2 in level flight)",
    )
    p.add_argument("--elements", type=int, default=16, help="spanwise elements per blade")
    p.add_argument(
        "--trim-iterations",
        type=int,
        default=4,
        help="Broyden trim iterations with interaction (0 = keep the blade-element "
        "trim; default 4)",
    )
    p.add_argument(
        "--target",
        default=None,
        help="target sector as AZMIN,AZMAX (or AZMIN:AZMAX) in degrees, or a label of the "
        "paper's set (front, port, starboard in level flight; default: the first sector)",
    )
    add_output_arguments(
        p,
        json_path="write the result as JSON",
        png_path="write the full-model footprint as PNG",
    )
    p.set_defaults(handler=run)


def _print_progress(fraction: float, message: str) -> None:
    print(f"[{100 * fraction:3.0f} %] {message}", file=sys.stderr, flush=True)


def _frozen_prediction(args, case, phases, check) -> dict:
    """The frozen model's sector means at ``phases`` (one more simulation, at zero phases, with
    the same settings), beside the full model's: the ``frozen`` key of the JSON."""
    from dataclasses import replace

    from studies.footprint import footprint
    from studies.frozen import frozen_case_field
    from studies.multifidelity import SimulationSettings

    sim = SimulationSettings(args.revolutions, args.time_step_deg, args.trim_iterations)
    print("verify: the frozen model's simulation at zero phases", file=sys.stderr, flush=True)
    ex = executor_from_args(args)
    try:
        field = frozen_case_field(replace(case, model="frozen"), sim, None, ex, _print_progress)
    finally:
        ex.close()
    fp = footprint(field, phases, sectors=[c.full.sector for c in check.sectors])
    return {
        "frozen_from": fp.meta["frozen_from"],
        "frozen_phase_distance_deg": fp.meta["frozen_phase_distance_deg"],
        "sectors": [
            {
                "label": f.sector.label,
                "frozen_synchronized_mean_db": f.synchronized_mean_db,
                "frozen_unsynchronized_mean_db": f.unsynchronized_mean_db,
                "synchronized_difference_db": c.full.synchronized_mean_db - f.synchronized_mean_db,
            }
            for f, c in zip(fp.sectors, check.sectors, strict=True)
        ],
    }


def run(args) -> int:
    if args.revolutions < 1:
        raise CliError("--revolutions must be >= 1")
    if args.trim_iterations < 0:
        raise CliError("--trim-iterations must be >= 0")
    if args.elements < 16:
        raise CliError("--elements must be >= 16")
    if args.model == "frozen" and args.elements != 16:
        raise CliError("--model frozen simulates with 16 elements; leave --elements out")
    case = case_from_args(args, model="fast")
    phases = parse_phases_deg(args.phases, case.vehicle.n_rotors)
    target = None
    if args.target:
        from engine.observers import Sector

        named = [s for s in case.sectors if s.label and s.label == args.target]
        if named:
            target = named[0]
        else:
            try:
                lo, hi = (float(v) for v in args.target.replace(":", ",").split(","))
            except ValueError:
                labels = ", ".join(s.label for s in case.sectors if s.label)
                raise CliError(
                    f"--target must be AZMIN,AZMAX in degrees or one of {labels}, "
                    f"got {args.target!r}"
                ) from None
            r_max = case.sectors[0].r_max_m if case.sectors else np.inf
            target = Sector.from_degrees(lo, hi, r_max_m=r_max)
    try:
        settings = InteractionSettings(
            n_elements=args.elements,
            n_revolutions=args.revolutions,
            time_step_deg=args.time_step_deg,
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    print(
        f"verify: {case.vehicle.name}, {args.flight}, {case.plane.n_points} observers, "
        f"{args.revolutions} revolutions",
        file=sys.stderr,
        flush=True,
    )
    from studies.executor import ExecutorLost

    # one task: in this process (progress per revolution), or on the Dask cluster
    try:
        check = run_full_interaction(
            executor_from_args(args),
            case,
            phases,
            target=target,
            settings=settings,
            trim_iterations=args.trim_iterations,
            on_progress=_print_progress,
        )
        frozen = _frozen_prediction(args, case, phases, check) if args.model == "frozen" else None
    except ExecutorLost as exc:
        raise CliError(str(exc)) from None
    out = check.to_json()
    if frozen is not None:
        out["frozen"] = frozen
    print(
        f"{case.vehicle.name}, {args.flight}, phases "
        + ", ".join(f"{v:.1f}" for v in np.degrees(phases))
        + " deg"
    )
    print(
        f"{'sector [deg]':<16} {'full sync':>10} {'full unsync':>12} {'fast sync':>10} "
        f"{'fast unsync':>12} {'diff':>6}"
    )
    for s in out["sectors"]:
        print(
            f"{s['label']:<16} {s['full_synchronized_mean_db']:>10.1f} "
            f"{s['full_unsynchronized_mean_db']:>12.1f} {s['fast_synchronized_mean_db']:>10.1f} "
            f"{s['fast_unsynchronized_mean_db']:>12.1f} {s['synchronized_difference_db']:>6.1f}"
        )
    if frozen is not None:
        print(
            f"frozen model (simulated at 0 phases; these phases are "
            f"{frozen['frozen_phase_distance_deg']:.1f} deg away):"
        )
        print(f"{'sector [deg]':<16} {'frozen sync':>11} {'full - frozen':>14}")
        for s in frozen["sectors"]:
            print(
                f"{s['label']:<16} {s['frozen_synchronized_mean_db']:>11.1f} "
                f"{s['synchronized_difference_db']:>14.2f}"
            )
    print(f"{'rotor':<6} {'thrust N':>10} {'fast N':>10} {'power W':>10} {'fast W':>10}")
    for i, r in enumerate(out["rotors"], 1):
        print(
            f"{i:<6} {r['thrust_n']:>10.1f} {r['fast_thrust_n']:>10.1f} {r['power_w']:>10.0f} "
            f"{r['fast_power_w']:>10.0f}"
        )
    t = out["trim"]
    print(
        f"trim with interaction: {'converged' if t['converged'] else 'NOT converged'} "
        f"after {t['iterations']} iterations; residuals "
        + ", ".join(f"{k} {v:.1f}" for k, v in t["residuals"].items())
    )
    print(
        f"wall time {out['meta']['wall_time_s']:.1f} s (aero {out['meta']['aero_time_s']:.1f} s,"
        f" acoustics {out['meta']['acoustics_time_s']:.1f} s)"
    )
    if args.json_path:
        write_json(args.json_path, out)
    if args.png_path:
        from studies.render import footprint_png

        png = footprint_png(
            check.footprint, title="full interaction, synchronised", outline_sectors=True
        )
        write_bytes(args.png_path, png)
    return 0
