"""``rotorphase spectrum``: the one-third-octave spectrum at one observer, tonal, broadband and
total, for a phase vector and for the unsynchronised reference."""

from __future__ import annotations

import math

from studies.spectrum import observer_spectrum, spectrum_csv

from .common import (
    CliError,
    add_case_arguments,
    add_output_arguments,
    case_from_args,
    parse_phases_deg,
    write_bytes,
    write_json,
)


def register(sub) -> None:
    p = sub.add_parser(
        "spectrum", help="one-third-octave spectrum at one observer (tonal, broadband, total)"
    )
    add_case_arguments(p, model_default="fast")
    p.add_argument(
        "--observer",
        required=True,
        help="observer x,y,z [m] in the acoustic frame (x forward, y port, z up), e.g. 0,30,-25",
    )
    p.add_argument(
        "--phases",
        help="phase vector Delta Psi in degrees, one per rotor (default: all zero)",
    )
    add_output_arguments(
        p,
        json_path="write the spectrum as JSON",
        png_path="write the spectrum plot as PNG",
        csv_path="write the bands as CSV",
    )
    p.set_defaults(handler=run)


def _observer(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CliError(f"--observer must be three numbers x,y,z in metres, got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise CliError(f"--observer must be three finite numbers x,y,z in metres, got {text!r}")
    return values


def run(args) -> int:
    case = case_from_args(args)
    obs = _observer(args.observer)
    phases = parse_phases_deg(
        args.phases or ",".join(["0"] * case.vehicle.n_rotors), case.vehicle.n_rotors
    )
    doc = observer_spectrum(case, obs, phases)
    o = doc["overall_db"]
    unit = "dB(A)" if case.a_weighting else "dB"
    print(f"{case.vehicle.name}, {args.flight}, observer {obs} m [{unit}]")
    print(f"{'':<16} {'synchronized':>13} {'unsynchronized':>15}")
    print(f"{'tonal':<16} {o['tonal_synchronized']:>13.1f} {o['tonal_unsynchronized']:>15.1f}")
    print(f"{'broadband':<16} {o['broadband']:>13.1f} {o['broadband']:>15.1f}")
    print(f"{'total':<16} {o['total_synchronized']:>13.1f} {o['total_unsynchronized']:>15.1f}")
    if args.json_path:
        write_json(args.json_path, doc)
    if args.csv_path:
        write_bytes(args.csv_path, spectrum_csv(doc).encode())
    if args.png_path:
        from studies.render import spectrum_png

        title = (
            f"{case.vehicle.name} {args.flight}, observer ({', '.join(f'{v:g}' for v in obs)}) m"
        )
        write_bytes(args.png_path, spectrum_png(doc, title=title))
    return 0
