"""A steering table for a flight computer: the optimal phase vector against the receiver's
bearing and depression angle as seen from the vehicle, for one flight condition.

* Directions: bearing = atan2(d_y, d_x) (0 ahead, positive to port) and depression =
  atan2(-d_z, hypot(d_x, d_y)) of the receiver's position d relative to the vehicle, in the
  acoustic frame, at the time it hears the sound (the position at which it samples the
  vehicle-fixed field: engine/flyover/path.py).
* Each cell is the phase vector (rotor 1 at 0) that minimises the tonal mean square there
  (A-weighted at the Doppler-shifted frequency by default, with the closed-form jitter), by
  exact coordinate steps on a 1-degree grid from several starts; among the starts within
  ``continuity_db`` of the best, the one nearest (on the torus) to the neighbouring cell's is
  kept, so that interpolating between cells stays in one basin where it can.
* :func:`make_lookup` interpolates bilinearly on the torus (every difference to the cell's
  first corner wrapped into the phase period): pure Python, no numpy, for an onboard computer.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from engine.acoustics.metrics import a_weighting_db
from engine.fastpath import FastPathSettings, fast_path
from engine.flight import FlightCondition
from engine.geometry import Vehicle
from engine.phases import phase_period_rad, wrap_phase_rad
from engine.typing import FloatArray

TABLE_RANGE_M = 300.0


@dataclass(frozen=True)
class SteeringTable:
    bearing_deg: list[float]
    depression_deg: list[float]
    phases_deg: list[list[list[float]]]  # [n_bearing][n_depression][n_rot]
    period_deg: float
    meta: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {
            "bearing_deg": self.bearing_deg,
            "depression_deg": self.depression_deg,
            "phases_deg": self.phases_deg,
            "period_deg": self.period_deg,
            "meta": self.meta,
        }

    def to_csv(self) -> str:
        buf = io.StringIO()
        n_rot = len(self.phases_deg[0][0])
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["bearing_deg", "depression_deg"] + [f"phase_deg_{i + 1}" for i in range(n_rot)])
        for i, b in enumerate(self.bearing_deg):
            for j, d in enumerate(self.depression_deg):
                w.writerow([repr(b), repr(d)] + [repr(v) for v in self.phases_deg[i][j]])
        return buf.getvalue()


def make_lookup(table: dict[str, Any]) -> Callable[[float, float], list[float]]:
    """A lookup function for :meth:`SteeringTable.to_json`'s document: ``f(bearing_deg,
    depression_deg)`` -> phase vector [deg], bilinear on the torus (every difference to the
    cell's first corner wrapped into the phase period). Bearing wraps around 360 deg;
    depression is clamped to the table. Dependency-free (plain Python floats and lists)."""
    bs = [float(b) for b in table["bearing_deg"]]
    ds = [float(d) for d in table["depression_deg"]]
    cells = [[list(map(float, p)) for p in row] for row in table["phases_deg"]]
    period = float(table["period_deg"])
    half = 0.5 * period
    nb, nd = len(bs), len(ds)
    b0, db = bs[0], bs[1] - bs[0]
    d0, dd, d_lo, d_hi = ds[0], ds[1] - ds[0], ds[0], ds[-1]
    n_rot = len(cells[0][0])
    rng = range(n_rot)

    def lookup(bearing_deg: float, depression_deg: float) -> list[float]:
        u = ((bearing_deg - b0) % 360.0) / db
        i0 = int(u)
        fu = u - i0
        i0 %= nb
        i1 = i0 + 1 if i0 + 1 < nb else 0
        dep = d_lo if depression_deg < d_lo else d_hi if depression_deg > d_hi else depression_deg
        v = (dep - d0) / dd
        j0 = int(v)
        if j0 > nd - 2:
            j0 = nd - 2
        fv = v - j0
        a, b = cells[i0][j0], cells[i1][j0]
        c, d = cells[i0][j0 + 1], cells[i1][j0 + 1]
        w_b, w_c, w_d = fu * (1 - fv), (1 - fu) * fv, fu * fv
        out = []
        for k in rng:
            a_k = a[k]
            x = (
                a_k
                + w_b * ((b[k] - a_k + half) % period - half)
                + w_c * ((c[k] - a_k + half) % period - half)
                + w_d * ((d[k] - a_k + half) % period - half)
            )
            out.append((x + half) % period - half)
        return out

    return lookup


def lookup_deg(table: dict[str, Any], bearing_deg: float, depression_deg: float) -> list[float]:
    """One lookup (builds the function each call: use :func:`make_lookup` in a loop)."""
    return make_lookup(table)(bearing_deg, depression_deg)


def direction_of(relative_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(bearing, depression) [deg] of relative positions (..., 3)."""
    d = np.asarray(relative_m, dtype=float)
    bearing = np.degrees(np.arctan2(d[..., 1], d[..., 0]))
    depression = np.degrees(np.arctan2(-d[..., 2], np.hypot(d[..., 0], d[..., 1])))
    return bearing, depression


def steering_table(
    vehicle: Vehicle,
    flight: FlightCondition,
    harmonics: np.ndarray,
    jitter_rad: float,
    a_weighted: bool = True,
    bearing_step_deg: float = 5.0,
    depression_deg: tuple[float, ...] = (10, 20, 30, 40, 50, 60, 70, 80, 90),
    n_starts: int = 6,
    continuity_db: float = 0.5,
    fast_settings: FastPathSettings | None = None,
    seed: int = 0,
) -> SteeringTable:
    """Tabulate the optimum phase vector (module docstring)."""
    bearings = np.arange(-180.0, 180.0, bearing_step_deg)
    deps = np.asarray(depression_deg, dtype=float)
    bb, dd = np.meshgrid(np.radians(bearings), np.radians(deps), indexing="ij")
    pts = TABLE_RANGE_M * np.stack(
        [np.cos(dd) * np.cos(bb), np.cos(dd) * np.sin(bb), -np.sin(dd)], axis=-1
    ).reshape(-1, 3)
    res = fast_path(vehicle, flight, pts, harmonics, settings=fast_settings)
    spec = res.spectra.spectra  # (n_rot, O, n_h)
    h = res.spectra.harmonics
    c = flight.atmosphere.speed_of_sound_m_s
    v = flight.velocity_m_s
    # a receiver at d hears sound emitted towards d - v r/c (medium at rest); its Mach number
    mach_r = (pts @ v) / (c * np.linalg.norm(pts, axis=-1))
    g = np.ones((pts.shape[0], h.size))
    if a_weighted:
        f_rx = h * vehicle.omega_rad_s / (2 * np.pi) / (1 - mach_r[:, None])
        g = 10.0 ** (a_weighting_db(f_rx) / 10.0)
    w = np.exp(-((h * jitter_rad) ** 2))
    unsync = 2 * (np.abs(spec) ** 2).sum(0)
    period = phase_period_rad(vehicle.n_blades)
    grid = np.arange(0.0, period, np.radians(1.0))
    n_rot, n_obs = spec.shape[0], spec.shape[1]

    def energy(ph: FloatArray) -> FloatArray:
        z = np.exp(1j * ph[:, :, None] * h)  # (O, n_rot, n_h)
        total = np.einsum("oih,ioh->oh", z, spec)
        ms = w * 2 * np.abs(total) ** 2 + (1 - w) * unsync
        out: FloatArray = (g * ms).sum(-1)
        return out

    rng = np.random.default_rng(seed)
    results = []
    values = []
    for s in range(n_starts):
        ph = (
            np.zeros((n_obs, n_rot))
            if s == 0
            else rng.uniform(-period / 2, period / 2, (n_obs, n_rot))
        )
        ph[:, 0] = 0.0
        for _ in range(10):
            for i in range(1, n_rot):
                z = np.exp(1j * ph[:, :, None] * h)
                terms = np.einsum("oih,ioh->ioh", z, spec)
                others = terms.sum(0) - terms[i]
                own = spec[i]
                c0 = (
                    g * (w * 2 * (np.abs(own) ** 2 + np.abs(others) ** 2) + (1 - w) * unsync)
                ).sum(-1)
                cn = g * w * 4 * own * np.conj(others)
                e = (
                    c0[:, None]
                    + (cn[:, None, :] * np.exp(1j * grid[None, :, None] * h)).sum(-1).real
                )
                ph[:, i] = grid[np.argmin(e, axis=1)]
        results.append(wrap_phase_rad(ph, vehicle.n_blades))
        values.append(energy(ph))
    cand = np.stack(results)  # (S, O, n_rot)
    val = np.stack(values)  # (S, O)
    ok = 10 * np.log10(val / val.min(0)) <= continuity_db
    cand_g = cand.reshape(n_starts, bearings.size, deps.size, n_rot)
    ok_g = ok.reshape(n_starts, bearings.size, deps.size)
    best_g = np.argmin(val, axis=0).reshape(bearings.size, deps.size)
    chosen = np.empty((bearings.size, deps.size, n_rot))
    for j in range(deps.size):  # continuation along bearing at each depression
        prev = None
        for ib in range(bearings.size):
            if prev is None:
                pick = best_g[ib, j]
            else:
                dist = np.abs(wrap_phase_rad(cand_g[:, ib, j] - prev, vehicle.n_blades)).sum(-1)
                dist = np.where(ok_g[:, ib, j], dist, np.inf)
                pick = int(np.argmin(dist))
            chosen[ib, j] = cand_g[pick, ib, j]
            prev = chosen[ib, j]
    meta = {
        "preset": vehicle.name,
        "flight": flight.mode,
        "airspeed_m_s": flight.airspeed_m_s,
        "climb_rate_m_s": flight.climb_rate_m_s,
        "jitter_deg": float(np.degrees(jitter_rad)),
        "a_weighted": a_weighted,
        "harmonics_kept": [int(x) for x in h],
        "range_m": TABLE_RANGE_M,
        "bearing": "atan2(y, x) of the receiver relative to the vehicle, 0 ahead, + to port",
        "depression": "angle of the receiver below the horizontal",
    }
    return SteeringTable(
        bearing_deg=[float(x) for x in bearings],
        depression_deg=[float(x) for x in deps],
        phases_deg=np.round(np.degrees(chosen), 6).tolist(),
        period_deg=float(np.degrees(period)),
        meta=meta,
    )


def table_schedule(
    table: dict[str, Any],
    relative_m: FloatArray,
    tau_s: FloatArray,
    knot_times_s: FloatArray,
    slew_rad_s: float,
    n_blades: int,
) -> FloatArray:
    """Knot phases (K, n_rot) [rad] of a table-steered pass: the table's vector for the
    receiver's direction at each knot, rate-limited to the slew limit (each step clamped on
    the torus)."""
    bearing, dep = direction_of(relative_m)  # (T,)
    idx = np.clip(np.searchsorted(tau_s, knot_times_s), 0, tau_s.size - 1)
    look = make_lookup(table)
    target = np.radians(np.array([look(float(bearing[k]), float(dep[k])) for k in idx]))
    out = np.empty_like(target)
    out[0] = target[0]
    dt = np.diff(knot_times_s)
    for k in range(1, target.shape[0]):
        step = wrap_phase_rad(target[k] - out[k - 1], n_blades)
        out[k] = out[k - 1] + np.clip(step, -slew_rad_s * dt[k - 1], slew_rad_s * dt[k - 1])
    res: FloatArray = wrap_phase_rad(out, n_blades)
    return res
