"""The black-box phase problems of ``bench_optimizer.py --blackbox``.

Every problem is handed to the optimisers as a scalar function of the phase variables
(degrees, period 360/B, rotor 1 the reference at 0): no method sees the observers' mean
squares. The suite:

* ``analytic-quad-s*`` / ``analytic-hex-s*``: the paper's hover sector problems (analytic
  model), the quadrotor and the hexarotor;
* ``fast-hex-level-s*``: the hexarotor in level flight at 28.33 m/s (the fast path:
  trimmed blade-element loads), a level-flight sector;
* ``penta-unequal``: 5 rotors on unequal arms (hub radii 2.6-3.6 m, uneven azimuths), hover,
  analytic model;
* ``octo``: 8 rotors on a 4.6 m ring, hover, analytic model;
* ``compact-4`` / ``compact-6``: an objective of this bench's own, not built on the engine:
  each blade a compact rotating point source (Gutin's far field: harmonic m of a B-bladed
  rotor radiates ``J_mB(m B M sin theta) exp(i m B (phi - psi))``, thrust dipole ``cos theta``
  plus a torque term), 4 and 6 rotors, the mean over a 40-degree ground sector of the SPL in
  dB.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
from scipy.special import jv

from engine.case import Case, compute_field, paper_case
from engine.flight import paper_hover
from engine.geometry import Rotor, Vehicle
from engine.observers import Sector, paper_plane, sector_set
from engine.presets import preset_blade, quadrotor
from studies.sector import SectorProblem


class Problem:
    """A named scalar phase problem: ``batch(X_deg (k, n)) -> (k,)`` dB."""

    def __init__(self, name, n_vars, period_deg, batch, describe):
        self.name, self.n_vars, self.period_deg = name, n_vars, period_deg
        self.batch = batch
        self.key = hashlib.sha256(describe.encode()).hexdigest()[:12]

    def scalar(self):
        return lambda x: float(self.batch(np.asarray(x, float)[None, :])[0])


def _sector_problem(name, field, sector):
    prob = SectorProblem(field, sector)
    desc = f"{name} {field.case.field_hash()} {sector.az_min_deg} {sector.az_max_deg}"
    return Problem(name, prob.n_vars, prob.period_deg, prob.objective_batch, desc)


def _vehicle(name, hubs_xy, mass_kg):
    base = quadrotor()
    r0 = base.rotors[0]
    rotors = tuple(
        Rotor(
            blade=preset_blade(),
            n_blades=r0.n_blades,
            omega_rad_s=r0.omega_rad_s,
            direction=1 if i % 2 == 0 else -1,
            hub_m=np.array([x, y, 0.0]),
            collective_rad=r0.collective_rad,
        )
        for i, (x, y) in enumerate(hubs_xy)
    )
    return Vehicle(
        name=name,
        rotors=rotors,
        mass_kg=mass_kg,
        cg_m=base.cg_m,
        fuselage_drag_area_m2=base.fuselage_drag_area_m2,
        fuselage_cp_m=base.fuselage_cp_m,
        boom_drag_area_m2=base.boom_drag_area_m2,
    )


def _hover_field(vehicle):
    flight = paper_hover()
    plane = paper_plane("hover", None, flight.height_above_ground_m)
    case = Case(vehicle=vehicle, flight=flight, plane=plane, sectors=tuple(sector_set("hover")))
    return compute_field(case)


def compact_sources(n_rotors, seed, sector_deg=(20.0, 60.0)):
    """The bench's own objective: compact rotating sources, B = 2, tip Mach 0.55, 3 blade
    harmonics, hubs on a 2.4 m ring with a seeded jitter, alternating directions, observers on
    a 41 x 41 ground grid 30 m below (80 m square), target the 40-degree sector."""
    rng = np.random.default_rng(seed)
    B, mach, radius, c = 2, 0.55, 0.9, 340.0
    omega = mach * c / radius
    az = np.linspace(0, 2 * np.pi, n_rotors, endpoint=False) + rng.uniform(-0.15, 0.15, n_rotors)
    ring = 2.4 + rng.uniform(-0.2, 0.2, n_rotors)
    hubs = np.stack([ring * np.cos(az), ring * np.sin(az), np.zeros(n_rotors)], 1)
    spin = np.where(np.arange(n_rotors) % 2 == 0, 1.0, -1.0)
    thrust = 1.0 + rng.uniform(-0.1, 0.1, n_rotors)
    g = np.linspace(-40.0, 40.0, 41)
    X, Yg = np.meshgrid(g, g, indexing="ij")
    obs = np.stack([X.ravel(), Yg.ravel(), np.full(X.size, -30.0)], 1)
    oaz = np.degrees(np.arctan2(obs[:, 1], obs[:, 0]))
    inside = (oaz >= sector_deg[0]) & (oaz <= sector_deg[1]) & (np.hypot(obs[:, 0], obs[:, 1]) > 5)
    obs = obs[inside]
    d = obs[None, :, :] - hubs[:, None, :]  # (N, K, 3)
    dist = np.linalg.norm(d, axis=-1)
    sin_t = np.hypot(d[..., 0], d[..., 1]) / dist
    cos_t = -d[..., 2] / dist
    phi = np.arctan2(d[..., 1], d[..., 0])
    P = []  # (m, N, K) complex amplitude at phase 0
    for m in (1, 2, 3):
        mb = m * B
        k = mb * omega / c
        arg = mb * 0.8 * mach * sin_t
        amp = thrust[:, None] * (cos_t - 0.3 * mb / (k * 0.8 * radius)) * jv(mb, arg)
        ph = mb * spin[:, None] * (phi - np.pi / 2) - k * dist
        P.append(amp * np.exp(1j * ph) / dist)
    P = np.array(P)
    mbs = np.array([2.0, 4.0, 6.0])

    def batch(X_deg):
        X = np.atleast_2d(np.asarray(X_deg, float))
        psi = np.radians(np.concatenate([np.zeros((len(X), 1)), X], 1))  # (k, N)
        rot = np.exp(-1j * mbs[None, :, None] * spin[None, None, :] * psi[:, None, :])  # (k,m,N)
        p = np.einsum("kmn,mnj->kmj", rot, P)
        ms = 0.5 * np.sum(np.abs(p) ** 2, axis=1) + 1e-16
        out = np.mean(10.0 * np.log10(ms / 4e-10), axis=1)
        return out

    desc = f"compact {n_rotors} {seed} {sector_deg} v1"
    return Problem(f"compact-{n_rotors}", n_rotors - 1, 360.0 / B, batch, desc)


def suite(names=None):
    """The problems by name (all when ``names`` is None); fields computed on demand."""
    makers = {
        "analytic-quad-s0": lambda: _paper("quadrotor", "hover", 0),
        "analytic-quad-s4": lambda: _paper("quadrotor", "hover", 4),
        "analytic-hex-s0": lambda: _paper("hexarotor", "hover", 0),
        "analytic-hex-s4": lambda: _paper("hexarotor", "hover", 4),
        "fast-hex-level-s0": lambda: _paper("hexarotor", "level", 0),
        "penta-unequal": _penta,
        "octo": _octo,
        "compact-4": lambda: compact_sources(4, 1),
        "compact-6": lambda: compact_sources(6, 2),
    }
    chosen = list(makers) if names is None else names
    unknown = [n for n in chosen if n not in makers]
    if unknown:
        raise SystemExit(f"unknown black-box problem(s) {unknown}; known: {list(makers)}")
    return {n: makers[n]() for n in chosen}


_CACHE: dict[tuple, object] = {}


def _paper(preset_name, mode, i):
    key = (preset_name, mode)
    if key not in _CACHE:
        _CACHE[key] = compute_field(paper_case(preset_name, mode))
    field = _CACHE[key]
    tag = {"hover": "analytic", "level": "fast"}[mode]
    short = {"quadrotor": "quad", "hexarotor": "hex"}[preset_name]
    name = f"{tag}-{short}{'-level' if mode == 'level' else ''}-s{i}"
    return _sector_problem(name, field, field.sectors[i])


def _penta():
    az = np.radians([0.0, 68.0, 150.0, 212.0, 290.0])
    arm = np.array([2.6, 3.1, 3.6, 2.9, 3.3])
    vehicle = _vehicle("penta-unequal", np.stack([arm * np.cos(az), arm * np.sin(az)], 1), 375.0)
    return _sector_problem("penta-unequal", _hover_field(vehicle), Sector.from_degrees(-30, 30))


def _octo():
    az = np.radians(np.arange(8) * 45.0 + 22.5)
    vehicle = _vehicle("octo", 4.6 * np.stack([np.cos(az), np.sin(az)], 1), 600.0)
    return _sector_problem("octo", _hover_field(vehicle), Sector.from_degrees(60, 120))


def describe(problems):
    return ", ".join(f"{p.name} (n={p.n_vars})" for p in problems.values())


def descend(problem, u0, maxiter=300):
    """One L-BFGS-B descent on the true objective from ``u0`` (unit coordinates, period 1),
    with central-difference gradients (step 1e-6 of the period): ``(u, value, evaluations)``.
    The objectives of the suite are smooth, so it ends at the bottom of the basin it starts in."""
    from scipy.optimize import minimize

    n, h = problem.n_vars, 1e-6
    steps = np.eye(n) * h

    def value_and_gradient(u):
        v = problem.batch(np.vstack([u[None, :], u + steps, u - steps]) * problem.period_deg)
        return float(v[0]), (v[1 : n + 1] - v[n + 1 :]) / (2.0 * h)

    res = minimize(
        value_and_gradient,
        np.asarray(u0, float),
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": maxiter},
    )
    return res.x, float(res.fun), int(res.nfev) * (2 * n + 1)


__all__ = ["Problem", "suite", "compact_sources", "describe", "descend", "math"]
