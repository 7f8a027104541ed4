"""Verified reductions: phases optimised on the full-interaction model (mfsbo) against
fast-path phases (sbo), both checked by the full model at the same settings, in one run.

    OPENBLAS_NUM_THREADS=1 python bench/bench_verified.py [--cases quad-level,quad-hover]
        [--full-budget 16] [--batch-size 2] [--revolutions 6] [--time-step-deg 6]
        [--trim-iterations 1] [--compare-low quad-level:port]

For each case and sector:

* ``sbo``: 150 fast-path evaluations (seed 0), then one full simulation of its phases;
* ``mfsbo``: ``--full-budget`` full simulations (batches of ``--batch-size`` in parallel
  processes), low fidelity the frozen-interaction superposition; ``--compare-low
  CASE:SECTOR`` runs it again with each low fidelity (frozen, plain fast path) at the end,
  printing the best value after each batch.

Goals (issue): quadrotor level flight at 28.33 m/s, front/port/starboard: mfsbo +2 dB over
sbo on average and at least the paper's 9.6 dB mean; quadrotor hover -20..20: mfsbo loses
at most 0.3 dB against sbo.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from engine.case import compute_field, paper_case
from engine.observers import Sector
from studies.multifidelity import SimulationSettings, optimize_sector_full, verify_row
from studies.sector import optimize_sector

CASES = {
    "quad-level": ("quadrotor", "level", ("front", "port", "starboard")),
    "quad-hover": ("quadrotor", "hover", ("-20 to 20",)),
    "hex-level": ("hexarotor", "level", ("front", "port", "starboard")),
}


def trace(row, q) -> str:
    """After each batch of full evaluations, the verified reduction of the best point so far
    by the objective (the lowest synchronised sector mean: the point the row would report)."""
    h = row["history"]
    fun = np.array(h["fun"])
    red = np.array(h["full_unsynchronized_mean_db"]) - fun
    best = [red[int(np.argmin(fun[:k]))] for k in range(q, len(fun) + 1, q)]
    return "reduction of the best point after each batch [dB] " + str(np.round(best, 2).tolist())


def load() -> str:
    return " ".join(f"{v:.1f}" for v in os.getloadavg())


def run_case(name, args, sim):
    preset, mode, labels = CASES[name]
    case = paper_case(preset, mode, model="fast")
    field = compute_field(case)
    sectors = {s.label: s for s in case.sectors}
    if mode == "hover" and "-20 to 20" not in sectors:
        sectors["-20 to 20"] = Sector.from_degrees(-20, 20)
    gains, sbo_v, mf_v = [], [], []
    for label in labels:
        if args.sectors and label not in args.sectors:
            continue
        sec = sectors[label]
        t0 = time.perf_counter()
        row = optimize_sector(field, sec, method="sbo", budget=150, seed=0, include_history=False)
        sbo = verify_row(field, sec, row, sim)
        t1 = time.perf_counter()
        mf = mfsbo(field, sec, args, sim)
        t2 = time.perf_counter()
        gain = mf["verified_reduction_db"] - sbo["verified_reduction_db"]
        gains.append(gain)
        sbo_v.append(sbo["verified_reduction_db"])
        mf_v.append(mf["verified_reduction_db"])
        print(
            f"  {preset} {mode} {label}: sbo fast-path {sbo['reduction_db']:.2f} dB, verified "
            f"{sbo['verified_reduction_db']:.2f} dB ({t1 - t0:.0f} s) | mfsbo verified "
            f"{mf['verified_reduction_db']:.2f} dB with {mf['full_evaluations']} full "
            f"evaluations ({t2 - t1:.0f} s; fast-path figure of its phases "
            f"{mf['reduction_db']:.2f} dB) | gain {gain:+.2f} dB | load {load()}",
            flush=True,
        )
        print(f"    mfsbo (low fidelity frozen): {trace(mf, args.batch_size)}", flush=True)
    print(
        f"{preset} {mode}: mean verified reduction sbo {np.mean(sbo_v):.2f} dB, mfsbo "
        f"{np.mean(mf_v):.2f} dB, mean gain {np.mean(gains):+.2f} dB",
        flush=True,
    )
    return gains, mf_v


def mfsbo(field, sector, args, sim, **kw):
    """mfsbo on the full model for one sector, at the command line's budget and batch size."""
    return optimize_sector_full(
        field,
        sector,
        full_budget=args.full_budget,
        batch_size=args.batch_size,
        seed=0,
        simulation=sim,
        **kw,
    )


def compare_low(name, label, args, sim):
    """The same mfsbo run with the plain fast path as low fidelity (the method choice)."""
    preset, mode, _ = CASES[name]
    case = paper_case(preset, mode, model="fast")
    field = compute_field(case)
    sec = {s.label: s for s in case.sectors}[label]
    out = {}
    for low in ("fast",):
        t0 = time.perf_counter()
        row = mfsbo(field, sec, args, sim, low_fidelity=low)
        out[low] = row
        print(
            f"  {preset} {mode} {label}, low fidelity {low}: verified reduction "
            f"{row['verified_reduction_db']:.2f} dB ({time.perf_counter() - t0:.0f} s); "
            f"{trace(row, args.batch_size)} | load {load()}",
            flush=True,
        )
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="quad-level,quad-hover")
    p.add_argument(
        "--sectors", default="", help="comma-separated labels: only these sectors of the cases"
    )
    p.add_argument("--full-budget", type=int, default=16)
    p.add_argument("--batch-size", type=int, default=2)
    p.add_argument("--revolutions", type=int, default=6)
    p.add_argument("--time-step-deg", type=float, default=6.0)
    p.add_argument("--trim-iterations", type=int, default=1)
    p.add_argument(
        "--compare-low",
        default="",
        help="comma-separated CASE:SECTOR (e.g. quad-level:port): mfsbo with each low fidelity",
    )
    args = p.parse_args(argv)
    args.compare_low = [s for s in args.compare_low.split(",") if s]
    args.sectors = [s for s in args.sectors.split(",") if s]
    sim = SimulationSettings(args.revolutions, args.time_step_deg, args.trim_iterations)
    print(
        f"simulation: {args.revolutions} revolutions, {args.time_step_deg:g}-deg steps, "
        f"{args.trim_iterations} trim iteration(s); mfsbo {args.full_budget} full evaluations "
        f"in batches of {args.batch_size}; load {load()}",
        flush=True,
    )
    t0 = time.perf_counter()
    for name in args.cases.split(","):
        gains, mf_v = run_case(name, args, sim)
        if name == "quad-level" and len(gains) == 3:
            ok = np.mean(gains) >= 2.0 and np.mean(mf_v) >= 9.6
            print(
                f"goal (+2 dB mean gain, >= 9.6 dB mean): {'met' if ok else 'MISSED'}", flush=True
            )
        if name == "quad-hover" and gains:
            ok = min(gains) >= -0.3
            print(f"goal (lose at most 0.3 dB): {'met' if ok else 'MISSED'}", flush=True)
    for spec in args.compare_low:
        name, label = spec.split(":")
        compare_low(name, label, args, sim)
    print(f"total {time.perf_counter() - t0:.0f} s; load {load()}")


if __name__ == "__main__":
    sys.exit(main())
