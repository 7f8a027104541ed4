"""Geometry validation, presets (conventions file, paper Tables 1-2), observers and sectors."""

from dataclasses import replace

import numpy as np
import pytest
from geometry_support import small_blade

from engine.constants import G_M_S2
from engine.geometry import Blade, GeometryError, Rotor, Vehicle
from engine.observers import Sector, ground_plane, hemisphere, paper_plane, sector_set
from engine.presets import hexarotor, preset, preset_blade, quadrotor


def test_presets_match_tables_1_and_2():
    q, h = quadrotor(), hexarotor()
    assert q.n_rotors == 4 and h.n_rotors == 6
    assert q.mass_kg == 300 and h.mass_kg == 450
    # adjacent hubs 3.3 m and 3.5 m apart; numbering clockwise from front-starboard
    assert np.isclose(np.linalg.norm(q.hubs_m[0] - q.hubs_m[1]), 3.3)
    assert np.isclose(np.linalg.norm(h.hubs_m[0] - h.hubs_m[1]), 3.5)
    for v in (q, h):
        az = np.degrees(np.arctan2(v.hubs_m[:, 1], v.hubs_m[:, 0]))
        assert az[0] < 0 and v.hubs_m[0, 0] > 0  # rotor 1 front-starboard
        assert np.all(np.diff(np.unwrap(np.radians(az))) < 0)  # clockwise numbering
        assert v.directions[0] == 1 and np.all(v.directions[1:] == -v.directions[:-1])
        # disc loading 193.35 N/m^2
        dl = v.mass_kg * G_M_S2 / (v.n_rotors * np.pi * 1.1**2)
        assert abs(dl - 193.35) < 0.2
    blade = preset_blade()
    assert np.isclose(blade.chord_m(0.75 * 1.1), 0.168)
    assert np.isclose(np.degrees(blade.twist_at(0.33)), 16.0)
    assert np.all(np.diff(blade.twist_rad) < 0)
    assert blade.root_cutout_m == pytest.approx(0.33)


def test_unknown_preset_is_a_clear_error():
    with pytest.raises(KeyError, match="unknown preset"):
        preset("octocopter")


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(radius_m=-1.0), "radius_m must be positive"),
        (dict(radius_m=float("nan")), "NaN"),
        (dict(r_over_R=[0.2, 0.1, 1.0]), "monotonic"),
        (dict(chord_over_R=[0.1, np.inf, 0.1]), "NaN or inf"),
        (dict(twist_rad=[0.1, 0.2]), "entries"),
    ],
)
def test_blade_validation(kw, msg):
    with pytest.raises(GeometryError, match=msg):
        small_blade(**kw)


def test_rotor_and_vehicle_validation():
    blade = small_blade()
    with pytest.raises(GeometryError, match="n_blades"):
        Rotor(blade, 0, 100.0, 1, [0, 0, 0])
    with pytest.raises(GeometryError, match="direction"):
        Rotor(blade, 2, 100.0, 2, [0, 0, 0])
    r1 = Rotor(blade, 2, 100.0, 1, [0, 0, 0])
    with pytest.raises(GeometryError, match="at least 2 rotors"):
        Vehicle("v", (r1,), 10.0)
    with pytest.raises(GeometryError, match="overlap"):
        Vehicle("v", (r1, replace(r1, hub_m=np.array([1.5, 0, 0]))), 10.0)
    Vehicle("v", (r1, replace(r1, hub_m=np.array([2.5, 0, 0]))), 10.0)


def test_blade_csv_round_trip_and_errors():
    blade = preset_blade()
    again = Blade.from_csv_text(blade.to_csv_text(), blade.radius_m, blade.root_cutout_m)
    assert np.allclose(again.twist_rad, blade.twist_rad, atol=1e-8)
    assert np.allclose(again.thickness_over_chord, blade.thickness_over_chord)
    with pytest.raises(GeometryError, match="lacks column"):
        Blade.from_csv_text("r_over_R,chord\n0.3,0.1\n1.0,0.1\n", 1.0, 0.3)


def test_sectors_wrap_through_zero():
    """-20..20 equals 340..20; sectors select by azimuth and horizontal radius."""
    pts = np.array([[10, 1, -25], [10, -1, -25], [-10, 0, -25], [0, 10, -25], [300, 0, -25]])
    a = Sector.from_degrees(-20, 20)
    b = Sector.from_degrees(340, 20)
    assert np.array_equal(a.contains(pts), b.contains(pts))
    assert a.contains(pts).tolist() == [True, True, False, False, True]
    assert Sector.from_degrees(-20, 20, r_max_m=200).contains(pts)[-1] == False  # noqa: E712
    assert len(sector_set("hover")) == 9 and len(sector_set("level")) == 3
    with pytest.raises(ValueError, match="no observer"):
        Sector.from_degrees(-20, 20, r_min_m=500, r_max_m=600).mask(pts)


def test_planes_and_hemisphere():
    hover = paper_plane("hover")
    assert hover.shape == (101, 101) and hover.z_m == -25
    level = paper_plane("level")
    assert level.shape == (31, 46) and level.n_points == 1426 and level.z_m == -150
    hemi = hemisphere(14.5, np.radians(5))
    assert np.isclose(hemi.area_m2.sum(), 2 * np.pi * 14.5**2)
    assert np.allclose(np.linalg.norm(hemi.points_m, axis=1), 14.5)
    with pytest.raises(ValueError, match="spacing"):
        ground_plane(-1, 1, -1, 1, 0.0, 10)
