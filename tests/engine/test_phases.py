"""Phase identity (conventions file, paper eq. 1-2) and symmetries of the synchronised field."""

import numpy as np
import pytest
from loads_helpers import unsteady_loads as _unsteady_loads

from engine.acoustics.metrics import spl_db
from engine.acoustics.sources import rotor_sources
from engine.acoustics.spectra import harmonic_spectra
from engine.acoustics.superposition import RotorSpectra
from engine.analytic import distributed_steady_loads
from engine.case import compute_field, paper_case
from engine.phases import mirrored_phases_rad, rereference, wrap_phase_rad
from engine.presets import quadrotor

OBS = np.random.default_rng(3).uniform([-50, -50, -25], [50, 50, -25], size=(60, 3))
HARM = np.arange(2, 21, 2)


def _direct_field(vehicle, loads_for, air):
    """Sum of every rotor's spectra computed from its physical starting azimuth."""
    return sum(
        harmonic_spectra(
            rotor_sources(r, loads_for(r)), OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s
        )
        for r in vehicle.rotors
    )


@pytest.mark.parametrize("unsteady", [False, True])
def test_phase_identity_matches_physical_start_azimuths(air, unsteady):
    """Starting rotor i at Psi_i = chi_i Delta Psi_i (eq. 2) and recomputing equals the
    exp(i n Delta Psi) shortcut within 0.01 dB, for CCW and CW rotors alike."""
    vehicle = quadrotor()

    def loads_for(rotor):
        base = distributed_steady_loads(rotor, 735.0, 62.0)
        return _unsteady_loads(rotor, base) if unsteady else base

    ref = vehicle.with_phases(np.zeros(4))
    spectra = np.stack(
        [
            harmonic_spectra(
                rotor_sources(r, loads_for(r)), OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s
            )
            for r in ref.rotors
        ]
    )
    rs = RotorSpectra(spectra, HARM, vehicle.omega_rad_s, OBS, 2)
    phases = np.radians([0.0, 37.0, -64.0, 81.0])
    direct = _direct_field(vehicle.with_phases(phases), loads_for, air)
    shortcut = rs.synchronized(phases)
    err = 20 * np.log10(np.abs(shortcut) / np.abs(direct))
    strong = np.abs(direct) > 1e-3 * np.abs(direct).max()
    assert np.max(np.abs(err[strong])) < 0.01
    ms_direct = 2 * (np.abs(direct) ** 2).sum(-1)
    assert np.max(np.abs(spl_db(rs.mean_square_pa2(phases)) - spl_db(ms_direct))) < 0.01


@pytest.fixture(scope="module")
def hover_fields():
    return {
        name: compute_field(paper_case(name, "hover", grid_spacing_m=5.0))
        for name in ("quadrotor", "hexarotor")
    }


@pytest.mark.parametrize("name", ["quadrotor", "hexarotor"])
def test_rereferencing_changes_nothing(hover_fields, name):
    """Delta Psi'_i = wrap(Delta Psi_i - Delta Psi_k) leaves the field unchanged."""
    f = hover_fields[name]
    rng = np.random.default_rng(7)
    phases = wrap_phase_rad(rng.uniform(-np.pi, np.pi, f.n_rotors), 2)
    base = f.spectra.mean_square_pa2(phases)
    for k in range(f.n_rotors):
        other = f.spectra.mean_square_pa2(rereference(phases, k, 2))
        assert np.allclose(other, base, rtol=1e-10)


@pytest.mark.parametrize("name", ["quadrotor", "hexarotor"])
def test_phase_is_periodic_in_360_over_B(hover_fields, name):
    """Delta Psi and Delta Psi + 360/B give the same field (B equally spaced blades)."""
    f = hover_fields[name]
    rng = np.random.default_rng(8)
    phases = rng.uniform(-np.pi / 2, np.pi / 2, f.n_rotors)
    shifted = phases + np.pi * rng.integers(-2, 3, f.n_rotors)
    assert np.allclose(
        f.spectra.mean_square_pa2(shifted), f.spectra.mean_square_pa2(phases), rtol=1e-10
    )


def _mirror_partners(vehicle):
    hubs = vehicle.hubs_m
    return np.array([int(np.argmin(np.linalg.norm(hubs - h * [1, -1, 1], axis=1))) for h in hubs])


@pytest.mark.parametrize("name", ["quadrotor", "hexarotor"])
def test_mirror_phase_vector_mirrors_the_footprint(hover_fields, name):
    """Paper 4.3: inverting the phases side to side about the x-z plane mirrors the field."""
    f = hover_fields[name]
    vehicle = f.case.vehicle
    partners = _mirror_partners(vehicle)
    assert np.all(vehicle.directions[partners] == -vehicle.directions)
    rng = np.random.default_rng(9)
    phases = rng.uniform(-np.pi / 2, np.pi / 2, f.n_rotors)
    spl = spl_db(f.spectra.mean_square_pa2(phases)).reshape(f.plane.shape)
    spl_m = spl_db(f.spectra.mean_square_pa2(mirrored_phases_rad(phases, partners, 2))).reshape(
        f.plane.shape
    )
    assert np.allclose(spl_m, spl[::-1, :], atol=1e-8)
    # and a non-mirrored vector does not give a mirrored field (the test can fail)
    assert not np.allclose(spl, spl[::-1, :], atol=0.1)


def test_jitter_closed_form_limits(hover_fields):
    """Robust objective: sigma = 0 is the plain field; sigma -> large tends to the
    unsynchronised energy sum (cross terms times exp(-n^2 sigma^2))."""
    rs = hover_fields["quadrotor"].spectra
    phases = np.radians([0, 45, -30, 80])
    assert np.allclose(rs.mean_square_pa2(phases, jitter_rad=0.0), rs.mean_square_pa2(phases))
    assert np.allclose(
        rs.mean_square_pa2(phases, jitter_rad=3.0), rs.unsynchronized_mean_square_pa2(), rtol=1e-6
    )
    # batch evaluation equals single evaluation, with and without jitter
    batch = np.stack([phases, np.zeros(4), -phases])
    for sigma in (0.0, 0.1):
        single = np.stack([rs.mean_square_pa2(p, sigma) for p in batch])
        assert np.allclose(rs.mean_square_pa2(batch, sigma), single, rtol=1e-12)


def test_jitter_matches_monte_carlo_expectation(hover_fields):
    """The closed form equals the sample mean over Gaussian phase errors (4000 draws, 2 %)."""
    rs = hover_fields["quadrotor"].spectra.select(slice(0, 50))
    phases = np.radians([0, 45, -30, 80])
    sigma = np.radians(10.0)
    draws = phases + np.random.default_rng(0).normal(0, sigma, (4000, 4))
    mc = rs.mean_square_pa2(draws).mean(axis=0)
    assert np.allclose(rs.mean_square_pa2(phases, sigma), mc, rtol=0.02)
