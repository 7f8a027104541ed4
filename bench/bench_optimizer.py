"""Optimiser benchmark on the paper's hover problem (analytic model), sbo against its peers.

For each preset, hover sector, method and seed it runs the method once at the preset's budget
and reads the running best at the checkpoints (default 30, 60, 100, 150 evaluations). The gap
is measured against the reference: the best of several ``direct`` (differential evolution)
runs of 20,000 evaluations each and of every run in the benchmark (a direct run can stall in a
local optimum). It prints:

* per sector: the median number of evaluations to come within 0.5 dB and the median gap at the
  end of the budget;
* per preset: the summary (evaluations to 0.5 dB, runs that reach it, gaps, mean reduction
  against the paper's 8.6 / 9.1 dB, seconds per run);
* the peer table: median gap and runs within 0.5 dB at every checkpoint, and whether sbo is
  ahead of every peer there (lower median gap and at least as many runs within 0.5 dB).

Methods: ``sbo`` (with the options ``studies.sector`` gives it for the phase problem: the
components model of the observers' mean squares), ``sbo_gp`` (sbo with its GP surrogate and
``SBO_OPTIONS``, the components model off), ``rcga``, ``random``, and the peers a user might pick instead (bench-only dependencies, the
``bench`` extra; a missing one is skipped with a note):

* ``scipy_direct``: ``scipy.optimize.direct`` (DIRECT-L). It is deterministic, so seed s
  shifts the periodic domain by a seeded random offset;
* ``tpe``, ``cmaes``: Optuna's TPE and CMA-ES samplers;
* ``skopt_gp``: scikit-optimize ``gp_minimize`` (defaults: GP hedge acquisition);
* ``bayesopt``: bayesian-optimization's ``BayesianOptimization`` (5 random points, then UCB).

No method changes its behaviour with the budget other than by stopping, so the running best
at a checkpoint is what a run with that budget would return.

``--runs FILE`` keeps every finished run (preset, sector, method, seed, budget, code version,
running best, seconds, load) in a JSON file and reuses the runs it already has whose code
version matches: the package version of a peer, or a hash of ``optimizer/``,
``studies/sector.py`` and the sbo options for the methods of this repository. A table can so be assembled from several bench processes
(e.g. the slow peers in the background while sbo is developed); with ``--references`` the
gaps of all of them are measured against the same references.

``--blackbox`` options: ``--problems`` (names), ``--seed-offset K`` (seeds K .. K + seeds - 1,
e.g. a second set of seeds), ``--sbo-options JSON`` (options for sbo; the header prints them
and its row is labelled ``sbo*``; part of the stored runs' code version), ``--reference-starts``
(the L-BFGS-B descents of the reference search, 300).

    python bench/bench_optimizer.py                  # full: 9 sectors x 5 seeds, both presets
    python bench/bench_optimizer.py --quick          # 2 sectors x 2 seeds, short references
    python bench/bench_optimizer.py --presets hexarotor --jobs 2 \\
        --methods sbo,scipy_direct,tpe,cmaes,skopt_gp,bayesopt
    python bench/bench_optimizer.py --presets hexarotor --sectors 0,1,2,3,4 --seeds 2 \\
        --references refs.json --runs runs.json     # reuse the stored runs
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import math
import multiprocessing
import os
import time
import warnings

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one BLAS thread per process (2 shared cores)

import numpy as np  # noqa: E402

from engine.case import compute_field, paper_case  # noqa: E402
from optimizer import wrap_periodic  # noqa: E402
from studies.sector import SBO_OPTIONS, SectorProblem  # noqa: E402

PAPER_MEAN_REDUCTION_DB = {"quadrotor": 8.6, "hexarotor": 9.1}
WITHIN_DB = 0.5
PEERS = ("scipy_direct", "tpe", "cmaes", "skopt_gp", "bayesopt")
#: the peers of the black-box table (--blackbox)
BLACKBOX_PEERS = ("scipy_direct", "scipy_de", "tpe", "cmaes", "skopt_gp", "bayesopt")
#: import needed by each optional method
REQUIRES = {
    "tpe": "optuna",
    "cmaes": "cmaes",
    "skopt_gp": "skopt",
    "bayesopt": "bayes_opt",
}
#: distribution whose version identifies each peer's code
DISTRIBUTIONS = {
    "scipy_direct": "scipy",
    "scipy_de": "scipy",
    "tpe": "optuna",
    "cmaes": "optuna",
    "skopt_gp": "scikit-optimize",
    "bayesopt": "bayesian-optimization",
}
_FIELDS: dict[str, object] = {}
#: --blackbox --sbo-options: options handed to sbo (default none: sbo's defaults)
BB_SBO_OPTIONS: dict[str, object] = {}


def code_version(method):
    """What a stored run of ``method`` must match to be reused: the peer's package version, or
    for this repository's methods a hash of the ``optimizer`` sources and the sbo options."""
    if method in DISTRIBUTIONS:
        dist = DISTRIBUTIONS[method]
        extra = f" cmaes {importlib.metadata.version('cmaes')}" if method == "cmaes" else ""
        return f"{dist} {importlib.metadata.version(dist)}{extra}"
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    h = hashlib.sha256(repr(sorted(SBO_OPTIONS.items())).encode())
    if BB_SBO_OPTIONS:
        h.update(repr(sorted(BB_SBO_OPTIONS.items())).encode())
    sources = [os.path.join("optimizer", n) for n in os.listdir(os.path.join(root, "optimizer"))]
    for name in sorted(sources) + [os.path.join("studies", "sector.py")]:
        if name.endswith(".py"):
            with open(os.path.join(root, name), "rb") as fh:
                h.update(name.encode() + fh.read())
    return "optimizer " + h.hexdigest()[:12]


