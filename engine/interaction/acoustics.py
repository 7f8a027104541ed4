"""Acoustics from the full-interaction loads.

Each rotor's element loads over the last simulated revolution become one
:class:`engine.acoustics.sources.CompactSources` with all of its blades listed as sources
(``identical_blades=1``: blades are no longer identical once the rotors interact), fed to the
engine's exact convected harmonic spectra (Farassat 1A in a uniformly moving medium).

* Synchronised field: the per-rotor spectra are summed as simulated, with the phases already
  in the simulation (every rotor started at its phase-vector azimuth), so no time-shift
  shortcut is applied: ``RotorSpectra.synchronized(zeros)``.
* Unsynchronised reference (paper 2.1.3): each rotor's field from the same simulation, summed
  on an energy basis.
* All shaft harmonics 1..n_harmonics are kept, not only multiples of the blade count.
"""

from __future__ import annotations

import numpy as np

from ..acoustics.metrics import spl_db
from ..acoustics.sources import CompactSources
from ..acoustics.spectra import harmonic_spectra
from ..acoustics.superposition import RotorSpectra
from ..flight import FlightCondition
from ..typing import ArrayLike
from .simulation import InteractionResult


def grouped_sources(
    position_m: np.ndarray,
    force_n: np.ndarray,
    volume_m3: np.ndarray,
    n_blades: int,
    per_blade: int | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One rotor's element sources merged spanwise into ``per_blade`` groups of adjacent
    elements per blade (None, or at least the element count: unchanged).

    position_m, force_n : (n_t, B * ne, 3); volume_m3 : (B * ne,).  A group carries the sum of
    its elements' forces and volumes (total loading and displaced volume conserved) at their
    centroid weighted by each element's mean |force| over the revolution (volume-weighted
    when the group carries no load), so the far field is unchanged to first order in the
    group's span over the acoustic wavelength.
    """
    n_t, n_src, _ = position_m.shape
    ne = n_src // n_blades
    if per_blade is None or per_blade >= ne:
        return position_m, force_n, volume_m3
    group = np.minimum(np.arange(ne) * per_blade // ne, per_blade - 1)  # element -> group
    onehot = (group[:, None] == np.arange(per_blade)[None, :]).astype(float)  # (ne, G)
    pos = position_m.reshape(n_t, n_blades, ne, 3)
    force = force_n.reshape(n_t, n_blades, ne, 3)
    vol = volume_m3.reshape(n_blades, ne)
    w = np.linalg.norm(force, axis=-1).mean(0)  # (B, ne) mean |force|
    w = np.where((w @ onehot)[:, group] > 0, w, vol)  # unloaded group: volume weights
    wg = w @ onehot  # (B, G)
    centroid = np.einsum("tbes,be,eg->tbgs", pos, w, onehot) / wg[None, :, :, None]
    f_g = np.einsum("tbes,eg->tbgs", force, onehot)
    return (
        centroid.reshape(n_t, -1, 3),
        f_g.reshape(n_t, -1, 3),
        (vol @ onehot).reshape(-1),
    )


def interaction_sources(
    result: InteractionResult,
    hubs_m: ArrayLike,
    directions: ArrayLike,
    sources_per_blade: int | None = None,
) -> list[CompactSources]:
    """One :class:`CompactSources` per rotor from a simulation's last revolution.

    Parameters
    ----------
    result : the simulation result (positions and forces on the fluid in the acoustic frame,
        sampled at t = k T + j T / n_t, i.e. uniformly over one shaft period from tau = 0).
    hubs_m : (n_rotors, 3) hub positions in the acoustic frame [m].
    directions : (n_rotors,) rotation directions (+1 CCW, -1 CW).
    sources_per_blade : merge each blade's elements into this many sources
        (:func:`grouped_sources`); None keeps every element.
    """
    period = 2 * np.pi / result.omega_rad_s
    hubs = np.asarray(hubs_m, dtype=float)
    n_blades = result.gamma_m2_s.shape[2]
    groups = [
        grouped_sources(
            result.positions_m[i],
            result.force_on_fluid_n[i],
            result.volume_m3[i],
            n_blades,
            sources_per_blade,
        )
        for i in range(result.positions_m.shape[0])
    ]
    return [
        CompactSources(
            period_s=period,
            position_m=groups[i][0],
            force_on_fluid_n=groups[i][1],
            volume_m3=groups[i][2],
            identical_blades=1,
            hub_m=hubs[i],
            direction=int(np.asarray(directions)[i]),
            axisymmetric=False,
        )
        for i in range(result.positions_m.shape[0])
    ]


def interaction_spectra(
    result: InteractionResult,
    hubs_m: ArrayLike,
    directions: ArrayLike,
    observers_m: ArrayLike,
    flight: FlightCondition,
    n_harmonics: int = 20,
    n_blades: int = 2,
    sources_per_blade: int | None = None,
) -> RotorSpectra:
    """Per-rotor complex spectra of all shaft harmonics 1..n_harmonics at the observers.

    Parameters
    ----------
    result, hubs_m, directions : as for :func:`interaction_sources`.
    observers_m : (n_obs, 3) observers in the acoustic frame [m].
    flight : flight condition (atmosphere, and the medium velocity -V of the wind-tunnel frame).
    n_harmonics : highest shaft harmonic kept (all of 1..n_harmonics).
    n_blades : blade count (recorded in the returned RotorSpectra).
    sources_per_blade : as for :func:`interaction_sources`.

    The phases are already in the sources: the synchronised field is
    ``spectra.synchronized(np.zeros(n_rotors))``.
    """
    if int(n_harmonics) < 1:
        raise ValueError("n_harmonics must be >= 1")
    atm = flight.atmosphere
    harm = np.arange(1, int(n_harmonics) + 1)
    obs = np.atleast_2d(np.asarray(observers_m, dtype=float))
    srcs = interaction_sources(result, hubs_m, directions, sources_per_blade)
    spec = np.stack(
        [
            harmonic_spectra(
                s, obs, harm, atm.density_kg_m3, atm.speed_of_sound_m_s, flight.medium_velocity_m_s
            )
            for s in srcs
        ]
    )
    return RotorSpectra(spec, harm, result.omega_rad_s, obs, int(n_blades))


def synchronized_spl_db(spectra: RotorSpectra) -> np.ndarray:
    """(n_obs,) tonal SPL of the field as simulated (all rotors summed coherently)."""
    return spl_db(spectra.mean_square_pa2(np.zeros(spectra.n_rotors)))


def unsynchronized_spl_db(spectra: RotorSpectra) -> np.ndarray:
    """(n_obs,) tonal SPL of the energy sum of the rotors' fields (paper 2.1.3)."""
    return spl_db(spectra.unsynchronized_mean_square_pa2())
