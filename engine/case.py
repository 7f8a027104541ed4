"""A case — vehicle, flight, observers, sectors, model — and its per-rotor field.

``compute_field(case)`` runs the chain vehicle + flight -> loads -> per-rotor spectra once;
every phase vector afterwards costs only the harmonic sum (engine.acoustics.superposition).
Results are cached in memory by the case's content hash, so a sweep over many sectors of the
same case computes the spectra once.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import __version__
from .acoustics.metrics import a_weighting_db, absorption_db_per_m, image_observers_m
from .acoustics.sources import rotor_sources
from .acoustics.spectra import harmonic_spectra
from .acoustics.superposition import RotorSpectra
from .analytic import (
    DEFAULT_FIGURE_OF_MERIT,
    DEFAULT_SOURCE_RADIUS_OVER_R,
    analytic_vehicle_loads,
    reference_rotors,
)
from .flight import FlightCondition, paper_hover, paper_level
from .geometry import Vehicle
from .hashing import content_hash
from .limits import check_vehicle_tip_mach
from .observers import Hemisphere, ObserverGrid, Sector, hemisphere, paper_plane, sector_set
from .presets import preset
from .typing import ComplexArray, FloatArray, IntArray

MODELS = ("analytic", "fast", "frozen")


def default_model(flight_mode: str) -> str:
    """The paper's model for a flight mode: the analytic model in hover, the blade-element
    fast path otherwise."""
    return "analytic" if flight_mode == "hover" else "fast"


def check_model(model: str, flight_mode: str) -> None:
    """``ValueError`` unless ``model`` can compute ``flight_mode`` (the analytic model is
    hover-only, paper 2.2)."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if model == "analytic" and flight_mode != "hover":
        raise ValueError(
            "the analytic model is limited to hover (paper 2.2); use model 'fast' in forward flight"
        )


@dataclass(frozen=True, eq=False)
class Case:
    """Everything that fixes a per-rotor field.

    Parameters
    ----------
    vehicle, flight : the aircraft and its flight condition.
    plane : ground-plane observers.
    sectors : the sector set evaluated for this case.
    model : "analytic" (paper 2.2, hover only), "fast" (blade-element loads, every rotor
        isolated) or "frozen" (one full-interaction simulation's spectra, frozen for other
        phases: ``engine.interaction.frozen.frozen_field``, not ``compute_field``).
    n_harmonics : shaft harmonics 1..n_harmonics are kept (n_harmonics / B BPF multiples).
    source_radius_over_R, figure_of_merit : analytic-model settings.
    hemisphere_radius_m : radius of the sound-power hemisphere, or None.
    a_weighting, absorption, ground_reflection : options, off by default as in the paper.
    """

    vehicle: Vehicle
    flight: FlightCondition
    plane: ObserverGrid
    sectors: tuple[Sector, ...] = ()
    model: str = "analytic"
    n_harmonics: int = 20
    source_radius_over_R: float = DEFAULT_SOURCE_RADIUS_OVER_R
    figure_of_merit: float = DEFAULT_FIGURE_OF_MERIT
    hemisphere_radius_m: float | None = None
    a_weighting: bool = False
    absorption: bool = False
    ground_reflection: bool = False

    def __post_init__(self) -> None:
        check_model(self.model, self.flight.mode)
        if int(self.n_harmonics) != self.n_harmonics or not 1 <= self.n_harmonics <= 200:
            raise ValueError("n_harmonics must be an integer in 1..200")
        check_vehicle_tip_mach(self.vehicle, self.flight)
        object.__setattr__(self, "sectors", tuple(self.sectors))

    def content_hash(self) -> str:
        """SHA-256 over every number of the case, its sector set included."""
        return content_hash(self)

    def field_hash(self) -> str:
        """SHA-256 over every number that determines the per-rotor field: the case without
        its sector set (the key of the field caches, reported as ``field_hash``)."""
        return content_hash(replace(self, sectors=()))

    @property
    def harmonics(self) -> IntArray:
        """Shaft harmonics that can be non-zero: multiples of B (the others cancel exactly
        between identical, equally spaced blades)."""
        b = self.vehicle.n_blades
        n = np.arange(1, self.n_harmonics + 1)
        out: IntArray = n[n % b == 0]
        return out