def _run_key(preset, i, method, budget, seed):
    return f"{preset}|{i}|{method}|{budget}|{seed}"


def evals_to_within(trace, target):
    """1-based index of the first evaluation whose running best is <= target (None if never)."""
    hit = np.flatnonzero(np.asarray(trace) <= target)
    return int(hit[0]) + 1 if hit.size else None


def _trace(values, budget):
    """Running best of the first ``budget`` values, padded with the last best if fewer."""
    best = np.minimum.accumulate(np.asarray(values[:budget], float))
    if len(best) < budget:
        best = np.concatenate([best, np.full(budget - len(best), best[-1])])
    return best


_OBJECTIVE_S = [0.0]  # seconds spent inside the objective in this process (overhead = rest)


def _scalar(problem):
    values = []

    def f(x):
        t0 = time.perf_counter()
        v = float(problem.objective_batch(np.asarray(x, float)[None, :])[0])
        _OBJECTIVE_S[0] += time.perf_counter() - t0
        values.append(v)
        return v

    return f, values


class _BudgetSpent(Exception):
    pass


def run_scipy_de(problem, budget, seed):
    """scipy.optimize.differential_evolution (defaults, polish off) stopped at the budget."""
    from scipy.optimize import differential_evolution

    half = problem.period_deg / 2
    f, values = _scalar(problem)

    def capped(x):
        if len(values) >= budget:
            raise _BudgetSpent
        return f(x)

    try:
        differential_evolution(
            capped, [(-half, half)] * problem.n_vars, rng=seed, polish=False, maxiter=10**6, tol=0
        )
    except _BudgetSpent:
        pass
    return _trace(values, budget)


def run_scipy_direct(problem, budget, seed):
    from scipy.optimize import direct

    half = problem.period_deg / 2
    shift = np.random.default_rng(seed).uniform(-half, half, problem.n_vars)
    f, values = _scalar(problem)
    direct(
        lambda x: f(wrap_periodic(x + shift, problem.period_deg)),
        [(-half, half)] * problem.n_vars,
        maxfun=budget,
        maxiter=100 * budget,
    )
    return _trace(values, budget)


def _optuna(problem, budget, sampler):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    half = problem.period_deg / 2
    study = optuna.create_study(sampler=sampler)
    f, values = _scalar(problem)

    def objective(trial):
        return f([trial.suggest_float(f"x{i}", -half, half) for i in range(problem.n_vars)])

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        study.optimize(objective, n_trials=budget)
    return _trace(values, budget)


def run_tpe(problem, budget, seed):
    import optuna

    return _optuna(problem, budget, optuna.samplers.TPESampler(seed=seed))


def run_cmaes(problem, budget, seed):
    import optuna

    return _optuna(problem, budget, optuna.samplers.CmaEsSampler(seed=seed))


def run_skopt_gp(problem, budget, seed):
    from skopt import gp_minimize

    half = problem.period_deg / 2
    f, values = _scalar(problem)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gp_minimize(f, [(-half, half)] * problem.n_vars, n_calls=budget, random_state=seed)
    return _trace(values, budget)


def run_bayesopt(problem, budget, seed):
    from bayes_opt import BayesianOptimization

    half = problem.period_deg / 2
    f, values = _scalar(problem)
    names = [f"x{i}" for i in range(problem.n_vars)]
    opt = BayesianOptimization(
        f=lambda **kw: -f([kw[k] for k in names]),
        pbounds={k: (-half, half) for k in names},
        random_state=seed,
        verbose=0,
        allow_duplicate_points=True,
    )
    init = min(5, budget)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        opt.maximize(init_points=init, n_iter=budget - init)
    return _trace(values, budget)


