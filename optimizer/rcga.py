"""The paper's real-coded genetic algorithm (``method="rcga"``, paper section 3.2.2).

1. Initialisation: a random population, uniform over the period of every variable.
2. Evaluation of the whole population in one batch.
3. Selection: roulette wheel, selection probability proportional to ``key_max - key`` where
   the key is the objective for feasible members and, under a constraint, the worst feasible
   objective plus the violation for infeasible ones (Deb's feasibility rules as a scalar).
4. Crossover: periodic blend crossover (BLX-alpha) along the shortest arc between the parents,
   with probability ``crossover_prob``; mutation: a Gaussian perturbation of each gene with
   probability ``mutation_prob`` (default 1/n) and standard deviation ``mutation_sigma`` times
   the period; offspring are wrapped into the period.
5. Survival: the best ``population_size`` of parents plus offspring (feasibility rules).

It runs until the evaluation budget is spent, or for ``max_generations`` generations, or until
the best value has not improved for ``stall_generations`` generations (off by default).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._core import FloatArray, RunResult, _Evaluator, wrap_periodic

DEFAULTS: dict[str, Any] = {
    "population_size": None,  # None -> max(20, 10 n), capped by the budget
    "offspring_size": None,  # None -> population_size
    "crossover_prob": 0.9,
    "blx_alpha": 0.5,
    "mutation_prob": None,  # None -> 1 / n_vars per gene
    "mutation_sigma": 0.1,  # fraction of the period
    "max_generations": None,
    "stall_generations": None,
}


def _keys(f: FloatArray, g: FloatArray, has_constraint: bool) -> FloatArray:
    """Scalar key, lower is fitter: f when feasible, worst feasible f + violation otherwise."""
    if not has_constraint:
        return f
    viol = np.maximum(g, 0.0)
    feas = viol == 0.0
    if not feas.any():
        return viol
    out: FloatArray = np.where(feas, f, f[feas].max() + viol)
    return out


def _survivors(f: FloatArray, g: FloatArray, k: int) -> np.ndarray:
    out: np.ndarray = np.lexsort((f, np.maximum(g, 0.0)))[:k]
    return out


def run(
    ev: _Evaluator, rng: np.random.Generator, *, batch_size: int, options: dict[str, Any]
) -> RunResult:
    """Run the RCGA on the evaluator; returns ``(status, message)``."""
    unknown = set(options) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown rcga option(s): {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    opts = {**DEFAULTS, **options}
    n = ev.n_vars
    pop = opts["population_size"] or max(20, 10 * n)
    pop = int(min(pop, ev.budget))
    if pop < 2:
        raise ValueError("rcga needs a population of at least 2 (budget >= 2)")
    n_off = int(opts["offspring_size"] or pop)
    pc, alpha = float(opts["crossover_prob"]), float(opts["blx_alpha"])
    pm = float(opts["mutation_prob"]) if opts["mutation_prob"] is not None else 1.0 / n
    sig = float(opts["mutation_sigma"])

    ev.iteration = 0
    P = rng.random((pop, n)) - 0.5
    fP, gP = ev.evaluate(P, kind="population")
    best_hist = [float(np.min(_keys(fP, gP, ev.has_constraint)))]
    stall = 0
    while ev.remaining > 0:
        if opts["max_generations"] is not None and ev.iteration >= opts["max_generations"]:
            return "budget", f"{ev.iteration} generations done"
        ev.iteration += 1
        key = _keys(fP, gP, ev.has_constraint)
        w = key.max() - key
        w = w + 1e-9 * (w.max() + 1e-300)  # the worst member keeps a vanishing chance
        prob = w / w.sum()
        n_pairs = (n_off + 1) // 2
        parents = rng.choice(pop, size=(n_pairs, 2), p=prob)
        a, b = P[parents[:, 0]], P[parents[:, 1]]
        d = wrap_periodic(b - a, 1.0)  # shortest arc from a to b
        beta = rng.uniform(-alpha, 1.0 + alpha, size=(n_pairs, 2, n))
        cross = rng.random((n_pairs, 1, 1)) < pc
        c1 = np.where(cross[:, 0], a + beta[:, 0] * d, a)
        c2 = np.where(cross[:, 0], a + beta[:, 1] * d, b)
        C = np.concatenate([c1, c2])[:n_off]
        mutate = rng.random(C.shape) < pm
        C = wrap_periodic(C + mutate * rng.normal(0.0, sig, size=C.shape), 1.0)
        C = C[: min(n_off, ev.remaining)]
        fC, gC = ev.evaluate(C, kind="offspring")
        allP = np.vstack([P, C])
        allf, allg = np.concatenate([fP, fC]), np.concatenate([gP, gC])
        keep = _survivors(allf, allg, pop)
        P, fP, gP = allP[keep], allf[keep], allg[keep]
        ev.history.iterations.append(
            {
                "iteration": ev.iteration,
                "nfev": ev.nfev,
                "best_fun": float(fP[0]),
                "mean_fun": float(fP.mean()),
                "population_spread": float(np.sqrt(np.mean(wrap_periodic(P - P[0], 1.0) ** 2))),
            }
        )
        best = float(np.min(_keys(fP, gP, ev.has_constraint)))
        stall = stall + 1 if best >= best_hist[-1] else 0
        best_hist.append(best)
        if opts["stall_generations"] is not None and stall >= opts["stall_generations"]:
            return "stagnation", f"no improvement in {stall} generations"
    return "budget", f"evaluation budget of {ev.budget} spent"