def paper_case(
    preset_name: str = "quadrotor",
    flight_mode: str = "hover",
    airspeed_m_s: float = 28.33,
    model: str | None = None,
    grid_spacing_m: float | None = None,
    n_harmonics: int = 20,
    **options: Any,
) -> Case:
    """The paper's hover (Table 3) or level-flight (Table 5) case for a preset, with its ground
    plane and sector set."""
    vehicle = preset(preset_name)
    if flight_mode == "hover":
        flight = paper_hover()
    elif flight_mode == "level":
        flight = paper_level(airspeed_m_s)
    else:
        raise ValueError(f"the paper's cases are 'hover' and 'level', got {flight_mode!r}")
    plane = paper_plane(flight_mode, grid_spacing_m, flight.height_above_ground_m)
    model = model or default_model(flight_mode)
    return Case(
        vehicle=vehicle,
        flight=flight,
        plane=plane,
        sectors=tuple(sector_set(flight_mode)),
        model=model,
        n_harmonics=n_harmonics,
        **options,
    )


@dataclass(frozen=True, eq=False)
class CaseField:
    """The per-rotor spectra of a case on its plane (and hemisphere), ready for any phase."""

    case: Case
    spectra: RotorSpectra
    hemisphere: Hemisphere | None = None
    hemisphere_spectra: RotorSpectra | None = None
    trim: object = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def plane(self) -> ObserverGrid:
        return self.case.plane

    @property
    def sectors(self) -> tuple[Sector, ...]:
        return self.case.sectors

    @property
    def n_blades(self) -> int:
        return self.case.vehicle.n_blades

    @property
    def n_rotors(self) -> int:
        return self.case.vehicle.n_rotors


def _raw_rotor_spectra(case: Case, observers_m: FloatArray) -> tuple[ComplexArray, object]:
    """(n_rot, n_obs, n_h) spectra of the case's model at the given observers, plus trim."""
    atm = case.flight.atmosphere
    harm = case.harmonics
    if case.model == "analytic":
        loads, _ = analytic_vehicle_loads(
            case.vehicle,
            atm,
            source_radius_over_R=case.source_radius_over_R,
            figure_of_merit=case.figure_of_merit,
        )
        spec = np.stack(
            [
                harmonic_spectra(
                    rotor_sources(rotor, ld),
                    observers_m,
                    harm,
                    atm.density_kg_m3,
                    atm.speed_of_sound_m_s,
                    case.flight.medium_velocity_m_s,
                )
                for rotor, ld in zip(reference_rotors(case.vehicle), loads, strict=False)
            ]
        )
        return spec, None
    from .fastpath import fast_path

    res = fast_path(case.vehicle, case.flight, observers_m, harm)
    return res.spectra.spectra, res.trim


def _corrected(case: Case, observers_m: FloatArray) -> tuple[RotorSpectra, object]:
    """Spectra with the optional ground image, absorption and A-weighting applied."""
    spec, trim = _raw_rotor_spectra(case, observers_m)
    if case.ground_reflection:
        ground_z = -case.flight.height_above_ground_m
        image, _ = _raw_rotor_spectra(case, image_observers_m(observers_m, ground_z))
        spec = spec + image
    atm = case.flight.atmosphere
    freq = case.harmonics * case.vehicle.omega_rad_s / (2 * np.pi)
    if case.absorption:
        alpha = absorption_db_per_m(freq, atm.temperature_k, atm.relative_humidity, atm.pressure_pa)
        dist = np.linalg.norm(observers_m[None] - case.vehicle.hubs_m[:, None], axis=-1)
        spec = spec * 10.0 ** (-alpha[None, None, :] * dist[..., None] / 20.0)
    if case.a_weighting:
        spec = spec * 10.0 ** (a_weighting_db(freq) / 20.0)
    return RotorSpectra(
        spec, case.harmonics, case.vehicle.omega_rad_s, observers_m, case.vehicle.n_blades
    ), trim


_CACHE: OrderedDict[str, CaseField] = OrderedDict()
_CACHE_SIZE = 16


def compute_field(case: Case) -> CaseField:
    """Per-rotor spectra of ``case`` on its plane (and hemisphere), cached by field hash."""
    if case.model == "frozen":
        raise ValueError(
            "model 'frozen' needs a full-interaction simulation: "
            "engine.interaction.frozen.frozen_field(case, phases_rad, settings)"
        )
    key = case.field_hash()
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    plane_spectra, trim = _corrected(case, case.plane.points_m)
    hemi = hemi_spectra = None
    if case.hemisphere_radius_m:
        hemi = hemisphere(case.hemisphere_radius_m)
        hemi_spectra, _ = _corrected(replace(case, ground_reflection=False), hemi.points_m)
    result = CaseField(
        case=case,
        spectra=plane_spectra,
        hemisphere=hemi,
        hemisphere_spectra=hemi_spectra,
        trim=trim,
        meta={
            "engine_version": __version__,
            "field_hash": key,
            "model": case.model,
            "n_harmonics": case.n_harmonics,
        },
    )
    _CACHE[key] = result
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return result


def clear_cache() -> None:
    _CACHE.clear()
