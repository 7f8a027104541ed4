"""Benchmark of the full-interaction model (issue 6).

    PYTHONPATH=. python bench/interaction.py [--case ff|hover|both|none] [--paper]
        [--paper-presets quadrotor,hexarotor] [--revolutions 12] [--grid-spacing M]

Prints, for the hexarotor at its blade-element trim with the phases set:
* forward flight (28.33 m/s, 2-deg steps, 12 revolutions, wake cut 2 D behind the vehicle) and
  hover (6-deg steps, 12 revolutions, wake kept whole): wall time split into trim,
  aerodynamics and acoustics (paper plane), against the targets 10 min and 5 min;
* the Biot-Savart kernel's cost per target-segment pair, numba against the chunked numpy
  reference in the same run (the ratio is the speed-up);
* peak resident memory of the process.

``--paper`` adds the paper's verified results (average reductions over the sector sets with
phases optimised on the fast path, paper 8.6 / 9.1 dB hover, 9.6 / 8.4 dB forward flight for
quadrotor / hexarotor). That is one full simulation per sector (24 runs): hours on 2 cores.
The phases come from the project's optimiser on the fast path (``studies.sector.
optimize_sector``, sbo, 150 evaluations).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np

from engine.aero.trim import trim
from engine.case import compute_field, paper_case
from engine.interaction import biot_savart as bs
from engine.interaction.acoustics import (
    interaction_spectra,
    synchronized_spl_db,
    unsynchronized_spl_db,
)
from engine.interaction.settings import InteractionSettings
from engine.interaction.simulation import Simulation
from studies.footprint import sector_levels
from studies.sector import optimize_sector
from studies.verification import full_interaction

PAPER_REDUCTION_DB = {
    ("quadrotor", "hover"): 8.6,
    ("hexarotor", "hover"): 9.1,
    ("quadrotor", "level"): 9.6,
    ("hexarotor", "level"): 8.4,
}


def kernel_figures():
    rng = np.random.default_rng(0)
    m, n = 192, 20000
    x = rng.normal(size=(m, 3))
    a = rng.normal(size=(n, 3))
    b = a + 0.1 * rng.normal(size=(n, 3))
    g = rng.normal(size=n)
    out = {}
    for backend in ("numpy",) + (("numba",) if bs.HAVE_NUMBA else ()):
        bs.induced_velocity(x[:2], a[:4], b[:4], g[:4], 0.1, backend=backend)
        t = time.perf_counter()
        bs.induced_velocity(x, a, b, g, 0.1, backend=backend)
        out[backend] = (time.perf_counter() - t) / (m * n) * 1e9
    print(
        f"Biot-Savart kernel: numpy {out['numpy']:.1f} ns/pair"
        + (
            f", numba {out['numba']:.1f} ns/pair (x{out['numpy'] / out['numba']:.1f})"
            if "numba" in out
            else ", numba not installed"
        )
    )


def timed_case(preset, flight_mode, revolutions, grid_spacing):
    case = paper_case(preset, flight_mode, model="fast", grid_spacing_m=grid_spacing)
    t0 = time.perf_counter()
    c0 = time.process_time()
    be = trim(case.vehicle, case.flight)
    t_trim = time.perf_counter() - t0
    print(
        f"  blade-element trim {be.status} in {t_trim:.1f} s: pitch "
        f"{np.degrees(be.pitch_rad):.2f} deg",
        flush=True,
    )
    phases = np.zeros(case.vehicle.n_rotors)
    settings = InteractionSettings(n_revolutions=revolutions)
    sim = Simulation(
        be.vehicle.with_phases(phases),
        case.flight,
        be.pitch_rad,
        be.roll_rad,
        settings,
        on_progress=lambda _f, m: print(m, file=sys.stderr, flush=True),
    )
    sim.advance(revolutions)
    res = sim.result()
    t1 = time.perf_counter()
    obs = case.plane.points_m
    full = interaction_spectra(
        res, res.hubs_m, res.directions, obs, case.flight, case.n_harmonics, case.vehicle.n_blades
    )
    levels = [
        sector_levels(s, obs, synchronized_spl_db(full), unsynchronized_spl_db(full))
        for s in case.sectors
    ]
    sync = [lv.synchronized_mean_db for lv in levels]
    unsync = [lv.unsynchronized_mean_db for lv in levels]
    t_ac = time.perf_counter() - t1
    cpu = time.process_time() - c0
    target = 600.0 if flight_mode == "level" else 300.0
    total = t_trim + res.wall_time_s + t_ac
    print(
        f"{preset} {flight_mode}: {res.step_deg:g}-deg steps, {revolutions} revolutions, "
        f"{obs.shape[0]} observers, {case.n_harmonics} harmonics"
    )
    print(
        f"  wall time {total:.1f} s (target {target:.0f} s, ratio {total / target:.2f}): "
        f"trim {t_trim:.1f} s, aerodynamics {res.wall_time_s:.1f} s, acoustics {t_ac:.1f} s; "
        f"process CPU time {cpu:.1f} s (the machine is shared: wall > CPU when loaded)"
    )
    print(
        f"  circulation iterations max {res.iterations_max}, unconverged steps "
        f"{res.unconverged_steps}; wake rows per rotor at the end {res.meta['wake_rows_final']}"
    )
    print(
        f"  thrust per rotor [N]: {np.round(res.thrust_n, 1).tolist()} "
        f"(blade-element {np.round([s.thrust_n for s in be.rotors], 1).tolist()})"
    )
    print(
        f"  zero-phase sector means [dB]: synchronised {np.round(sync, 1).tolist()}, "
        f"unsynchronised {np.round(unsync, 1).tolist()}"
    )


def paper_results(revolutions, grid_spacing, presets=("quadrotor", "hexarotor")):
    for (preset, mode), paper in PAPER_REDUCTION_DB.items():
        if preset not in presets:
            continue
        case = paper_case(preset, mode, model="fast", grid_spacing_m=grid_spacing)
        field = compute_field(case)
        reductions = []
        for sector in case.sectors:
            row = optimize_sector(
                field, sector, method="sbo", budget=150, seed=0, include_history=False
            )
            ph = np.radians(row["phases_deg"])
            check = full_interaction(
                case,
                ph,
                target=sector,
                settings=InteractionSettings(n_revolutions=revolutions),
            )
            reductions.append(check.target.full.reduction_db)
            print(
                f"  {preset} {mode} sector {sector.label}: full-model reduction "
                f"{reductions[-1]:.1f} dB (fast {check.target.fast.reduction_db:.1f} dB)",
                flush=True,
            )
        print(
            f"{preset} {mode}: average verified reduction {np.mean(reductions):.1f} dB "
            f"(paper {paper:.1f} dB)",
            flush=True,
        )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", choices=["ff", "hover", "both", "none"], default="both")
    p.add_argument("--revolutions", type=int, default=12)
    p.add_argument("--grid-spacing", type=float, default=None)
    p.add_argument("--paper", action="store_true")
    p.add_argument(
        "--paper-presets", default="quadrotor,hexarotor", help="comma-separated presets for --paper"
    )
    args = p.parse_args(argv)
    kernel_figures()
    if args.case in ("ff", "both"):
        timed_case("hexarotor", "level", args.revolutions, args.grid_spacing)
    if args.case in ("hover", "both"):
        timed_case("hexarotor", "hover", args.revolutions, args.grid_spacing)
    if args.paper:
        paper_results(args.revolutions, args.grid_spacing, args.paper_presets.split(","))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak resident memory {peak:.0f} MB")


if __name__ == "__main__":
    sys.exit(main())
