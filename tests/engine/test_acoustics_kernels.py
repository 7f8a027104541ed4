"""The source-time quadrature of engine.acoustics.spectra (module docstring: loading, Lopes'
compact thickness and the paper's eq. 6 monopole in a uniformly moving medium) has two
implementations, numpy over chunks of observers and a numba loop over observers: the same
quadrature, two implementations, equal to rtol 1e-10 at every observer, relative to that
observer's strongest harmonic (max-norm over harmonics).

Why the norm and not each harmonic: the period sum cancels strongly (the thickness integrand
is n^2 larger than its result), so the order of the additions alone moves the sums by ~1e-13 of
the strongest tone, and a tone 100 dB below it by a fraction of itself: numpy against itself
with the sources in reverse order differs by ~3e-13 of the strongest tone (0.3 % of the
weakest); numba against numpy by ~6e-13 (the numba loop pairs the dot products as einsum does,
so only the summation order and BLAS's d.M0 differ)."""

from dataclasses import replace

import numpy as np
import pytest
from loads_helpers import unsteady_loads

from engine.acoustics import spectra
from engine.acoustics.sources import rotor_sources
from engine.acoustics.spectra import harmonic_spectra
from engine.analytic import distributed_steady_loads
from engine.presets import quadrotor

pytestmark = pytest.mark.skipif(not spectra.HAVE_NUMBA, reason="numba (the 'fast' extra) absent")

HARM = np.arange(1, 21)
RNG = np.random.default_rng(7)
OBS = RNG.uniform([-40, -40, -25], [40, 40, 5], size=(60, 3))


def _sources(steady: bool, mass_flux: bool = False):
    rotor = replace(quadrotor().rotors[0], initial_azimuth_rad=0.3)
    loads = distributed_steady_loads(rotor, 735.0, 62.0, n_elements=8)
    if not steady:
        loads = unsteady_loads(rotor, loads)
    src = rotor_sources(rotor, loads)
    if mass_flux:
        n_t, n_s = src.position_m.shape[:2]
        psi = 2 * np.pi * np.arange(n_t) / n_t
        q = 1e-3 * (1 + 0.5 * np.cos(psi)[:, None] + 0.2 * np.sin(3 * psi)[:, None])
        src = replace(src, mass_flux_kg_s=q * np.linspace(0.5, 1.5, n_s)[None, :])
    return src


def _both(air, src, **kw):
    args = (src, OBS, HARM, air.density_kg_m3, air.speed_of_sound_m_s)
    a = harmonic_spectra(*args, backend="numpy", **kw)
    b = harmonic_spectra(*args, backend="numba", **kw)
    return a, b


CASES = {
    "hover, medium at rest": (True, False, {}),
    "forward flight, medium velocity": (False, False, {"medium_velocity_m_s": [-28.33, 0, 2.0]}),
    "mass flux at rest": (True, True, {"use_symmetry": False}),
    "mass flux in flight": (False, True, {"medium_velocity_m_s": [-20.0, 5.0, 0]}),
    "non-axisymmetric at rest": (False, False, {}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_numba_kernel_equals_numpy_kernel(air, case):
    """Same quadrature, two implementations: numba equals numpy to rtol 1e-10."""
    steady, flux, kw = CASES[case]
    src = _sources(steady, flux)
    assert src.axisymmetric == steady
    assert (src.mass_flux_kg_s is not None) == flux
    a, b = _both(air, src, **kw)
    scale = np.abs(a).max(axis=1, keepdims=True)
    assert np.all(scale > 0)
    assert np.max(np.abs(b - a) / scale) < 1e-10


def test_default_backend_is_numba_when_available(air):
    """backend='auto' gives the numba result bit for bit (it dispatches to the numba kernel)."""
    src = _sources(False)
    args = (src, OBS[:7], HARM, air.density_kg_m3, air.speed_of_sound_m_s)
    auto = harmonic_spectra(*args)
    assert np.array_equal(auto, harmonic_spectra(*args, backend="numba"))
    assert not np.array_equal(auto, harmonic_spectra(*args, backend="numpy"))


def test_unknown_backend_is_refused(air):
    with pytest.raises(ValueError, match="backend"):
        harmonic_spectra(_sources(True), OBS[:2], HARM, 1.2, 340.0, backend="fortran")
