"""Harmonic (source-time quadrature) route against the time-domain Farassat 1A route, the
hover-symmetry shortcut and quadrature convergence."""

from dataclasses import replace

import numpy as np
import pytest
from loads_helpers import unsteady_loads as _unsteady_loads

from engine.acoustics.sources import fourier_resample, rotor_sources
from engine.acoustics.spectra import harmonic_spectra
from engine.acoustics.timedomain import history_from_spectra, pressure_history, spectra_from_history
from engine.analytic import distributed_steady_loads
from engine.presets import quadrotor

OBS = np.array(
    [
        [12.0, 4.0, -25.0],
        [-30.0, 18.0, -25.0],
        [3.0, -2.0, -4.0],
        [40.0, 0.0, 3.0],
        [0.5, 0.5, -25.0],
    ]
)
HARM = np.arange(1, 21)


@pytest.mark.parametrize("steady", [True, False])
@pytest.mark.parametrize("direction", [1, -1])
def test_harmonic_route_matches_time_domain_fft(air, steady, direction):
    """Distributed blade elements (16 per blade, prescribed loads with thickness): every
    harmonic within 60 dB of the strongest agrees with the FFT of the Farassat-1A time history
    to 0.05 dB."""
    rotor = replace(quadrotor().rotors[0], direction=direction, initial_azimuth_rad=0.3)
    loads = distributed_steady_loads(rotor, 735.0, 62.0, n_elements=16)
    if not steady:
        loads = _unsteady_loads(rotor, loads)
    src = rotor_sources(rotor, loads)
    p_h = harmonic_spectra(src, OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s)
    t, p = pressure_history(src, OBS, 256, air.density_kg_m3, air.speed_of_sound_m_s)
    p_t = spectra_from_history(t, p, rotor.omega_rad_s, HARM)
    strong = np.abs(p_t) > 1e-3 * np.abs(p_t).max(axis=1, keepdims=True)
    err = 20 * np.log10(np.abs(p_h[strong]) / np.abs(p_t[strong]))
    assert strong.sum() > 10
    assert np.max(np.abs(err)) < 0.05
    # and the phases agree (the routes are the same complex numbers)
    assert np.max(np.abs(np.angle(p_h[strong] / p_t[strong]))) < 0.01


def test_synthesised_history_matches_time_domain(air):
    """p(t) rebuilt from the harmonic amplitudes equals the time-domain route's history less
    its mean (the steady near field of a steady force is the n = 0 term, which tones omit)."""
    rotor = quadrotor().rotors[1]
    src = rotor_sources(rotor, distributed_steady_loads(rotor, 735.0, 62.0))
    n = np.arange(1, 41)
    p_h = harmonic_spectra(src, OBS[:2], n, air.density_kg_m3, air.speed_of_sound_m_s)
    t, p = pressure_history(src, OBS[:2], 128, air.density_kg_m3, air.speed_of_sound_m_s)
    rebuilt = history_from_spectra(p_h, n, rotor.omega_rad_s, t)
    p = p - p.mean(axis=1, keepdims=True)
    assert np.max(np.abs(rebuilt - p)) < 1e-4 * np.max(np.abs(p))


def test_hover_symmetry_shortcut_is_exact(air):
    """Hover symmetry: computing at (horizontal distance, height) and rotating the phase
    equals the direct computation at every observer."""
    rotor = quadrotor().rotors[2]
    src = rotor_sources(rotor, distributed_steady_loads(rotor, 735.0, 62.0))
    assert src.axisymmetric
    rng = np.random.default_rng(1)
    obs = rng.uniform([-50, -50, -25], [50, 50, 5], size=(40, 3))
    a = harmonic_spectra(src, obs, HARM, air.density_kg_m3, air.speed_of_sound_m_s)
    b = harmonic_spectra(
        src, obs, HARM, air.density_kg_m3, air.speed_of_sound_m_s, use_symmetry=False
    )
    assert np.max(np.abs(a - b)) < 1e-8 * np.abs(b).max()


def test_quadrature_converges_at_default_sampling(air):
    """Doubling the source-time samples beyond the default changes no harmonic (within 60 dB of
    the strongest) by more than 1e-6 dB."""
    rotor = quadrotor().rotors[0]
    loads = _unsteady_loads(rotor, distributed_steady_loads(rotor, 735.0, 62.0))
    src = rotor_sources(rotor, loads)
    medium = dict(medium_velocity_m_s=[-28.33, 0, 0])
    a = harmonic_spectra(src, OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s, **medium)
    b = harmonic_spectra(
        src, OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s, n_samples=512, **medium
    )
    strong = np.abs(b) > 1e-3 * np.abs(b).max()
    assert np.max(np.abs(20 * np.log10(np.abs(a[strong]) / np.abs(b[strong])))) < 1e-6


def test_identical_blades_equal_explicit_blades(air):
    """B identical blades (blade 0 with the 'identical_blades' factor) equal all blades listed
    explicitly, and the non-BPF shaft harmonics vanish."""
    rotor = quadrotor().rotors[0]
    src = rotor_sources(rotor, _unsteady_loads(rotor, distributed_steady_loads(rotor, 735, 62)))
    a = harmonic_spectra(src, OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s)
    b = harmonic_spectra(src.all_blades(), OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s)
    assert np.max(np.abs(a - b)) < 1e-9 * np.abs(b).max()
    assert np.max(np.abs(b[:, ::2])) < 1e-9 * np.abs(b).max()


def test_fourier_resample_is_exact_for_band_limited_signals():
    t = 2 * np.pi * np.arange(24) / 24
    x = np.cos(3 * t) + 0.4 * np.sin(7 * t + 0.2)
    t2 = 2 * np.pi * np.arange(100) / 100
    assert np.allclose(
        fourier_resample(x, 100), np.cos(3 * t2) + 0.4 * np.sin(7 * t2 + 0.2), atol=1e-12
    )
