"""The broadband field of a case: propagation options as on the tonal path, tones in bands."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from engine.acoustics.broadband.bands import third_octave_bands
from engine.acoustics.metrics import absorption_db_per_m
from engine.broadband import broadband_field, tonal_bands
from engine.case import compute_field, paper_case
from engine.observers import ObserverGrid

pytestmark = pytest.mark.slow


def _case(**options: object):  # type: ignore[no-untyped-def]
    case = paper_case("quadrotor", "hover", **options)  # type: ignore[arg-type]
    plane = ObserverGrid(x_m=np.array([-20.0, 0.0, 15.0]), y_m=np.array([0.0, 10.0]), z_m=-25.0)
    return replace(case, plane=plane)


def test_options_act_as_on_the_tonal_path() -> None:
    """A-weighting multiplies each band by 10^(A(f_m)/10) (IEC 61672-1 at the exact centre);
    absorption by 10^(-alpha(f_m) d / 10) with d the hub distance (ISO 9613-1), rotor by
    rotor; the rigid-ground image adds the field at the mirrored observers in energy."""
    base = broadband_field(_case())
    bands = third_octave_bands()
    aw = broadband_field(_case(a_weighting=True))
    np.testing.assert_allclose(
        aw.per_rotor_pa2, base.per_rotor_pa2 * 10 ** (bands.a_weighting_db / 10), rtol=1e-12
    )
    case = _case(absorption=True)
    ab = broadband_field(case)
    atm = case.flight.atmosphere
    alpha = absorption_db_per_m(
        bands.centre_hz, atm.temperature_k, atm.relative_humidity, atm.pressure_pa
    )
    dist = np.linalg.norm(case.plane.points_m[None] - case.vehicle.hubs_m[:, None], axis=-1)
    want = base.per_rotor_pa2 * 10 ** (-alpha * dist[..., None] / 10)
    np.testing.assert_allclose(ab.per_rotor_pa2, want, rtol=1e-12)
    gr = broadband_field(_case(ground_reflection=True))
    image = base.observers_m * np.array([1.0, 1.0, -1.0]) + np.array([0.0, 0.0, -50.0])
    mirror = broadband_field(_case(), observers_m=image)
    np.testing.assert_allclose(gr.per_rotor_pa2, base.per_rotor_pa2 + mirror.per_rotor_pa2)


def test_tonal_bands_conserve_the_tonal_energy() -> None:
    """Every harmonic of the 20-harmonic field (BPF multiples below 20 kHz) lands in exactly one
    band: the band sums equal the tonal mean square, for a phase vector and the unsynchronised
    reference."""
    field = compute_field(_case())
    phases = np.radians([0.0, 40.0, -30.0, 10.0])
    tb = tonal_bands(field.spectra, phases)
    np.testing.assert_allclose(tb.sum(-1), field.spectra.mean_square_pa2(phases), rtol=1e-12)
    tu = tonal_bands(field.spectra, None)
    np.testing.assert_allclose(tu.sum(-1), field.spectra.unsynchronized_mean_square_pa2())
