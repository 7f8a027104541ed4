"""The basins of the black-box suite, and the basin each of sbo's runs ends in.

    OPENBLAS_NUM_THREADS=1 python bench/bench_basins.py            # all problems, 20 seeds
    python bench/bench_basins.py --problems octo --starts 100 --seeds 5

Two tables, in Markdown, against the best known value of each problem (the cached reference
of ``bench_optimizer.py --blackbox`` in ``var/bench_blackbox_references.json``, computed
here when missing, and every value found by this script):

1. **Census.** ``--starts`` L-BFGS-B descents on the true objective from uniform points
   (seed 1; the reference's own descents use seed 100): the share that ends within 0.5 dB and
   0.1 dB of the best known, the basins that 6 or more descents reach (gap to the best known
   in 0.1 dB bins, with their counts), and the median cost of one descent in evaluations.
2. **Final basins.** For the problems of ``--runs-on`` (default: the five that sbo misses),
   sbo with its defaults at budget 150 over seeds 0 .. ``--seeds`` - 1, then the same descent
   from its final point: how many runs are within 0.5 dB at 150 evaluations, and how many
   ended in a basin whose bottom is within 0.5 dB (docs/optimizer.md, issue 22 session 10).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from blackbox_suite import descend, suite

from optimizer import minimize

HARD = "analytic-hex-s0,analytic-hex-s4,fast-hex-level-s0,octo,compact-6"


def _load() -> str:
    return "load " + " ".join(f"{v:.1f}" for v in os.getloadavg())


def _reference(name, prob) -> float:
    path = os.path.join("var", "bench_blackbox_references.json")
    stored = {}
    if os.path.exists(path):
        with open(path) as fh:
            stored = json.load(fh)
    key = f"{name}|{prob.key}|3x20000+300"
    if key not in stored:
        from bench_optimizer import _bb_reference

        stored[key] = _bb_reference((name, 3, 20000, 300))[2]
        os.makedirs("var", exist_ok=True)
        with open(path, "w") as fh:
            json.dump(stored, fh, indent=1)
    return float(stored[key])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--problems", default="all")
    ap.add_argument("--starts", type=int, default=300)
    ap.add_argument("--runs-on", default=HARD, help="problems of the final-basin table")
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()
    names = list(suite().keys()) if args.problems == "all" else args.problems.split(",")
    print(f"basins of the black-box suite: {args.starts} descents, {args.seeds} seeds; {_load()}")
    print(
        "\n| problem | n | within 0.5 dB | within 0.1 dB | basins | basin gaps (descents) "
        "| evaluations per descent |\n|---|---|---|---|---|---|---|"
    )
    for name in names:
        prob = suite([name])[name]
        t0 = time.perf_counter()
        rng = np.random.default_rng(1)
        runs = [descend(prob, u0) for u0 in rng.random((args.starts, prob.n_vars)) - 0.5]
        values = np.array([v for _, v, _ in runs])
        gaps = values - min(_reference(name, prob), float(values.min()))
        bins, counts = np.unique(np.round(gaps, 1), return_counts=True)
        basins = [(b, c) for b, c in zip(bins, counts, strict=True) if c >= 6][:8]
        print(
            f"| `{name}` | {prob.n_vars} | {100 * np.mean(gaps <= 0.5):.0f} % "
            f"| {100 * np.mean(gaps <= 0.1):.0f} % | {len(basins)} | "
            + ", ".join(f"{b:+.1f} ({c})" for b, c in basins)
            + f" | {int(np.median([e for _, _, e in runs]))} |"
            f"  <!-- {time.perf_counter() - t0:.0f} s, {_load()} -->",
            flush=True,
        )
    print("\n| problem | within 0.5 dB at 150 | the basin's bottom within 0.5 dB |\n|---|---|---|")
    total = [0, 0, 0]
    for name in [n for n in args.runs_on.split(",") if n]:
        prob = suite([name])[name]
        best = _reference(name, prob)
        rows = []
        for seed in range(args.seeds):
            res = minimize(
                fun_batch=prob.batch,
                n_vars=prob.n_vars,
                period_deg=prob.period_deg,
                method="sbo",
                budget=150,
                seed=seed,
            )
            bottom = descend(prob, np.asarray(res.x, float) / prob.period_deg)[1]
            best = min(best, float(res.fun), bottom)
            rows.append((float(res.fun), bottom))
        hit = sum(f - best <= 0.5 for f, _ in rows)
        basin = sum(b - best <= 0.5 for _, b in rows)
        total = [total[0] + hit, total[1] + basin, total[2] + len(rows)]
        print(f"| `{name}` | {hit}/{len(rows)} | {basin}/{len(rows)} |", flush=True)
    print(f"| all | {total[0]}/{total[2]} | {total[1]}/{total[2]} |")
    print(_load())


if __name__ == "__main__":
    main()
