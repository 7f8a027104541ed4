"""optimizer.chain.min_sum_chain: the dynamic programme is exact (brute force over all paths)."""

import itertools

import numpy as np

from optimizer.chain import min_sum_chain


def test_min_sum_chain_equals_brute_force():
    """Bellman's principle: the DP optimum equals the minimum over every allowed path
    (cyclic lattice of M = 5 states, offsets -1..1, 5 stages, one forbidden move)."""
    rng = np.random.default_rng(3)
    m, steps, k = 5, np.array([-1, 0, 1]), 5
    cost = rng.uniform(0, 1, (k - 1, m, steps.size))
    cost[1, 2, 0] = np.inf
    start = rng.uniform(0, 1, m)
    states, total = min_sum_chain(cost, steps, start)
    best = np.inf
    for s0 in range(m):
        for moves in itertools.product(range(steps.size), repeat=k - 1):
            val, s = start[s0], s0
            for e, w in enumerate(moves):
                val += cost[e, s, w]
                s = (s + steps[w]) % m
            best = min(best, val)
    assert abs(total - best) < 1e-12
    val = start[states[0]]
    for e in range(k - 1):
        w = int(np.nonzero((states[e] + steps) % m == states[e + 1])[0][0])
        val += cost[e, states[e], w]
    assert abs(val - total) < 1e-12
