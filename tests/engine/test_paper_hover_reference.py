"""The paper's unsynchronised hover reference (Table 4) with the analytic model."""

import pytest

from engine.acoustics.metrics import mean_db, spl_db
from engine.case import compute_field, paper_case

TABLE4_UNSYNC_DB = {"quadrotor": 68.5, "hexarotor": 70.3}


@pytest.mark.parametrize("name", ["quadrotor", "hexarotor"])
def test_unsynchronized_plane_mean_matches_table4(name):
    """Mean SPL over the 100 m x 100 m plane 25 m below (1 m grid, 10 BPF harmonics), analytic
    model at its default radius 0.8 R, within +-1.5 dB of Table 4's unsynchronised row. (The
    paper's figure comes from its full toolchain: this compares an estimate with a simulation.)"""
    field = compute_field(paper_case(name, "hover"))
    spl = spl_db(field.spectra.unsynchronized_mean_square_pa2())
    assert field.plane.n_points == 101 * 101
    assert abs(float(mean_db(spl)) - TABLE4_UNSYNC_DB[name]) <= 1.5


def test_tip_source_is_louder_than_effective_radius_source():
    """The paper's tip source with full thrust overstates the level against Gutin's 0.8 R
    (docs/acoustics.md): the difference is positive and a few dB."""
    a = compute_field(paper_case("quadrotor", "hover", grid_spacing_m=5.0))
    b = compute_field(
        paper_case("quadrotor", "hover", grid_spacing_m=5.0, source_radius_over_R=1.0)
    )
    la = mean_db(spl_db(a.spectra.unsynchronized_mean_square_pa2()))
    lb = mean_db(spl_db(b.spectra.unsynchronized_mean_square_pa2()))
    assert 1.0 < lb - la < 10.0
