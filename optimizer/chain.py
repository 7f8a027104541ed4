"""Exact minimisation of a sum of edge costs along a chain on a cyclic lattice (dynamic
programming / Viterbi).

A path visits one of M lattice states at each of K stages; from state m at stage k it may move
to (m + steps[w]) mod M at stage k+1 for the allowed offsets w, at cost edge_cost[k, m, w]
(inf forbids a move). :func:`min_sum_chain` returns the path of least total cost, exactly, in
O(K M W) operations. It knows nothing about what the states mean.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def min_sum_chain(
    edge_cost: ArrayLike, steps: ArrayLike, start_cost: ArrayLike | None = None
) -> tuple[NDArray[np.int_], float]:
    """States (K,) of the cheapest path and its total cost.

    edge_cost : (K-1, M, W) cost of the move from state m at stage k by offset steps[w].
    steps : (W,) integer offsets on the cyclic lattice of M states.
    start_cost : (M,) cost of the first state (default 0).
    """
    cost = np.asarray(edge_cost, dtype=float)
    off = np.asarray(steps, dtype=int)
    if cost.ndim != 3 or cost.shape[2] != off.size:
        raise ValueError("edge_cost must be (K-1, M, W) with W = len(steps)")
    n_edges, m_states, _ = cost.shape
    best = np.zeros(m_states) if start_cost is None else np.asarray(start_cost, dtype=float)
    back_state = np.empty((n_edges, m_states), dtype=int)
    idx = np.arange(m_states)
    for k in range(n_edges):  # stages are sequential by nature
        cand = best[:, None] + cost[k]  # (M, W) indexed by the origin state
        # value at target state j via offset w comes from origin (j - steps[w]) mod M
        origin = (idx[:, None] - off[None, :]) % m_states  # (M targets, W)
        at_target = cand[origin, np.arange(off.size)[None, :]]
        w_best = np.argmin(at_target, axis=1)
        best = at_target[idx, w_best]
        back_state[k] = origin[idx, w_best]
    states = np.empty(n_edges + 1, dtype=int)
    states[-1] = int(np.argmin(best))
    total = float(best[states[-1]])
    for k in range(n_edges - 1, -1, -1):
        states[k] = back_state[k, states[k + 1]]
    return states, total
