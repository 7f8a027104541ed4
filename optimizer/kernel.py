"""A periodic, anisotropic Matérn-5/2 kernel for scikit-learn's GaussianProcessRegressor.

The variables live on a torus of period 1 (unit coordinates). Each variable ``u_d`` is embedded
as ``(cos 2 pi u_d, sin 2 pi u_d)``; the chord distance in the embedding is
``2 |sin(pi (u_d - u'_d))|``. The kernel is the Matérn-5/2 function of the scaled distance

    r^2 = sum_d 4 sin^2(pi (u_d - u'_d)) / l_d^2,
    k(r) = (1 + sqrt(5) r + 5 r^2 / 3) exp(-sqrt(5) r),

i.e. exactly an anisotropic Matérn on the (cos, sin) embedding with one length scale per
variable (shared by its cos and sin coordinates). It is positive definite because it is a
Matérn kernel evaluated on embedded points. The gradient with respect to ``log l_d`` is

    dk / d log l_d = (5/3) (1 + sqrt(5) r) exp(-sqrt(5) r) * 4 sin^2(pi du_d) / l_d^2,

which scikit-learn's marginal-likelihood optimiser uses.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from sklearn.gaussian_process.kernels import (
    Hyperparameter,
    Kernel,
    NormalizedKernelMixin,
    StationaryKernelMixin,
)

_SQRT5 = np.sqrt(5.0)


class PeriodicMatern52(StationaryKernelMixin, NormalizedKernelMixin, Kernel):  # type: ignore[misc]
    """Anisotropic Matérn-5/2 kernel on the (cos, sin) embedding of period-1 variables.

    Parameters
    ----------
    length_scale : float or array of shape (n_vars,)
        Length scale(s) in embedding chord units (dimensionless; the chord between two points
        of a unit circle lies in [0, 2]). An array makes the kernel anisotropic.
    length_scale_bounds : pair of floats or "fixed"
        Bounds for the marginal-likelihood fit.
    """

    def __init__(self, length_scale: Any = 1.0, length_scale_bounds: Any = (1e-2, 1e2)) -> None:
        self.length_scale = length_scale
        self.length_scale_bounds = length_scale_bounds

    @property
    def anisotropic(self) -> bool:
        return bool(np.ndim(self.length_scale) > 0 and np.size(self.length_scale) > 1)

    @property
    def hyperparameter_length_scale(self) -> Any:
        if self.anisotropic:
            return Hyperparameter(
                "length_scale", "numeric", self.length_scale_bounds, len(self.length_scale)
            )
        return Hyperparameter("length_scale", "numeric", self.length_scale_bounds)

    def _inv_sq_scale(self, d: int) -> np.ndarray:
        ls = np.asarray(self.length_scale, dtype=float).reshape(-1)
        if ls.size not in (1, d):
            raise ValueError(f"PeriodicMatern52 has {ls.size} length scales for {d} variables")
        return np.broadcast_to(1.0 / (ls * ls), (d,))

    def __call__(
        self, X: ArrayLike, Y: ArrayLike | None = None, eval_gradient: bool = False
    ) -> Any:
        X = np.atleast_2d(X)
        if Y is None:
            Y = X
        elif eval_gradient:
            raise ValueError("gradient can only be evaluated when Y is None")
        Y = np.atleast_2d(Y)
        w = self._inv_sq_scale(X.shape[1])
        # embedding: 4 sin^2(pi (a - b)) = 2 - 2 (cos 2 pi a cos 2 pi b + sin 2 pi a sin 2 pi b)
        cx, sx = np.cos(2 * np.pi * X), np.sin(2 * np.pi * X)
        cy, sy = np.cos(2 * np.pi * Y), np.sin(2 * np.pi * Y)
        if not eval_gradient:
            r2 = 2.0 * w.sum() - 2.0 * ((cx * w) @ cy.T + (sx * w) @ sy.T)
            r = np.sqrt(np.maximum(r2, 0.0))
            return (1.0 + _SQRT5 * r + (5.0 / 3.0) * r * r) * np.exp(-_SQRT5 * r)
        D = 2.0 - 2.0 * (cx[:, None, :] * cy[None, :, :] + sx[:, None, :] * sy[None, :, :])
        D = np.maximum(D, 0.0) * w  # (n, m, d): 4 sin^2(pi du_d) / l_d^2
        r = np.sqrt(D.sum(axis=-1))
        e = np.exp(-_SQRT5 * r)
        K = (1.0 + _SQRT5 * r + (5.0 / 3.0) * r * r) * e
        if self.hyperparameter_length_scale.fixed:
            return K, np.empty((X.shape[0], X.shape[0], 0))
        G = ((5.0 / 3.0) * (1.0 + _SQRT5 * r) * e)[..., None] * D
        if not self.anisotropic:
            G = G.sum(axis=-1, keepdims=True)
        return K, G

    def __repr__(self) -> str:
        ls = np.asarray(self.length_scale, dtype=float).reshape(-1)
        return f"{type(self).__name__}(length_scale=[{', '.join(f'{v:.3g}' for v in ls)}])"


def pairwise_differences(U: ArrayLike) -> np.ndarray:
    """The variables and their pairwise differences: (k, n) -> (k, n + n (n - 1) / 2).

    Read ``u_1..u_n`` as the offsets of n + 1 periodic quantities from a reference fixed at 0;
    then these columns are every pairwise difference of the n + 1 quantities.
    """
    A = np.atleast_2d(np.asarray(U, dtype=float))
    i, j = np.triu_indices(A.shape[1], 1)
    return np.concatenate([A, A[:, i] - A[:, j]], axis=1)


class PairwiseFourier(StationaryKernelMixin, Kernel):  # type: ignore[misc]
    """Finite-rank kernel of trigonometric polynomials in the pairwise differences.

    With ``d_p(u)`` the columns of :func:`pairwise_differences` (P of them),

        k(u, u') = sum_{m=1..M} w_m / P  sum_p cos(2 pi m (d_p(u) - d_p(u'))),

    i.e. Bayesian linear regression on the features ``cos 2 pi m d_p``, ``sin 2 pi m d_p`` with
    prior variance ``w_m / P`` at order m. A function of the form
    ``c + sum_p sum_m a_pm cos(2 pi m d_p) + b_pm sin(2 pi m d_p)`` (a quadratic form in the
    unit phasors of n + 1 oscillators, one of them the reference) lies exactly in its span.
    The weights are fitted by maximum marginal likelihood (gradient in ``log w_m`` is the
    order-m term itself). Period 1 in every variable by construction; positive semi-definite.

    Parameters
    ----------
    weights : sequence of float
        Prior variance of each order 1..M (its length sets M).
    weights_bounds : pair of floats or "fixed"
    """

    def __init__(self, weights: Any = (1.0,), weights_bounds: Any = (1e-6, 1e3)) -> None:
        self.weights = weights
        self.weights_bounds = weights_bounds

    @property
    def hyperparameter_weights(self) -> Any:
        return Hyperparameter(
            "weights", "numeric", self.weights_bounds, len(np.atleast_1d(self.weights))
        )

    def _orders(self, X: np.ndarray, Y: np.ndarray | None) -> tuple[np.ndarray, list[np.ndarray]]:
        w = np.atleast_1d(np.asarray(self.weights, dtype=float))
        dx = 2.0 * np.pi * pairwise_differences(X)
        dy = dx if Y is None else 2.0 * np.pi * pairwise_differences(Y)
        scale = 1.0 / dx.shape[1]
        terms = []
        for m in range(1, w.size + 1):
            cx, sx, cy, sy = np.cos(m * dx), np.sin(m * dx), np.cos(m * dy), np.sin(m * dy)
            terms.append(scale * (cx @ cy.T + sx @ sy.T))
        return w, terms

    def __call__(
        self, X: ArrayLike, Y: ArrayLike | None = None, eval_gradient: bool = False
    ) -> Any:
        if Y is not None and eval_gradient:
            raise ValueError("gradient can only be evaluated when Y is None")
        w, terms = self._orders(np.atleast_2d(X), None if Y is None else np.atleast_2d(Y))
        K = sum(wm * t for wm, t in zip(w, terms, strict=True))
        if not eval_gradient:
            return K
        if self.hyperparameter_weights.fixed:
            return K, np.empty(K.shape + (0,))
        return K, np.stack([wm * t for wm, t in zip(w, terms, strict=True)], axis=-1)

    def diag(self, X: ArrayLike) -> np.ndarray:
        w = np.atleast_1d(np.asarray(self.weights, dtype=float))
        return np.full(len(np.atleast_2d(X)), float(w.sum()))

    def __repr__(self) -> str:
        w = np.atleast_1d(np.asarray(self.weights, dtype=float))
        return f"{type(self).__name__}(weights=[{', '.join(f'{v:.3g}' for v in w)}])"
