"""Regression values, not physics: the numbers ``rotorphase footprint --json`` and
``rotorphase optimize --json`` print for the paper cases must not move when the code is
reorganised. The values were captured from main at the commit recorded in
``regression_values.json``; each value carries its own tolerance, derived from how far
rounding-level changes of the computation move it (``tests/regression_support.py``: the
trim's finite-difference Jacobian rounding bound and the two spectra kernels, times a safety
factor of 10, at least 1e-10). The last three tests show that the tolerances still catch a
1e-6 relative change of a physical input and pass rounding-level changes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from regression_support import (
    check,
    cli_doc,
    footprint_values,
    load_values,
    row_values,
    stored_api_values,
    stored_cli_values,
)
from threadpoolctl import threadpool_limits

from engine.case import compute_field, paper_case
from studies.footprint import footprint

VALUES = load_values()
CLI = VALUES["cli"]
LEVEL = "footprint_quadrotor_level_fast"  # the case issue 18 saw move on another machine


@pytest.mark.slow
@pytest.mark.parametrize("name", [k for k in CLI if k.startswith("footprint_")])
def test_footprint_numbers_unchanged(tmp_path, name):
    case = CLI[name]
    doc = cli_doc(case["argv"], tmp_path)
    got = [(s["label"], s["n_observers"]) for s in doc["sectors"]]
    assert got == [(s["label"], s["n_observers"]) for s in case["sectors"]]
    assert check(footprint_values(doc), stored_cli_values(case), case["tolerances"]) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", [k for k in CLI if k.startswith("optimize_")])
def test_optimize_row_unchanged(tmp_path, name):
    case = CLI[name]
    row = cli_doc(case["argv"], tmp_path)
    assert (row["nfev"], row["n_observers"]) == (case["row"]["nfev"], case["row"]["n_observers"])
    assert check(row_values(row), stored_cli_values(case), case["tolerances"]) == []


def test_every_value_has_a_derived_tolerance():
    """Each stored value has a tolerance of at least the floor, recorded with the variants it
    was derived from and the bound that governs it."""
    for group in ("cli", "api"):
        for name, case in VALUES[group].items():
            want = stored_cli_values(case) if group == "cli" else stored_api_values(case)
            assert set(want) <= set(case["tolerances"]), name
            for key in want:
                t = case["tolerances"][key]
                assert t["tol"] >= 1e-10 and t["governed_by"] in ("floor", "trim", "kernel")
            assert case["tolerance_variants"], name


# ------------------------------------------------- the tolerances against real and rounding changes


def _level_doc(vehicle=None, flight=None):
    """``footprint --preset quadrotor --flight level --phases 0,45,10,-30 --grid-spacing 25``
    computed through the library, with the vehicle or the flight replaced."""
    case = paper_case("quadrotor", "level", model="fast", grid_spacing_m=25)
    case = replace(case, vehicle=vehicle or case.vehicle, flight=flight or case.flight)
    phases = np.radians([0.0, 45.0, 10.0, -30.0])
    return footprint(compute_field(case), phases).to_json()


def _failures(doc):
    case = CLI[LEVEL]
    return check(footprint_values(doc), stored_cli_values(case), case["tolerances"])


def _scaled(case_vehicle, chord=1.0, hub_x=1.0):
    rotors = list(case_vehicle.rotors)
    first = rotors[0]
    blade = replace(first.blade, chord_over_R=first.blade.chord_over_R * chord)
    rotors = [replace(r, blade=blade) for r in rotors]
    rotors[0] = replace(rotors[0], hub_m=rotors[0].hub_m * np.array([hub_x, 1.0, 1.0]))
    return replace(case_vehicle, rotors=tuple(rotors))


def _hotter(flight, rel_speed_of_sound):
    """The flight with the ISA offset raised so that c = sqrt(gamma R T) grows by the given
    relative amount (density follows at constant pressure)."""
    t = flight.atmosphere.temperature_k
    return replace(
        flight, isa_offset_k=flight.isa_offset_k + t * ((1 + rel_speed_of_sound) ** 2 - 1)
    )


@pytest.mark.slow
@pytest.mark.parametrize("what", ["chord", "hub position", "speed of sound"])
def test_a_1e6_relative_change_of_a_physical_input_fails_the_check(what):
    """A real change is caught: the same case through the library passes the check, and a 1e-6
    relative change of the blade chord, of rotor 1's hub x, or of the speed of sound fails it."""
    base = paper_case("quadrotor", "level", model="fast", grid_spacing_m=25)
    assert _failures(_level_doc()) == []
    if what == "chord":
        doc = _level_doc(vehicle=_scaled(base.vehicle, chord=1 + 1e-6))
    elif what == "hub position":
        doc = _level_doc(vehicle=_scaled(base.vehicle, hub_x=1 + 1e-6))
    else:
        doc = _level_doc(flight=_hotter(base.flight, 1e-6))
    assert len(_failures(doc)) > 0


@pytest.mark.slow
def test_rounding_level_changes_pass_the_check():
    """Rounding is not caught: inputs moved by 4 ulps (chord, rotor 1's hub x, the speed of
    sound) and the BLAS on one thread instead of all pass the check."""
    base = paper_case("quadrotor", "level", model="fast", grid_spacing_m=25)
    ulps = 4 * np.finfo(float).eps
    assert (
        _failures(_level_doc(vehicle=_scaled(base.vehicle, chord=1 + ulps, hub_x=1 - ulps))) == []
    )
    assert _failures(_level_doc(flight=_hotter(base.flight, ulps))) == []
    import engine.case
    import engine.fastpath

    engine.case.clear_cache()
    engine.fastpath.clear_cache()
    with threadpool_limits(limits=1):
        assert _failures(_level_doc()) == []
