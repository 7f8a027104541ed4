"""Optimiser benchmark on the paper's hover problem (analytic model, issue 4).

For each preset, hover sector and seed it measures how many objective evaluations each method
needs to come within 0.5 dB of the reference optimum (the best of several ``direct`` runs of
at least 20,000 evaluations each), and the gap left at the end of the budget:

* ``sbo`` (surrogate), ``rcga`` (paper 3.2.2), ``random`` search, and Optuna's TPE sampler as a
  peer (bench-only dependency, ``pip install optuna``; skipped when missing), all at the same
  budget per preset;
* the average sector reduction against the paper's verified figures (8.6 dB quadrotor,
  9.1 dB hexarotor, Table 4), for the reference optimum and for sbo.

Targets (issue 4): sbo median <= 50 evaluations (quadrotor); hexarotor median gap <= 0.75 dB
after 150 evaluations.

    PYTHONPATH=. python bench/optimizer.py            # full: 9 sectors x 5 seeds, both presets
    PYTHONPATH=. python bench/optimizer.py --quick    # 2 sectors x 2 seeds, short references
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from engine.case import compute_field, paper_case
from optimizer import minimize
from studies.sector import SectorProblem

PAPER_MEAN_REDUCTION_DB = {"quadrotor": 8.6, "hexarotor": 9.1}
WITHIN_DB = 0.5


def evals_to_within(trace, target):
    """1-based index of the first evaluation whose running best is <= target (None if never)."""
    hit = np.flatnonzero(np.asarray(trace) <= target)
    return int(hit[0]) + 1 if hit.size else None


def run_tpe(problem, budget, seed):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    half = problem.period_deg / 2
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=seed))

    def objective(trial):
        x = np.array([trial.suggest_float(f"x{i}", -half, half) for i in range(problem.n_vars)])
        return float(problem.objective_batch(x[None, :])[0])

    study.optimize(objective, n_trials=budget)
    return np.minimum.accumulate([t.value for t in study.trials])


def run_method(problem, method, budget, seed):
    if method == "tpe":
        return run_tpe(problem, budget, seed)
    res = minimize(
        fun_batch=problem.objective_batch,
        n_vars=problem.n_vars,
        period_deg=problem.period_deg,
        method=method,
        budget=budget,
        seed=seed,
    )
    return res.history.best_so_far


def median_or_more(values, budget):
    """Median of evaluation counts where unreached runs count as > budget."""
    v = np.array([math.inf if x is None else x for x in values], dtype=float)
    m = float(np.median(v))
    return f"> {budget}" if math.isinf(m) else f"{m:.0f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", default="quadrotor,hexarotor")
    ap.add_argument(
        "--sectors",
        default="all",
        help="'all' (the nine hover sectors) or comma-separated indices 0..8",
    )
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--methods", default="sbo,rcga,random,tpe")
    ap.add_argument("--budget-quadrotor", type=int, default=100)
    ap.add_argument("--budget-hexarotor", type=int, default=150)
    ap.add_argument("--reference-runs", type=int, default=3)
    ap.add_argument("--reference-evals", type=int, default=20000)
    ap.add_argument(
        "--quick",
        action="store_true",
        help="sectors 0,4; 2 seeds; 1 reference run of 5000 evaluations",
    )
    args = ap.parse_args(argv)
    if args.quick:
        args.sectors, args.seeds, args.reference_runs, args.reference_evals = "0,4", 2, 1, 5000
    methods = [m for m in args.methods.split(",") if m]
    if "tpe" in methods:
        try:
            import optuna  # noqa: F401
        except ImportError:
            print("optuna not installed: skipping TPE (pip install optuna)")
            methods.remove("tpe")
    seeds = list(range(args.seeds))
    print(
        f"optimiser benchmark: analytic hover model, within {WITHIN_DB} dB of the best of "
        f"{args.reference_runs} direct runs x {args.reference_evals} evaluations; "
        f"seeds {seeds}; methods {methods}"
    )
    summary = {}
    for preset in args.presets.split(","):
        budget = args.budget_quadrotor if preset == "quadrotor" else args.budget_hexarotor
        field = compute_field(paper_case(preset, "hover"))
        sectors = list(field.sectors)
        idx = (
            range(len(sectors))
            if args.sectors == "all"
            else [int(i) for i in args.sectors.split(",")]
        )
        print(f"\n== {preset}: {len(idx)} sectors, budget {budget} evaluations per run ==")
        print(
            f"{'sector':<14} {'unsync dB':>9} {'ref dB':>8} {'ref red':>8} {'ref s':>6}  "
            + "  ".join(f"{m + ' evals/gap':>18}" for m in methods)
        )
        stats = {m: {"evals": [], "gap": [], "red": [], "time": []} for m in methods}
        ref_red = []
        for i in idx:
            sector = sectors[i]
            prob = SectorProblem(field, sector)
            unsync = float(np.mean(prob.unsync_inside_db))
            t0 = time.perf_counter()
            ref = min(
                minimize(
                    fun_batch=prob.objective_batch,
                    n_vars=prob.n_vars,
                    period_deg=prob.period_deg,
                    method="direct",
                    budget=args.reference_evals,
                    seed=100 + r,
                    options={"tol": 0.0},
                ).fun
                for r in range(args.reference_runs)
            )
            t_ref = time.perf_counter() - t0
            ref_red.append(unsync - ref)
            cells = []
            for m in methods:
                ev, gp = [], []
                for s in seeds:
                    t1 = time.perf_counter()
                    trace = run_method(prob, m, budget, s)
                    stats[m]["time"].append(time.perf_counter() - t1)
                    ev.append(evals_to_within(trace, ref + WITHIN_DB))
                    gp.append(float(trace[-1] - ref))
                    stats[m]["red"].append(unsync - float(trace[-1]))
                stats[m]["evals"] += ev
                stats[m]["gap"] += gp
                cells.append(f"{median_or_more(ev, budget):>8} / {np.median(gp):5.2f} dB")
            print(
                f"{sector.label:<14} {unsync:>9.2f} {ref:>8.2f} {unsync - ref:>8.2f} "
                f"{t_ref:>6.1f}  " + "  ".join(f"{c:>18}" for c in cells),
                flush=True,
            )
        print(f"\n{preset} summary over {len(idx)} sectors x {len(seeds)} seeds (budget {budget}):")
        print(
            f"{'method':<8} {'median evals to 0.5 dB':>22} {'reached':>9} "
            f"{'median gap dB':>13} {'max gap dB':>10} {'mean reduction dB':>17} "
            f"{'s / run':>8}"
        )
        for m in methods:
            st = stats[m]
            reached = sum(e is not None for e in st["evals"])
            print(
                f"{m:<8} {median_or_more(st['evals'], budget):>22} "
                f"{reached:>4}/{len(st['evals']):<4} {np.median(st['gap']):>13.2f} "
                f"{np.max(st['gap']):>10.2f} {np.mean(st['red']):>17.2f} "
                f"{np.mean(st['time']):>8.2f}"
            )
        paper = PAPER_MEAN_REDUCTION_DB[preset]
        print(
            f"mean sector reduction: reference optimum {np.mean(ref_red):.2f} dB, "
            + (f"sbo {np.mean(stats['sbo']['red']):.2f} dB, " if "sbo" in stats else "")
            + f"paper {paper:.1f} dB (target >= {paper:.1f})"
        )
        summary[preset] = (stats, ref_red, budget)
    print("\ntargets:")
    if "quadrotor" in summary and "sbo" in summary["quadrotor"][0]:
        st, ref_red, b = summary["quadrotor"]
        v = np.array([math.inf if e is None else e for e in st["sbo"]["evals"]], float)
        med = float(np.median(v))
        print(
            f"  sbo quadrotor median evaluations to 0.5 dB: {median_or_more(st['sbo']['evals'], b)}"
            f" (target <= 50): {'PASS' if med <= 50 else 'FAIL'}"
        )
    if "hexarotor" in summary and "sbo" in summary["hexarotor"][0]:
        st, ref_red, b = summary["hexarotor"]
        g = float(np.median(st["sbo"]["gap"]))
        print(
            f"  sbo hexarotor median gap after {b} evaluations: {g:.3f} dB "
            f"(target <= 0.75): {'PASS' if g <= 0.75 and b <= 150 else 'FAIL'}"
        )
    for preset, (st, ref_red, _b) in summary.items():
        paper = PAPER_MEAN_REDUCTION_DB[preset]
        for name, red in [("reference", np.mean(ref_red))] + (
            [("sbo", np.mean(st["sbo"]["red"]))] if "sbo" in st else []
        ):
            print(
                f"  {preset} mean reduction ({name}): {red:.2f} dB (paper {paper:.1f}): "
                f"{'PASS' if red >= paper else 'FAIL'}"
            )


if __name__ == "__main__":
    main()
