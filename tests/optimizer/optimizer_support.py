"""Helpers shared by the optimizer tests (imported as ``optimizer_support``)."""

from __future__ import annotations

import numpy as np

from optimizer import OptimizeResult, minimize

#: the period [deg] of the test problems (a two-bladed rotor's phase)
PERIOD = 180.0


def run_3d(fun, method, budget, seed, **kw) -> OptimizeResult:
    """``optimizer.minimize`` on a 3-variable problem of period :data:`PERIOD`."""
    return minimize(
        fun_batch=fun, n_vars=3, period_deg=PERIOD, method=method, budget=budget, seed=seed, **kw
    )


def assert_kernel_gradient_matches_finite_difference(kernel, U, h=1e-6, atol=1e-7) -> None:
    """The kernel's analytic d K / d theta_d (theta: log hyper-parameters) against central
    differences of K in theta_d, for every hyper-parameter d."""
    _, G = kernel(U, eval_gradient=True)
    assert G.shape[-1] == len(kernel.theta)
    for d in range(len(kernel.theta)):
        th = kernel.theta.copy()
        th[d] += h
        Kp = kernel.clone_with_theta(th)(U)
        th[d] -= 2 * h
        Km = kernel.clone_with_theta(th)(U)
        assert np.allclose(G[..., d], (Kp - Km) / (2 * h), atol=atol)
