"""Benchmark of the full-interaction model.

    python bench/bench_interaction.py [--case ff|hover|both|none] [--paper] [--speedup all [--scale reduced|paper]]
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


SPEEDUP_CASES = {
    # name: (preset, flight, phases [deg])
    "hexarotor-level": ("hexarotor", "level", [0, 30, -60, 45, 10, -20]),
    "hexarotor-hover": ("hexarotor", "hover", [0, 30, -60, 45, 10, -20]),
    "quadrotor-level": ("quadrotor", "level", [0, 45, -30, 60]),
}
#: The reduced scale: time steps 3x the paper's (6 deg in level flight, 18 deg in hover would be
#: too coarse, so 12), coarser observer grids; 12 revolutions and 4 trim iterations as the paper.
REDUCED = {"level": (6.0, 30.0), "hover": (12.0, 10.0)}


def warm_up() -> None:
    """Compile (or load) the numba kernels before anything is timed: one cheap verification
    of each code path, so neither side of the speed-up table pays for the compilation."""
    case = paper_case("quadrotor", "hover", model="fast", grid_spacing_m=100.0, n_harmonics=2)
    for settings in (
        InteractionSettings.fixed_march(time_step_deg=30, n_revolutions=2),
        InteractionSettings(time_step_deg=30, n_revolutions=3, min_revolutions=2),
    ):
        full_interaction(case, np.zeros(4), settings=settings, trim_iterations=1)


def speedup_case(name: str, scale: str) -> None:
    """The full-interaction check at the earlier settings (fixed 12 revolutions, then the trim) against the
    current defaults (far-wake tier, convergence monitor, trim during the development), same
    case, same phases, same process; prints one table row and the differences."""
    import os

    preset, mode, phases_deg = SPEEDUP_CASES[name]
    step, grid = REDUCED[mode] if scale == "reduced" else (None, None)
    case = paper_case(preset, mode, model="fast", grid_spacing_m=grid)
    phases = np.radians(phases_deg)
    rows = {}
    for label, settings in (
        ("old", InteractionSettings.fixed_march(time_step_deg=step)),
        ("new", InteractionSettings(time_step_deg=step)),
    ):
        load0 = os.getloadavg()[0]
        t0, c0 = time.perf_counter(), time.process_time()
        out = full_interaction(case, phases, settings=settings, trim_iterations=4).to_json()
        out["meta"]["cpu_time_s"] = time.process_time() - c0
        rows[label] = (time.perf_counter() - t0, out, load0, os.getloadavg()[0])
    (t_old, o_old, l0, l1), (t_new, o_new, l2, l3) = rows["old"], rows["new"]
    d_db = max(
        abs(a[k] - b[k])
        for a, b in zip(o_old["sectors"], o_new["sectors"], strict=True)
        for k in ("full_synchronized_mean_db", "full_unsynchronized_mean_db")
    )
    d_t = max(
        abs(b["thrust_n"] / a["thrust_n"] - 1)
        for a, b in zip(o_old["rotors"], o_new["rotors"], strict=True)
    )
    m_old, m_new = o_old["meta"], o_new["meta"]
    print(
        f"{name:<16} {m_old['settings']['time_step_deg']:>4g} deg {case.plane.n_points:>6} obs | "
        f"old {t_old:7.1f} s ({m_old['settings']['revolutions_marched']:>2} rev) | "
        f"new {t_new:7.1f} s ({m_new['settings']['revolutions_marched']:>2} rev, monitor "
        f"{m_new['monitor_time_s']:.1f} s) | speed-up x{t_old / t_new:.2f} | "
        f"max |d sector mean| {d_db:.3f} dB | max |d thrust| {100 * d_t:.2f} % | "
        f"load {l0:.1f}/{l1:.1f} -> {l2:.1f}/{l3:.1f}",
        flush=True,
    )
    split = {
        label: (
            f"aerodynamics {m['aero_time_s']:.1f} s, acoustics {m['acoustics_time_s']:.1f} s, "
            f"process CPU {m['cpu_time_s']:.1f} s"
        )
        for label, m in (("old", m_old), ("new", m_new))
    }
    print(
        f"  old: {split['old']}; new: {split['new']}; CPU-time ratio "
        f"x{m_old['cpu_time_s'] / m_new['cpu_time_s']:.2f}",
        flush=True,
    )
    print(
        f"  sync means old {[round(x['full_synchronized_mean_db'], 2) for x in o_old['sectors']]}"
        f"\n  sync means new {[round(x['full_synchronized_mean_db'], 2) for x in o_new['sectors']]}"
        f"\n  convergence history [dB] {np.round(m_new['convergence_history_db'], 3).tolist()}",
        flush=True,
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
    p.add_argument(
        "--speedup",
        default=None,
        help="comma-separated cases of the old-against-new settings table "
        f"({', '.join(SPEEDUP_CASES)}), or 'all'",
    )
    p.add_argument(
        "--scale",
        choices=["reduced", "paper"],
        default="reduced",
        help="--speedup at the paper's time steps and grids, or the reduced ones (default)",
    )
    args = p.parse_args(argv)
    if args.speedup:
        import os

        names = list(SPEEDUP_CASES) if args.speedup == "all" else args.speedup.split(",")
        print(f"load average at start {os.getloadavg()}; scale {args.scale}", flush=True)
        warm_up()
        for name in names:
            speedup_case(name, args.scale)
        return 0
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
