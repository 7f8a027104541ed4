"""Physical input ranges (engine.limits) and the measured-blade fixes in engine.geometry."""

from dataclasses import replace

import numpy as np
import pytest
from geometry_support import small_blade

from engine.flight import paper_hover, paper_level
from engine.geometry import NACA_AREA_OVER_TC, Blade, GeometryError, Rotor, Vehicle
from engine.limits import MAX_TIP_MACH, RANGES, RangeError, check_vehicle_tip_mach, tip_mach
from engine.presets import preset


def test_blade_table_starting_outboard_of_the_hub():
    """The lifting span starts at the first station; the hub radius stays the root cut-out
    (the root loss's r_root)."""
    b = small_blade(root_cutout_m=0.05)
    assert b.root_cutout_m == 0.05 and b.lifting_start_m == pytest.approx(0.2)
    r, dr = b.elements(20)
    assert r.min() > 0.2 and dr.sum() == pytest.approx(0.8)
    # a first station rounded to 6 decimals, just outboard of the cut-out
    x0 = round(0.3 / 1.1, 6)
    b = small_blade(radius_m=1.1, root_cutout_m=0.3, r_over_R=[x0, 0.6, 1.0])
    assert b.lifting_start_m == pytest.approx(max(0.3, x0 * 1.1))
    # a tip station rounded above 1
    assert small_blade(r_over_R=[0.2, 0.6, 1.0000004]).r_over_R[-1] == 1.0


def test_root_loss_uses_the_hub_radius_not_the_first_station():
    """Same table, hub at 0.05 R versus 0.2 R: the span is the same, the root loss differs
    (Prandtl F_root = 2/pi acos exp(-B (r - r_root) / (2 r sin phi)) grows with r - r_root)."""
    from engine.aero.bemt import solve_rotor

    def thrust(cut):
        rotor = Rotor(small_blade(root_cutout_m=cut), 2, 100.0, 1, np.zeros(3), np.radians(5))
        return solve_rotor(rotor, np.zeros(3), 1.2).thrust_n

    assert thrust(0.05) > thrust(0.2) * 1.0001


def test_area_over_c2_sets_the_thickness_source_area():
    """Default A = 0.685 t c (NACA 4-digit); an area_over_c2 column gives A = (A/c^2) c^2."""
    b = small_blade(thickness_over_chord=[0.2, 0.12, 0.1])
    r = np.array([0.6])
    c = b.chord_m(r)
    assert b.section_area_m2(r) == pytest.approx(NACA_AREA_OVER_TC * 0.12 * c * c)
    b2 = small_blade(area_over_c2=[0.1, 0.05, 0.04])
    assert b2.section_area_m2(r) == pytest.approx(0.05 * c * c)
    text = "r_over_R,chord_over_R,twist_deg,area_over_c2\n0.2,0.1,12,0.1\n1,0.06,4,0.04\n"
    b3 = Blade.from_csv_text(text, radius_m=1.0, root_cutout_m=0.2)
    assert b3.section_area_m2(np.array([1.0])) == pytest.approx(0.04 * 0.06**2)


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(thickness_over_chord=[0.1, 1e6, 0.1]), "thickness_over_chord"),
        (dict(chord_over_R=[0.1, 1e3, 0.1]), "chord_over_R"),
        (dict(radius_m=1e4, root_cutout_m=0.0), "radius_m"),
        (dict(area_over_c2=[0.1, 5.0, 0.1]), "area_over_c2"),
    ],
)
def test_blade_ranges(kw, name):
    with pytest.raises(GeometryError, match=rf"{name} .* outside the physical range \["):
        small_blade(**kw)


def test_rotor_and_vehicle_ranges():
    b = small_blade()
    with pytest.raises(GeometryError, match=r"omega_rad_s 1e-09 is outside .*\[0.1, 5000\]"):
        Rotor(b, 2, 1e-9, 1, np.zeros(3))
    with pytest.raises(GeometryError, match="hub_m"):
        Rotor(b, 2, 100.0, 1, np.array([1e300, 0.0, 0.0]))
    with pytest.raises(GeometryError, match="solidity"):
        Rotor(small_blade(chord_over_R=[0.5, 0.5, 0.5]), 12, 100.0, 1, np.zeros(3))
    v = preset("quadrotor")
    for kw, name in (
        (dict(mass_kg=1e-9), "mass_kg"),
        (dict(cg_m=np.array([0.0, 0.0, 1e300])), "cg_m"),
        (dict(fuselage_cp_m=np.array([0.0, -5e3, 0.0])), "fuselage_cp_m"),
    ):
        with pytest.raises(GeometryError, match=name):
            Vehicle(name="v", rotors=v.rotors, **{"mass_kg": 300.0, **kw})
    assert RANGES["mass_kg"][0] <= v.mass_kg <= RANGES["mass_kg"][1]


def test_tip_mach_limit():
    """M_tip = (Omega R + V) / c, the advancing tip; the paper's cases lie inside."""
    v = preset("quadrotor")
    for flight in (paper_hover(), paper_level()):
        check_vehicle_tip_mach(v, flight)
    c = paper_level().atmosphere.speed_of_sound_m_s
    r = v.rotors[0]
    assert tip_mach(r.omega_rad_s, r.radius_m, c, 28.33) == pytest.approx((110.0 * 1.1 + 28.33) / c)
    fast = v.with_rotors([replace(x, omega_rad_s=260.0) for x in v.rotors])  # 286 m/s tip
    with pytest.raises(RangeError, match=f"compact-source model's range \\(< {MAX_TIP_MACH:g}\\)"):
        check_vehicle_tip_mach(fast, paper_hover())
