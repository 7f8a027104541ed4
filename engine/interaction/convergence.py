"""Develop the wake until the field is periodic: a convergence monitor on the sector means.

Instead of a fixed number of revolutions, the simulation marches revolution by revolution
from ``settings.min_revolutions`` on; after each one the synchronised and unsynchronised sector
means are evaluated on a thinned subset of the sectors' observers, and the march stops once
none of them moved by more than ``settings.convergence_db`` over the last revolution
(``settings.n_revolutions`` is the cap).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..acoustics.metrics import mean_db
from ..flight import FlightCondition
from ..observers import Sector
from .acoustics import interaction_spectra, synchronized_spl_db, unsynchronized_spl_db
from .simulation import Simulation

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]

#: Observers of the monitor (a thinned subset of the sectors' observers).
MONITOR_OBSERVERS = 120


def needed_observers(observers_m: FloatArray, sectors: Sequence[Sector]) -> IntArray:
    """Indices of the observers that lie in at least one sector (all without sectors)."""
    if not sectors:
        return np.arange(observers_m.shape[0])
    mask = np.zeros(observers_m.shape[0], dtype=bool)
    for s in sectors:
        mask |= s.mask(observers_m)
    return np.flatnonzero(mask)


def sector_means(
    sim: Simulation,
    observers_m: FloatArray,
    sectors: Sequence[Sector],
    flight: FlightCondition,
    n_harmonics: int,
) -> FloatArray:
    """(2, n_sectors) synchronised and unsynchronised sector means [dB] of the last revolution
    (eq. 12); NaN for a sector without observers."""
    res = sim.result()
    spec = interaction_spectra(
        res, res.hubs_m, res.directions, observers_m, flight, n_harmonics, sim.pb.n_b
    )
    out = np.full((2, len(sectors)), np.nan)
    for k, values in enumerate((synchronized_spl_db(spec), unsynchronized_spl_db(spec))):
        for j, s in enumerate(sectors):
            m = s.mask(observers_m)
            if np.any(m):
                out[k, j] = float(mean_db(values[m]))
    return out


def develop_wake(
    sim: Simulation,
    observers_m: FloatArray,
    sectors: Sequence[Sector],
    flight: FlightCondition,
    n_harmonics: int,
) -> list[float]:
    """March ``sim`` until the sector means are periodic (see the module docstring), or for
    exactly ``settings.n_revolutions`` revolutions when ``settings.convergence_db`` is None.

    Returns the largest change of any monitored sector mean [dB] after each checked
    revolution (empty for a fixed march).
    """
    settings = sim.settings
    tol = settings.convergence_db
    if tol is None or settings.n_revolutions <= settings.min_revolutions:
        sim.advance(settings.n_revolutions)
        return []
    idx = needed_observers(observers_m, sectors)
    stride = max(1, -(-idx.size // MONITOR_OBSERVERS))
    mon = observers_m[idx[::stride]]
    sim.advance(settings.min_revolutions - 1)
    prev = sector_means(sim, mon, sectors, flight, n_harmonics)
    history: list[float] = []
    for _ in range(settings.n_revolutions - settings.min_revolutions + 1):
        sim.advance(1)
        now = sector_means(sim, mon, sectors, flight, n_harmonics)
        change = float(np.nanmax(np.abs(now - prev)))
        history.append(change)
        if change <= tol:
            break
        prev = now
    return history
