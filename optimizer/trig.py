"""Trigonometric regression in the pairwise differences of periodic variables.

Read the variables ``u_1..u_n`` (period 1) as the offsets of n + 1 periodic quantities from a
reference fixed at 0; the columns ``d_p`` of :func:`optimizer.kernel.pairwise_differences` are
then all their pairwise differences (P = n (n + 1) / 2 of them). The features of order M are

    1,  cos 2 pi m d_p,  sin 2 pi m d_p     (m = 1..M, p = 1..P),   1 + 2 P M in all.

Every function ``|sum_r a_r exp(2 pi i m u_r)|^2`` summed over m <= M (with any complex
``a_r``, u_0 = 0), i.e. every quadratic form in the unit phasors of the n + 1 quantities and
their harmonics up to M, lies exactly in their span:
``|sum a_r e_r|^2 = sum |a_r|^2 + 2 sum_{r<s} Re(a_r conj(a_s) exp(2 pi i m (u_r - u_s)))``.

:class:`TrigRegression` fits several such functions at once (one column each) by Bayesian
linear regression with a Gaussian prior whose variance falls by ``order_decay`` per order; its
posterior mean is the ridge solution below. With at least as many well-spread points as
features it reproduces a trigonometric polynomial of order <= M to round-off; with fewer it
returns the interpolant that puts the least weight on the high orders.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._core import FloatArray
from .kernel import pairwise_differences


def trig_features(U: ArrayLike, order: int) -> FloatArray:
    """Features of order ``order``: (k, n) -> (k, 1 + 2 P order), constant column first, then
    per order m the P cosines and the P sines."""
    D = 2.0 * np.pi * pairwise_differences(U)
    cols = [np.ones((D.shape[0], 1))]
    for m in range(1, int(order) + 1):
        cols += [np.cos(m * D), np.sin(m * D)]
    return np.concatenate(cols, axis=1)


class TrigRegression:
    """Least-squares fit of columns ``C (k, K)`` on :func:`trig_features`, ridge-regularised.

    The penalty on an order-m coefficient is ``ridge * k * order_decay^(m - 1)`` (the constant
    is not penalised), in units of the mean of ``C``: the posterior mean of Bayesian linear
    regression whose prior variance falls by ``order_decay`` per order.
    """

    def __init__(self, order: int = 3, ridge: float = 1e-8, order_decay: float = 100.0):
        if int(order) < 1:
            raise ValueError(f"order must be >= 1, got {order!r}")
        self.order = int(order)
        self.ridge = float(ridge)
        self.order_decay = float(order_decay)

    def fit(self, U: ArrayLike, C: ArrayLike) -> TrigRegression:
        F = trig_features(U, self.order)
        Ca = np.asarray(C, dtype=float)
        Ca = Ca.reshape(len(F), -1)
        self.scale = float(np.mean(np.abs(Ca))) or 1.0
        n_p = (F.shape[1] - 1) // (2 * self.order)
        pen = np.concatenate(
            [[0.0]]
            + [np.full(2 * n_p, self.order_decay ** (m - 1)) for m in range(1, self.order + 1)]
        )
        A = F.T @ F + self.ridge * len(F) * np.diag(pen) + 1e-12 * len(F) * np.eye(F.shape[1])
        self.coef: FloatArray = np.asarray(np.linalg.solve(A, F.T @ (Ca / self.scale)), float)
        return self

    def predict(self, U: ArrayLike) -> FloatArray:
        """The fitted columns at ``U``: (k, n) -> (k, K)."""
        out: FloatArray = np.asarray(trig_features(U, self.order) @ self.coef * self.scale, float)
        return out
