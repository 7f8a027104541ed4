"""Metrics and propagation options against their standards' closed forms."""

import numpy as np

from engine.acoustics.metrics import (
    a_weighting_db,
    absorption_db_per_m,
    energy_mean_db,
    mean_db,
    sound_power_w,
    spl_db,
)
from engine.case import compute_field, paper_case
from engine.observers import hemisphere


def test_spl_reference_and_means():
    """SPL = 20 log10(p_rms / 20 uPa) (eq. 5); eq. 12 mean of dB vs energy average."""
    assert np.isclose(spl_db(1.0), 93.9794, atol=1e-4)
    assert np.isclose(mean_db([60.0, 80.0]), 70.0)
    assert np.isclose(energy_mean_db([60.0, 80.0]), 10 * np.log10((1e6 + 1e8) / 2))


def test_a_weighting_matches_iec_61672_table():
    """IEC 61672-1 nominal A-weighting: 100 Hz -19.1, 1 kHz 0.0, 10 kHz -2.5 dB."""
    a = a_weighting_db([100.0, 1000.0, 10000.0])
    assert np.allclose(a, [-19.1, 0.0, -2.5], atol=0.1)


def test_absorption_matches_iso_9613_table():
    """ISO 9613-1 Table 1, 20 degC, 70 % RH, 101.325 kPa: 1 kHz 4.98 dB/km, 4 kHz 22.9 dB/km."""
    alpha = absorption_db_per_m([1000.0, 4000.0], 293.15, 0.70) * 1000
    assert np.allclose(alpha, [4.98, 22.9], rtol=0.02)


def test_rigid_ground_doubles_pressure_at_the_surface():
    """Image source: on a rigid ground plane the direct and reflected waves arrive in phase,
    +6.02 dB everywhere on the plane."""
    base = compute_field(paper_case("quadrotor", "hover", grid_spacing_m=10.0))
    refl = compute_field(
        paper_case("quadrotor", "hover", grid_spacing_m=10.0, ground_reflection=True)
    )
    diff = spl_db(refl.spectra.unsynchronized_mean_square_pa2()) - spl_db(
        base.spectra.unsynchronized_mean_square_pa2()
    )
    assert np.allclose(diff, 20 * np.log10(2), atol=1e-9)


def test_absorption_and_a_weighting_lower_the_level():
    base = compute_field(paper_case("quadrotor", "hover", grid_spacing_m=10.0))
    for opt in ("absorption", "a_weighting"):
        f = compute_field(paper_case("quadrotor", "hover", grid_spacing_m=10.0, **{opt: True}))
        d = spl_db(f.spectra.unsynchronized_mean_square_pa2()) - spl_db(
            base.spectra.unsynchronized_mean_square_pa2()
        )
        assert np.all(d < 0)


def test_sound_power_of_a_plane_wave_patch():
    """W = sum p^2 dS / (rho c): a uniform 1 Pa^2 field over a hemisphere of area 2 pi R^2."""
    h = hemisphere(10.0)
    w = sound_power_w(np.ones(len(h.area_m2)), h.area_m2, 1.2, 340.0)
    assert np.isclose(w, 2 * np.pi * 100 / (1.2 * 340))