def run_method(problem, method, budget, seed):
    """Running best over ``budget`` evaluations of one run."""
    runners = {
        "scipy_direct": run_scipy_direct,
        "scipy_de": run_scipy_de,
        "tpe": run_tpe,
        "cmaes": run_cmaes,
        "skopt_gp": run_skopt_gp,
        "bayesopt": run_bayesopt,
    }
    if method in runners:
        return runners[method](problem, budget, seed)
    if method == "sbo_gp":  # sbo without the components model: its GP surrogate
        res = problem.minimize("sbo", budget, seed, options={"components": None})
    else:
        res = problem.minimize(method, budget, seed)
    return _trace(res.history.best_so_far, budget)


def _field(preset):
    if preset not in _FIELDS:
        _FIELDS[preset] = compute_field(paper_case(preset, "hover"))
    return _FIELDS[preset]


def _task(args):
    preset, i, method, budget, seed = args
    prob = SectorProblem(_field(preset), _field(preset).sectors[i])
    t0 = time.perf_counter()
    trace = run_method(prob, method, budget, seed)
    return args, trace, time.perf_counter() - t0


def _reference(args):
    preset, i, runs, evals = args
    prob = SectorProblem(_field(preset), _field(preset).sectors[i])
    t0 = time.perf_counter()
    ref = min(
        prob.minimize("direct", evals, 100 + r, options={"tol": 0.0}).fun for r in range(runs)
    )
    return i, ref, time.perf_counter() - t0


def median_or_more(values, budget):
    """Median of evaluation counts where unreached runs count as > budget."""
    v = np.array([math.inf if x is None else x for x in values], dtype=float)
    m = float(np.median(v))
    return f"> {budget}" if math.isinf(m) else f"{m:.0f}"


def _load():
    return "load " + " ".join(f"{v:.1f}" for v in os.getloadavg())


# ----------------------------------------------------------------------------- --blackbox
_BB_PROBLEMS: dict[str, object] = {}


def _bb_problem(name):
    from blackbox_suite import suite

    if name not in _BB_PROBLEMS:
        _BB_PROBLEMS.update(suite([name]))
    prob = _BB_PROBLEMS[name]
    prob.objective_batch = prob.batch  # the interface of the peers' runners
    return prob


def run_blackbox_method(problem, method, budget, seed):
    """Running best of one run on a scalar objective (no method sees more than the value)."""
    runners = {
        "scipy_direct": run_scipy_direct,
        "scipy_de": run_scipy_de,
        "tpe": run_tpe,
        "cmaes": run_cmaes,
        "skopt_gp": run_skopt_gp,
        "bayesopt": run_bayesopt,
    }
    if method in runners:
        return runners[method](problem, budget, seed)
    from optimizer import minimize

    f, values = _scalar(problem)
    minimize(
        f,
        n_vars=problem.n_vars,
        period_deg=problem.period_deg,
        method=method,
        budget=budget,
        seed=seed,
        options=dict(BB_SBO_OPTIONS) if method == "sbo" and BB_SBO_OPTIONS else None,
    )
    return _trace(values, budget)


def _bb_task(args):
    name, method, budget, seed = args
    prob = _bb_problem(name)
    _OBJECTIVE_S[0] = 0.0
    t0 = time.perf_counter()
    trace = run_blackbox_method(prob, method, budget, seed)
    wall = time.perf_counter() - t0
    return args, trace, wall, (wall - _OBJECTIVE_S[0]) / budget, _load()


def _bb_reference(args):
    """The reference optimum: the best of ``runs`` differential-evolution runs of ``evals``
    evaluations each (optimizer's ``direct``, tol 0) from different seeds, each polished by
    Hooke-Jeeves (step 1e-3 of the period), and of ``starts`` L-BFGS-B descents from uniform
    points (central-difference gradients, step 1e-6 of the period). The descents were added
    when 35 of 300 of them went 0.29 dB below the differential evolution's best on
    ``fast-hex-level-s0``: every objective of the suite is smooth, and the descents sample
    the basins by the size of their attraction."""
    from blackbox_suite import descend

    from optimizer import minimize
    from optimizer.pattern import hooke_jeeves

    name, runs, evals, starts = args
    prob = _bb_problem(name)
    t0 = time.perf_counter()
    best = math.inf
    for r in range(runs):
        res = minimize(
            fun_batch=prob.batch,
            n_vars=prob.n_vars,
            period_deg=prob.period_deg,
            method="direct",
            budget=evals,
            seed=100 + r,
            options={"tol": 0.0},
        )
        u0 = np.asarray(res.x, float) / prob.period_deg
        _, fp, _ = hooke_jeeves(
            lambda U: prob.batch(np.atleast_2d(U) * prob.period_deg),
            u0,
            period=1.0,
            step=1e-3,
            min_step=1e-7,
            max_evals=4000,
        )
        best = min(best, float(res.fun), float(fp))
    rng = np.random.default_rng(100)
    for u0 in rng.random((starts, prob.n_vars)) - 0.5:
        best = min(best, descend(prob, u0)[1])
    return name, prob.key, best, time.perf_counter() - t0


