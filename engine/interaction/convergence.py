"""Develop the wake until the field is periodic: a convergence monitor on the sector means.

Instead of a fixed number of revolutions, the simulation marches revolution by revolution
from ``settings.min_revolutions`` on (after ``settings.isolated_revolutions`` marched
without interaction, in hover); after each one the synchronised and unsynchronised sector
means are evaluated on a thinned subset of the sectors' observers, and the march stops once
none of them moved by more than ``settings.convergence_db`` over the last revolution
(``settings.n_revolutions`` is the cap).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..acoustics.metrics import mean_db
from ..flight import FlightCondition
from ..observers import Sector
from .acoustics import interaction_spectra, synchronized_spl_db, unsynchronized_spl_db
from .simulation import Simulation
from .trim import BroydenTrim

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]

#: Observers of the monitor (a thinned subset of the sectors' observers).
MONITOR_OBSERVERS = 16
#: The trim with interaction starts once the sector means move by less than this many times
#: ``convergence_db`` per revolution (earlier, the young wake's drift spoils its Jacobian).
TRIM_START_FACTOR = 10.0


def needed_observers(observers_m: FloatArray, sectors: Sequence[Sector]) -> IntArray:
    """Indices of the observers that lie in at least one sector (all without sectors)."""
    if not sectors:
        return np.arange(observers_m.shape[0])
    mask = np.zeros(observers_m.shape[0], dtype=bool)
    for s in sectors:
        mask |= s.contains(observers_m)
    return np.flatnonzero(mask) if mask.any() else np.arange(observers_m.shape[0])


def sector_means(
    sim: Simulation,
    observers_m: FloatArray,
    sectors: Sequence[Sector],
    flight: FlightCondition,
    n_harmonics: int,
) -> FloatArray:
    """(2, n_sectors + 1) synchronised and unsynchronised sector means [dB] of the last
    revolution (eq. 12), the last column over all the observers; NaN for a sector without
    observers."""
    res = sim.result()
    spec = interaction_spectra(
        res,
        res.hubs_m,
        res.directions,
        observers_m,
        flight,
        n_harmonics,
        sim.pb.n_b,
        sim.settings.acoustic_sources_per_blade,
    )
    out = np.full((2, len(sectors) + 1), np.nan)
    for k, values in enumerate((synchronized_spl_db(spec), unsynchronized_spl_db(spec))):
        for j, s in enumerate(sectors):
            m = s.contains(observers_m)
            if np.any(m):
                out[k, j] = float(mean_db(values[m]))
        out[k, -1] = float(mean_db(values))
    return out


def develop_wake(
    sim: Simulation,
    observers_m: FloatArray,
    sectors: Sequence[Sector],
    flight: FlightCondition,
    n_harmonics: int,
    make_trim: Callable[[Simulation], BroydenTrim] | None = None,
    max_trim_iterations: int = 0,
) -> tuple[list[float], BroydenTrim | None]:
    """March ``sim`` until the sector means are periodic (see the module docstring), trimming
    on the way.

    With ``make_trim``, the Broyden trim with interaction starts once a revolution moved no
    sector mean by more than ``TRIM_START_FACTOR * convergence_db`` (or at ``n_revolutions``)
    and takes its steps (at most ``max_trim_iterations``, one revolution each) while the wake
    develops; the residuals are re-evaluated after every revolution, so a drift past the
    tolerance gets another step.  The march stops once the sector means moved by at most
    ``settings.convergence_db`` over a revolution and the trim is done (converged or out of
    iterations), or at ``n_revolutions`` with the trim done, and never runs past
    ``n_revolutions + max_trim_iterations``.

    Returns the largest change of any monitored sector mean [dB] after each revolution from
    ``min_revolutions`` on, and the trim (None without ``make_trim``).
    """
    settings = sim.settings
    tol = settings.convergence_db
    assert tol is not None, "develop_wake needs settings.convergence_db"
    idx = needed_observers(observers_m, sectors)
    stride = max(1, -(-idx.size // MONITOR_OBSERVERS))
    mon = observers_m[idx[::stride]]
    n_iso = settings.spinup_revolutions(flight) if sim.n == 0 else 0
    if n_iso:
        sim.advance(n_iso, interaction=False)
    n_first = min(settings.min_revolutions, settings.n_revolutions - n_iso) - 1
    if n_first >= 1:
        sim.advance(n_first)
    trim = None
    if make_trim is not None:
        if n_first < 1:
            sim.advance(1)
        trim = make_trim(sim)
    prev = sector_means(sim, mon, sectors, flight, n_harmonics) if sim.n else None
    history: list[float] = []
    cap = settings.n_revolutions + (max_trim_iterations if trim is not None else 0)
    change = np.inf
    while sim.n // sim.n_rev < cap:
        # trim steps once the field is nearly periodic (or the development cap is reached)
        ready = change <= TRIM_START_FACTOR * tol or sim.n // sim.n_rev >= settings.n_revolutions
        stepping = (
            ready
            and trim is not None
            and not trim.converged
            and trim.iterations < max_trim_iterations
        )
        if stepping:
            assert trim is not None
            trim.step(sim)
        sim.advance(1)
        if trim is not None:
            trim.update(sim) if stepping else trim.refresh(sim)
        now = sector_means(sim, mon, sectors, flight, n_harmonics)
        change = float(np.nanmax(np.abs(now - prev))) if prev is not None else np.inf
        history.append(change)
        prev = now
        trim_done = trim is None or trim.converged or trim.iterations >= max_trim_iterations
        if trim_done and (change <= tol or sim.n // sim.n_rev >= settings.n_revolutions):
            break
    return history, trim
