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

import numpy as np
from sklearn.gaussian_process.kernels import (
    Hyperparameter,
    Kernel,
    NormalizedKernelMixin,
    StationaryKernelMixin,
)

_SQRT5 = np.sqrt(5.0)


class PeriodicMatern52(StationaryKernelMixin, NormalizedKernelMixin, Kernel):
    """Anisotropic Matérn-5/2 kernel on the (cos, sin) embedding of period-1 variables.

    Parameters
    ----------
    length_scale : float or array of shape (n_vars,)
        Length scale(s) in embedding chord units (dimensionless; the chord between two points
        of a unit circle lies in [0, 2]). An array makes the kernel anisotropic.
    length_scale_bounds : pair of floats or "fixed"
        Bounds for the marginal-likelihood fit.
    """

    def __init__(self, length_scale=1.0, length_scale_bounds=(1e-2, 1e2)):
        self.length_scale = length_scale
        self.length_scale_bounds = length_scale_bounds

    @property
    def anisotropic(self):
        return np.iterable(self.length_scale) and len(self.length_scale) > 1

    @property
    def hyperparameter_length_scale(self):
        if self.anisotropic:
            return Hyperparameter(
                "length_scale", "numeric", self.length_scale_bounds, len(self.length_scale)
            )
        return Hyperparameter("length_scale", "numeric", self.length_scale_bounds)

    def _inv_sq_scale(self, d):
        ls = np.asarray(self.length_scale, dtype=float).reshape(-1)
        if ls.size not in (1, d):
            raise ValueError(f"PeriodicMatern52 has {ls.size} length scales for {d} variables")
        return np.broadcast_to(1.0 / (ls * ls), (d,))

    def __call__(self, X, Y=None, eval_gradient=False):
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

    def __repr__(self):
        ls = np.asarray(self.length_scale, dtype=float).reshape(-1)
        return f"{type(self).__name__}(length_scale=[{', '.join(f'{v:.3g}' for v in ls)}])"