def main_blackbox(args):
    """The black-box peer table: every method sees only the scalar objective."""
    from blackbox_suite import suite

    names = list(suite().keys()) if args.problems == "all" else args.problems.split(",")
    methods = (
        [m for m in args.methods.split(",") if m]
        if args.methods_given
        else (["sbo", *BLACKBOX_PEERS])
    )
    for m in list(methods):
        if m in REQUIRES:
            try:
                __import__(REQUIRES[m])
            except ImportError:
                print(f"{REQUIRES[m]} not installed: skipping {m} (pip install -e '.[bench]')")
                methods.remove(m)
    seeds = list(range(args.seed_offset, args.seed_offset + args.seeds))
    n_slow = args.seeds if args.slow_seeds is None else min(args.slow_seeds, args.seeds)
    slow_seeds = seeds[:n_slow]
    budget = max(int(c) for c in args.checkpoints.split(","))
    cps = [int(c) for c in args.checkpoints.split(",")]
    BB_SBO_OPTIONS.clear()
    BB_SBO_OPTIONS.update(json.loads(args.sbo_options) if args.sbo_options else {})
    sbo_label = "sbo" if not BB_SBO_OPTIONS else "sbo*"
    sbo_desc = (
        f"sbo* = sbo with the options {json.dumps(BB_SBO_OPTIONS, sort_keys=True)}"
        if BB_SBO_OPTIONS
        else "sbo with its defaults (no components, no structure options)"
    )
    print(
        f"black-box optimiser benchmark: problems {names}; methods {methods}; seeds {seeds}"
        + (f" (skopt_gp, bayesopt: {slow_seeds})" if slow_seeds != seeds else "")
        + "; "
        f"budget {budget}; reference: best of {args.reference_runs} direct runs x "
        f"{args.reference_evals} evaluations (+ Hooke-Jeeves), of {args.reference_starts} "
        f"L-BFGS-B descents and of every run; {sbo_desc}; "
        f"{args.jobs} job(s); {_load()}",
        flush=True,
    )
    ctx = multiprocessing.get_context("fork")
    ref_file = args.references or os.path.join("var", "bench_blackbox_references.json")
    os.makedirs(os.path.dirname(ref_file) or ".", exist_ok=True)
    stored = {}
    if os.path.exists(ref_file):
        with open(ref_file) as fh:
            stored = json.load(fh)
    tag = f"{args.reference_runs}x{args.reference_evals}+{args.reference_starts}"
    t_start = time.perf_counter()
    with ctx.Pool(args.jobs) as pool:
        keys = {n: _bb_problem(n).key for n in names}
        refs = {
            n: stored[f"{n}|{keys[n]}|{tag}"] for n in names if f"{n}|{keys[n]}|{tag}" in stored
        }
        todo = [
            (n, args.reference_runs, args.reference_evals, args.reference_starts)
            for n in names
            if n not in refs
        ]
        for n, key, ref, t in pool.imap_unordered(_bb_reference, todo):
            refs[n] = ref
            print(f"  reference {n}: {ref:.3f} dB ({t:.0f} s, {_load()})", flush=True)
            if os.path.exists(ref_file):
                with open(ref_file) as fh:
                    stored = json.load(fh)
            stored[f"{n}|{key}|{tag}"] = ref
            with open(ref_file, "w") as fh:
                json.dump(stored, fh, indent=1)
        # seed by seed over the problems, so that a table of stored runs cut short is balanced
        tasks = [
            (n, m, budget, s)
            for s in seeds
            for n in names
            for m in methods
            if s in slow_seeds or m not in ("skopt_gp", "bayesopt")
        ]
        versions = {m: code_version(m) for m in methods}
        stored_runs = {}
        if args.runs and os.path.exists(args.runs):
            with open(args.runs) as fh:
                stored_runs = json.load(fh)
        results, todo_tasks = {}, []
        for t in tasks:
            run = stored_runs.get("bb|" + "|".join(map(str, (keys[t[0]], *t))))
            if run is not None and run["code"] == versions[t[1]]:
                results[t] = (np.array(run["best"]), run["seconds"], run["overhead"], run["load"])
            else:
                todo_tasks.append(t)
        if args.runs:
            print(f"  {len(tasks) - len(todo_tasks)} runs read from {args.runs}", flush=True)
        if args.stored_only:
            tasks = [t for t in tasks if t in results]
            todo_tasks = []
        for targs, trace, wall, over, load in pool.imap_unordered(_bb_task, todo_tasks):
            results[targs] = (trace, wall, over, load)
            n, m, _, s = targs
            gaps = " ".join(f"{trace[c - 1] - refs[n]:.2f}" for c in cps)
            print(
                f"  run {m} {n} seed {s}: gaps {gaps} dB, {wall:.1f} s, "
                f"overhead {over * 1e3:.2f} ms/eval, {load}",
                flush=True,
            )
            if args.runs:
                if os.path.exists(args.runs):
                    with open(args.runs) as fh:
                        stored_runs = json.load(fh)
                stored_runs["bb|" + "|".join(map(str, (keys[n], *targs)))] = {
                    "code": versions[m],
                    "best": [float(v) for v in trace],
                    "seconds": wall,
                    "overhead": over,
                    "load": load,
                    "finished_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
                }
                with open(args.runs + ".tmp", "w") as fh:
                    json.dump(stored_runs, fh)
                os.replace(args.runs + ".tmp", args.runs)
    best_known = {
        n: min([refs[n]] + [float(r[0][-1]) for t, r in results.items() if t[0] == n])
        for n in names
    }
    print(f"({len(tasks)} runs in {time.perf_counter() - t_start:.0f} s wall, {_load()})")
    print(f"\nper problem: median gap dB at {budget} evaluations (reference dB = best known)")
    labels = {m: sbo_label if m == "sbo" else m for m in methods}
    print(
        f"{'problem':<20} {'n':>2} {'ref dB':>8} " + " ".join(f"{labels[m]:>12}" for m in methods)
    )
    for n in names:
        cells = []
        for m in methods:
            g = [results[t][0][-1] - best_known[n] for t in results if t[0] == n and t[1] == m]
            cells.append(f"{np.median(g):12.2f}" if g else f"{'-':>12}")
        print(f"{n:<20} {_bb_problem(n).n_vars:>2} {best_known[n]:>8.2f} " + " ".join(cells))
    print(
        f"\nblack-box peer table: median gap dB / runs within {WITHIN_DB} dB, by budget; "
        "overhead = (run time - objective time) / evaluations at the full budget"
    )
    print(f"{'method':<13} " + " ".join(f"{c:>14}" for c in cps) + f" {'overhead ms/eval':>17}")
    stats = {}
    for m in methods:
        rows = [(t, r) for t, r in results.items() if t[1] == m]
        if not rows:
            continue
        cp = {c: np.array([r[0][c - 1] - best_known[t[0]] for t, r in rows]) for c in cps}
        over = float(np.median([r[2] for _, r in rows]))
        stats[m] = cp
        cells = [
            f"{np.median(cp[c]):5.2f} {int(np.sum(cp[c] <= WITHIN_DB)):>3}/{len(cp[c]):<3}"
            for c in cps
        ]
        print(f"{labels[m]:<13} " + " ".join(f"{x:>14}" for x in cells) + f" {over * 1e3:>17.2f}")
    if "sbo" in stats:
        # paired: sbo on the same (problem, seed) runs as the peer, so that a peer cut short by
        # its run time is compared on the runs it has
        def paired(m, c):
            pairs = [(t[0], t[3]) for t in results if t[1] == m]
            pairs = [p for p in pairs if (p[0], "sbo", budget, p[1]) in results]
            sb = [results[(n, "sbo", budget, s)][0][c - 1] - best_known[n] for n, s in pairs]
            pg = [results[(n, m, budget, s)][0][c - 1] - best_known[n] for n, s in pairs]
            return np.array(sb), np.array(pg)

        for c in cps:
            behind, notes = [], []
            for m in stats:
                if m not in BLACKBOX_PEERS:
                    continue
                sb, pg = paired(m, c)
                if not len(sb):
                    continue
                if len(sb) < len(stats["sbo"][c]):
                    notes.append(
                        f"{m} on its {len(sb)} runs: sbo {np.median(sb):.2f} vs "
                        f"{np.median(pg):.2f} dB, {int(np.sum(sb <= WITHIN_DB))} vs "
                        f"{int(np.sum(pg <= WITHIN_DB))} within"
                    )
                ahead = np.median(sb) < np.median(pg) and np.mean(sb <= WITHIN_DB) >= np.mean(
                    pg <= WITHIN_DB
                )
                if not ahead:
                    behind.append(m)
            verdict = "PASS" if not behind else "FAIL (not ahead of " + ", ".join(behind) + ")"
            extra = f" [paired: {'; '.join(notes)}]" if notes else ""
            print(f"  sbo ahead of every peer at {c} evaluations: {verdict}{extra}")
        sb = stats["sbo"][budget]
        frac = float(np.mean(sb <= WITHIN_DB))
        print(
            f"  sbo runs within {WITHIN_DB} dB at {budget}: {int(np.sum(sb <= WITHIN_DB))}/"
            f"{len(sb)} = {frac:.0%} (target >= 80 %): {'PASS' if frac >= 0.8 else 'FAIL'}"
        )
        misses = sorted(
            (t[0], t[3], float(r[0][-1] - best_known[t[0]]))
            for t, r in results.items()
            if t[1] == "sbo" and r[0][-1] - best_known[t[0]] > WITHIN_DB
        )
        if misses:
            print(
                f"  sbo runs more than {WITHIN_DB} dB above the best known at {budget}: "
                + ", ".join(f"{n} seed {s} {g:.2f}" for n, s, g in misses)
            )
        sbo_over = float(np.median([r[2] for t, r in results.items() if t[1] == "sbo"]))
        ratios = ", ".join(
            f"{sbo_over / float(np.median([r[2] for t, r in results.items() if t[1] == m])):.1f}x "
            f"{m}"
            for m in ("tpe", "cmaes")
            if m in stats
        )
        print(
            f"  sbo overhead {sbo_over * 1e3:.2f} ms/eval (target <= 10): "
            f"{'PASS' if sbo_over <= 0.01 else 'FAIL'}"
            + (f"; {ratios} (medians of the tabulated runs)" if ratios else "")
        )
    print(_load())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--presets", default="quadrotor,hexarotor")
    ap.add_argument(
        "--sectors",
        default="all",
        help="'all' (the nine hover sectors) or comma-separated indices 0..8",
    )
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument(
        "--methods", default="sbo,rcga,random," + ",".join(PEERS), help="comma-separated"
    )
    ap.add_argument(
        "--slow-seeds",
        type=int,
        default=None,
        help="seeds for skopt_gp and bayesopt (minutes per run); default: --seeds",
    )
    ap.add_argument("--budget-quadrotor", type=int, default=100)
    ap.add_argument("--budget-hexarotor", type=int, default=150)
    ap.add_argument("--checkpoints", default="30,60,100,150")
    ap.add_argument("--reference-runs", type=int, default=3)
    ap.add_argument("--reference-evals", type=int, default=20000)
    ap.add_argument(
        "--reference-starts",
        type=int,
        default=300,
        help="--blackbox: L-BFGS-B descents from uniform points in the reference search",
    )
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument(
        "--references",
        default=None,
        help="JSON file of reference values {preset: {sector index: dB}}: read the sectors it "
        "has (from an earlier run with the same --reference-runs/--reference-evals), compute "
        "and add the others",
    )
    ap.add_argument(
        "--runs",
        default=None,
        help="JSON file of finished runs: reuse those whose code version matches, add the new",
    )
    ap.add_argument(
        "--stored-only",
        action="store_true",
        help="with --runs: run nothing, tabulate the stored runs (methods may then have "
        "different numbers of runs; each count says how many)",
    )
    ap.add_argument(
        "--quick",
        action="store_true",
        help="sectors 0,4; 2 seeds; 1 reference run of 5000 evaluations",
    )
    ap.add_argument(
        "--blackbox",
        action="store_true",
        help="the black-box table: sbo (defaults) and its peers on scalar objectives",
    )
    ap.add_argument("--problems", default="all", help="--blackbox: comma-separated names")
    ap.add_argument(
        "--seed-offset",
        type=int,
        default=0,
        help="--blackbox: the seeds are seed-offset .. seed-offset + seeds - 1",
    )
    ap.add_argument(
        "--sbo-options",
        default=None,
        help="--blackbox: JSON dict of options for sbo (its row is then labelled sbo*)",
    )
    args = ap.parse_args(argv)
    args.methods_given = any(
        a == "--methods" or a.startswith("--methods=")
        for a in (argv if argv is not None else __import__("sys").argv[1:])
    )
    if args.blackbox:
        return main_blackbox(args)
    if args.quick:
        args.sectors, args.seeds, args.reference_runs, args.reference_evals = "0,4", 2, 1, 5000
    methods = [m for m in args.methods.split(",") if m]
    for m in list(methods):
        if m in REQUIRES:
            try:
                __import__(REQUIRES[m])
            except ImportError:
                print(f"{REQUIRES[m]} not installed: skipping {m} (pip install -e '.[bench]')")
                methods.remove(m)
    seeds = list(range(args.seeds))
    slow_seeds = seeds if args.slow_seeds is None else list(range(args.slow_seeds))
    checkpoints = [int(c) for c in args.checkpoints.split(",") if c]
    print(
        f"optimiser benchmark: analytic hover model, within {WITHIN_DB} dB of the best of "
        f"{args.reference_runs} direct runs x {args.reference_evals} evaluations; "
        f"seeds {seeds} (skopt_gp, bayesopt: {slow_seeds}); methods {methods}; "
        f"sbo options {SBO_OPTIONS} + components (SectorProblem.minimize); {args.jobs} job(s); "
        f"{_load()}",
        flush=True,
    )
    ctx = multiprocessing.get_context("fork")
    summary = {}
    for preset in args.presets.split(","):
        budget = args.budget_quadrotor if preset == "quadrotor" else args.budget_hexarotor
        field = _field(preset)
        sectors = list(field.sectors)
        idx = (
            list(range(len(sectors)))
            if args.sectors == "all"
            else [int(i) for i in args.sectors.split(",")]
        )
        print(f"\n== {preset}: {len(idx)} sectors, budget {budget} evaluations per run ==")
        t_start = time.perf_counter()
        known = {}
        if args.references and os.path.exists(args.references):
            with open(args.references) as fh:
                known = {int(k): v for k, v in json.load(fh).get(preset, {}).items()}
        with ctx.Pool(args.jobs) as pool:
            refs = {i: (known[i], 0.0) for i in idx if i in known}
            todo = [(preset, i, args.reference_runs, args.reference_evals) for i in idx]
            for i, ref, t in pool.map(_reference, [a for a in todo if a[1] not in refs]):
                refs[i] = (ref, t)
            if args.references:
                stored = {}
                if os.path.exists(args.references):
                    with open(args.references) as fh:
                        stored = json.load(fh)
                stored.setdefault(preset, {}).update({str(i): r for i, (r, _) in refs.items()})
                with open(args.references, "w") as fh:
                    json.dump(stored, fh, indent=1)
            tasks = [
                (preset, i, m, budget, s)
                for i in idx
                for m in methods
                for s in (slow_seeds if m in ("skopt_gp", "bayesopt") else seeds)
            ]
            # sbo first, then the slowest peers, so that the pool ends together
            order = {m: k for k, m in enumerate(("sbo", "skopt_gp", "bayesopt"))}
            tasks.sort(key=lambda t: order.get(t[2], 9))
            results = {}
            stored_runs = {}
            if args.runs and os.path.exists(args.runs):
                with open(args.runs) as fh:
                    stored_runs = json.load(fh)
            versions = {m: code_version(m) for m in methods}
            todo_tasks = []
            for t in tasks:
                run = stored_runs.get(_run_key(*t))
                if run is not None and run["code"] == versions[t[2]]:
                    results[t] = (np.array(run["best"]), run["seconds"])
                else:
                    todo_tasks.append(t)
            if args.runs:
                print(f"  {len(tasks) - len(todo_tasks)} runs read from {args.runs}")
            if args.stored_only:
                missing = sorted({(t[2], t[1], t[4]) for t in todo_tasks})
                if missing:
                    print(f"  not stored (left out): {missing}")
                tasks = [t for t in tasks if t in results]
                todo_tasks = []
            for targs, trace, dt in pool.imap_unordered(_task, todo_tasks):
                results[targs] = (trace, dt)
                _, i, m, _, s = targs
                gaps = " ".join(
                    f"{trace[c - 1] - refs[i][0]:.2f}" for c in checkpoints if c <= budget
                )
                print(
                    f"  run {m} sector {i} seed {s}: gaps to direct {gaps} dB, {dt:.1f} s, "
                    f"{_load()}",
                    flush=True,
                )
                if args.runs:
                    # re-read: another bench process may have added runs meanwhile
                    if os.path.exists(args.runs):
                        with open(args.runs) as fh:
                            stored_runs = json.load(fh)
                    stored_runs[_run_key(*targs)] = {
                        "code": versions[m],
                        "best": [float(v) for v in trace],
                        "seconds": dt,
                        "load": _load(),
                        "finished_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
                    }
                    with open(args.runs + ".tmp", "w") as fh:
                        json.dump(stored_runs, fh)
                    os.replace(args.runs + ".tmp", args.runs)
        # the reference: the best of the direct runs and of every run of this benchmark (a
        # direct run can stall in a local optimum; then the best known value is stricter)
        best_known = {
            i: min([refs[i][0]] + [float(tr[-1]) for k, (tr, _) in results.items() if k[1] == i])
            for i in idx
        }
        print(f"({len(tasks)} runs in {time.perf_counter() - t_start:.0f} s wall, {_load()})")
        print(
            f"{'sector':<14} {'unsync dB':>9} {'direct dB':>9} {'best dB':>8} {'ref red':>8} "
            f"{'ref s':>6}  " + "  ".join(f"{m + ' evals/gap':>22}" for m in methods)
        )
        stats = {
            m: {"evals": [], "gap": [], "red": [], "time": [], "cp": {c: [] for c in checkpoints}}
            for m in methods
        }
        ref_red = []
        for i in idx:
            prob = SectorProblem(field, sectors[i])
            unsync = float(np.mean(prob.unsync_inside_db))
            ref_direct, t_ref = refs[i]
            ref = best_known[i]
            ref_red.append(unsync - ref)
            cells = []
            for m in methods:
                ev, gp = [], []
                for s in slow_seeds if m in ("skopt_gp", "bayesopt") else seeds:
                    if (preset, i, m, budget, s) not in results:
                        continue
                    trace, dt = results[(preset, i, m, budget, s)]
                    stats[m]["time"].append(dt)
                    ev.append(evals_to_within(trace, ref + WITHIN_DB))
                    gp.append(float(trace[-1] - ref))
                    stats[m]["red"].append(unsync - float(trace[-1]))
                    for c in checkpoints:
                        if c <= budget:
                            stats[m]["cp"][c].append(float(trace[c - 1] - ref))
                stats[m]["evals"] += ev
                stats[m]["gap"] += gp
                cells.append(
                    f"{median_or_more(ev, budget):>8} / {np.median(gp):5.2f} dB"
                    if gp
                    else "not run"
                )
            print(
                f"{sectors[i].label:<14} {unsync:>9.2f} {ref_direct:>9.2f} {ref:>8.2f} "
                f"{unsync - ref:>8.2f} "
                f"{t_ref:>6.1f}  " + "  ".join(f"{c:>22}" for c in cells),
                flush=True,
            )
        print(f"\n{preset} summary over {len(idx)} sectors (budget {budget}):")
        print(
            f"{'method':<13} {'median evals to 0.5 dB':>22} {'reached':>9} "
            f"{'median gap dB':>13} {'max gap dB':>10} {'mean reduction dB':>17} "
            f"{'s / run':>8}"
        )
        methods = [m for m in methods if stats[m]["gap"]]  # with --stored-only: runs at all
        for m in methods:
            st = stats[m]
            reached = sum(e is not None for e in st["evals"])
            print(
                f"{m:<13} {median_or_more(st['evals'], budget):>22} "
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
        cps = [c for c in checkpoints if c <= budget]
        print(f"\n{preset} peer table: median gap dB / runs within {WITHIN_DB} dB, by budget")
        print(f"{'method':<13} " + " ".join(f"{c:>16}" for c in cps))
        for m in methods:
            cells = []
            for c in cps:
                g = np.array(stats[m]["cp"][c])
                cells.append(f"{np.median(g):6.2f} {int(np.sum(g <= WITHIN_DB)):>3}/{len(g):<3}")
            print(f"{m:<13} " + " ".join(f"{x:>16}" for x in cells))
        if "sbo" in stats:
            for c in cps:
                sb = np.array(stats["sbo"]["cp"][c])
                behind = []
                for m in methods:
                    if m not in PEERS:
                        continue
                    pg = np.array(stats[m]["cp"][c])
                    ahead = np.median(sb) < np.median(pg) and np.mean(sb <= WITHIN_DB) >= np.mean(
                        pg <= WITHIN_DB
                    )
                    if not ahead:
                        behind.append(m)
                verdict = "PASS" if not behind else "FAIL (not ahead of " + ", ".join(behind) + ")"
                print(f"  sbo ahead of every peer at {c} evaluations: {verdict}")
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
        reached = sum(e is not None for e in st["sbo"]["evals"])
        n_runs = len(st["sbo"]["evals"])
        print(
            f"  sbo hexarotor runs within {WITHIN_DB} dB after {b} evaluations: {reached}/{n_runs}"
            f" (target >= 80 %): {'PASS' if reached >= 0.8 * n_runs and b <= 150 else 'FAIL'}"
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
    print(_load())


if __name__ == "__main__":
    main()
