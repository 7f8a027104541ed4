"""Blade-element momentum theory and airfoil polars."""

from dataclasses import replace

import numpy as np
import pytest

from engine.aero.bemt import AeroError, solve_rotor
from engine.aero.collective import solve_rotor_for_thrust
from engine.aero.polars import (
    BladePolars,
    ParametricPolar,
    PolarError,
    TablePolar,
    blade_polars_from_csv_text,
)
from engine.atmosphere import isa
from engine.constants import G_M_S2
from engine.presets import quadrotor

RHO = isa(25.0, 8.0).density_kg_m3
HOVER_THRUST_N = 300.0 * G_M_S2 / 4


@pytest.fixture(scope="module")
def hover_solution():
    rotor = quadrotor().rotors[0]
    return solve_rotor_for_thrust(rotor, HOVER_THRUST_N, np.zeros(3), RHO)


# -- polars ------------------------------------------------------------------------------------


def test_parametric_polar_attached_branch_and_drag_polar():
    """Attached flow: Cl = a (alpha - alpha0) and Cd = Cd0 + k Cl^2 exactly (the model's
    definition); the post-stall branch starts at the stall point with the same values."""
    p = ParametricPolar()
    a = np.radians(np.linspace(-10, 13, 47))
    cl, cd = p.coefficients(a)
    np.testing.assert_allclose(
        cl, p.lift_slope_per_rad * (a - p.zero_lift_angle_rad), rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(cd, p.cd0 + p.k_drag * cl**2, rtol=1e-12)
    eps = 1e-7
    lo = p.coefficients(p.stall_angle_rad - eps)
    hi = p.coefficients(p.stall_angle_rad + eps)
    np.testing.assert_allclose(lo, hi, atol=1e-5)


def test_parametric_polar_post_stall_has_lift_loss_and_flat_plate_drag():
    """Viterna-Corrigan: past stall Cl falls below Cl_max and Cd reaches Cd_max at 90 deg;
    the polar is continuous round the full circle (no drag-free or stall-free toy)."""
    p = ParametricPolar()
    a = np.radians(np.linspace(-180, 180, 7201))
    cl, cd = p.coefficients(a)
    assert cl.max() == pytest.approx(p.cl_max, rel=1e-3)
    assert np.all(cd > 0)
    assert p.coefficients(np.radians(30.0))[0] < 0.9 * p.cl_max
    assert p.coefficients(np.radians(90.0))[1] == pytest.approx(p.cd_max, rel=1e-9)
    assert np.max(np.abs(np.diff(cl))) < 0.02 and np.max(np.abs(np.diff(cd))) < 0.02


def test_csv_tables_interpolate_in_alpha_and_radius():
    """Table polars: linear interpolation in alpha within a section and in r/R between
    sections; stall angle = alpha of max Cl."""
    text = (
        "r_over_R,alpha_deg,cl,cd\n"
        "0.2,-10,-0.8,0.02\n0.2,0,0.2,0.01\n0.2,12,1.4,0.03\n"
        "1.0,-10,-0.9,0.02\n1.0,0,0.1,0.01\n1.0,10,1.2,0.03\n"
    )
    bp = blade_polars_from_csv_text(text)
    cl, cd = bp.coefficients(np.radians([[0.0, 6.0]]), np.array([0.2, 0.6]))
    assert cl[0, 0] == pytest.approx(0.2)
    # alpha 6 deg at r/R 0.6: halfway between 0.2 + 0.6 * 0.5 * ... sections
    cl_a = 0.2 + (1.4 - 0.2) * 6 / 12
    cl_b = 0.1 + (1.2 - 0.1) * 6 / 10
    assert cl[0, 1] == pytest.approx(0.5 * (cl_a + cl_b))
    assert bp.polar_at(0.6).coefficients(np.radians(6.0))[0] == pytest.approx(cl[0, 1])
    pos, _ = bp.stall_angles_rad(np.array([0.2, 1.0]))
    np.testing.assert_allclose(np.degrees(pos), [12.0, 10.0])
    # beyond the table: post-stall extension, not a clamp
    assert bp.coefficients(np.radians(40.0), 0.2)[1] > 0.3


@pytest.mark.parametrize(
    "text, message",
    [
        ("alpha_deg,cl\n0,0.1\n", "lacks column"),
        ("alpha_deg,cl,cd\n-5,0,0.01\n0,0.5,0.01\n", "at least 3"),
        ("alpha_deg,cl,cd\n-5,0,0.01\n5,0.5,0.01\n2,0.3,0.01\n", "increasing"),
        ("alpha_deg,cl,cd\n-5,0,0.0\n0,0.5,0.01\n5,1,0.01\n", "drag-free"),
    ],
)
def test_csv_polar_errors(text, message):
    with pytest.raises(PolarError, match=message):
        blade_polars_from_csv_text(text)


# -- hover BEMT against momentum theory -----------------------------------------------------------


def test_hover_induced_power_against_momentum_theory(hover_solution):
    """BEMT induced power within 15 % of the ideal momentum-theory power
    T^1.5 / sqrt(2 rho A) times the tip-loss factor 1/B_tip, with Prandtl's
    B_tip = 1 - sqrt(2 C_T) / B (Leishman, Principles of Helicopter Aerodynamics, eq. 3.134)."""
    sol = hover_solution
    rotor = sol.rotor
    area = np.pi * rotor.radius_m**2
    t = sol.thrust_n
    assert t == pytest.approx(HOVER_THRUST_N, rel=1e-4)
    ideal = t**1.5 / np.sqrt(2 * RHO * area)
    ct = t / (RHO * area * (rotor.omega_rad_s * rotor.radius_m) ** 2)
    b_tip = 1 - np.sqrt(2 * ct) / rotor.n_blades
    expected = ideal / b_tip
    assert abs(sol.induced_power_w / expected - 1) < 0.15
    # and the losses do make it exceed the ideal
    assert sol.induced_power_w > ideal


def test_hover_figure_of_merit(hover_solution):
    """Figure of merit FM = T^1.5 / sqrt(2 rho A) / P of the preset rotor in
    hover lies between 0.55 and 0.85."""
    sol = hover_solution
    area = np.pi * sol.rotor.radius_m**2
    fm = sol.thrust_n**1.5 / np.sqrt(2 * RHO * area) / sol.power_w
    assert 0.55 < fm < 0.85


def test_hover_without_losses_matches_annulus_momentum():
    """With the loss factors off, every annulus obeys dT = 4 pi rho r v^2 dr exactly (simple
    momentum theory, Leishman eq. 3.99); with them on, the tip annulus carries less thrust."""
    rotor = replace(quadrotor().rotors[0], collective_rad=np.radians(3.5))
    sol = solve_rotor(rotor, np.zeros(3), RHO, tip_loss=False, root_loss=False)
    ld = sol.loads
    dT = rotor.n_blades * ld.force_on_blade_n[0, :, 2]
    v = sol.induced_velocity_m_s[0]
    np.testing.assert_allclose(dT, 4 * np.pi * RHO * ld.r_m * v * np.abs(v) * ld.dr_m, rtol=1e-7)
    lossy = solve_rotor(rotor, np.zeros(3), RHO)
    assert lossy.loads.force_on_blade_n[0, -1, 2] < 0.8 * ld.force_on_blade_n[0, -1, 2]


def test_climb_reduces_induced_velocity_as_momentum_theory():
    """Axial climb: at equal thrust the induced velocity falls as momentum theory says,
    v/v_h = -Vc/(2 v_h) + sqrt((Vc/(2 v_h))^2 + 1) (Leishman eq. 2.86); the BEMT mean inflow
    ratio follows within 5 %."""
    rotor = quadrotor().rotors[0]
    hover = solve_rotor_for_thrust(rotor, HOVER_THRUST_N, np.zeros(3), RHO)
    vc = 5.0
    climb = solve_rotor_for_thrust(rotor, HOVER_THRUST_N, np.array([0.0, 0.0, -vc]), RHO)
    v_h = hover.mean_induced_velocity_m_s
    ratio = climb.mean_induced_velocity_m_s / v_h
    x = vc / (2 * v_h)
    assert ratio == pytest.approx(-x + np.sqrt(x * x + 1), rel=0.05)
    assert climb.rotor.collective_rad > hover.rotor.collective_rad


# -- loads contract ------------------------------------------------------------------------------


def test_loads_contract_and_revolution_averages():
    """RotorLoads: (n_az >= 72, n_elem >= 16, 3) body-frame forces on blade 0 at
    psi_m = 2 pi m / n_az; B x the azimuth mean of the element sums is the hub force, and the
    torque equals -chi times the mean aerodynamic moment about the shaft."""
    rotor = replace(quadrotor().rotors[1], collective_rad=np.radians(3.0))  # clockwise
    w = np.array([-27.9, 0.0, -4.6])
    sol = solve_rotor(rotor, w, RHO, n_elements=16, n_azimuth=72)
    f = sol.loads.force_on_blade_n
    assert f.shape == (72, 16, 3) and not sol.loads.axisymmetric
    b = rotor.n_blades
    np.testing.assert_allclose(b * f.sum(1).mean(0), sol.force_n, rtol=1e-12)
    assert sol.thrust_n == pytest.approx(sol.force_n[2])
    psi = sol.loads.azimuth_rad[:, None]
    r = sol.loads.r_m[None, :]
    mz = (r * np.cos(psi) * f[..., 1] - r * np.sin(psi) * f[..., 0]).sum(1).mean() * b
    assert sol.torque_nm == pytest.approx(-rotor.direction * mz, rel=1e-10)
    assert sol.torque_nm > 0 and sol.power_w == pytest.approx(sol.torque_nm * rotor.omega_rad_s)
    # the 1/rev loading variation reaches the loads (no averaging)
    fz = f[..., 2].sum(1)
    assert np.ptp(fz) > 0.2 * np.mean(fz)
    hover = solve_rotor(rotor, np.zeros(3), RHO)
    assert hover.loads.axisymmetric and np.ptp(hover.loads.force_on_blade_n[..., 2], 0).max() < 1e-9


def test_mirror_symmetry_of_clockwise_rotor_in_edgewise_flow():
    """A clockwise rotor in edgewise flow is the mirror image (y -> -y,
    psi -> -psi) of the counter-clockwise one, computed independently; a plain copy is not."""
    base = replace(quadrotor().rotors[0], collective_rad=np.radians(2.0))
    w = np.array([-27.9, 0.0, -4.6])
    ccw = solve_rotor(base, w, RHO)
    cw = solve_rotor(replace(base, direction=-1), w, RHO)
    mirror = ccw.mirrored()
    scale = np.abs(ccw.loads.force_on_blade_n).max()
    np.testing.assert_allclose(
        cw.loads.force_on_blade_n, mirror.loads.force_on_blade_n, atol=1e-9 * scale
    )
    np.testing.assert_allclose(cw.force_n, ccw.force_n * [1, -1, 1], atol=1e-9 * scale)
    np.testing.assert_allclose(cw.moment_nm, ccw.moment_nm * [-1, 1, -1], atol=1e-8 * scale)
    assert cw.torque_nm == pytest.approx(ccw.torque_nm, rel=1e-9)
    # advancing side differs: a copy would be wrong
    diff = np.abs(cw.loads.force_on_blade_n - ccw.loads.force_on_blade_n).max()
    assert diff > 0.1 * scale
    assert abs(ccw.roll_moment_nm) > 50 and ccw.roll_moment_nm == pytest.approx(
        -cw.roll_moment_nm, rel=1e-9
    )


def test_stall_flag():
    """Stall margin: a large collective pushes the sections past the stall angle and the rotor
    is flagged; the trimmed hover rotor is not."""
    rotor = quadrotor().rotors[0]
    ok = solve_rotor(replace(rotor, collective_rad=np.radians(3.5)), np.zeros(3), RHO)
    assert not ok.stalled and ok.min_stall_margin_rad > 0
    bad = solve_rotor(replace(rotor, collective_rad=np.radians(25.0)), np.zeros(3), RHO)
    assert bad.stalled and bad.max_alpha_rad > ParametricPolar().stall_angle_rad


def test_solver_input_errors():
    rotor = quadrotor().rotors[0]
    with pytest.raises(AeroError, match="n_elements"):
        solve_rotor(rotor, np.zeros(3), RHO, n_elements=8)
    with pytest.raises(AeroError, match="finite"):
        solve_rotor(rotor, [np.nan, 0, 0], RHO)
    with pytest.raises(AeroError, match="outside the range"):
        solve_rotor_for_thrust(rotor, 1e6, np.zeros(3), RHO)


def test_blade_polars_validation():
    with pytest.raises(PolarError):
        BladePolars([0.5, 0.4], [ParametricPolar(), ParametricPolar()])
    with pytest.raises(PolarError):
        ParametricPolar(cd0=0.0)
    with pytest.raises(PolarError):
        TablePolar([-0.1, 0.0, 0.1], [0, 0.1, np.nan], [0.01] * 3)


def test_prandtl_glauert_closed_form_on_the_parametric_polar():
    """Attached flow: Cl(alpha, M) = a (alpha - alpha0) / sqrt(1 - M^2) (Prandtl-Glauert),
    M held at the drag-divergence Mach number 0.8 above it; Cd = Cd0 + k Cl^2 with that Cl;
    mach None and compressibility=False are unchanged; a table polar measured at M = 0 gets the
    same Prandtl-Glauert factor."""
    from engine.aero.polars import ParametricPolar, TablePolar, prandtl_glauert_factor

    p = ParametricPolar()
    alpha = np.radians([-4.0, 0.0, 5.0, 10.0])
    cl0, _ = p.coefficients(alpha)
    for m, factor in ((0.0, 1.0), (0.3, 1 / np.sqrt(1 - 0.09)), (0.6, 1.25), (0.95, 1 / 0.6)):
        cl, cd = p.coefficients(alpha, np.full(alpha.shape, m))
        assert np.allclose(cl, cl0 * factor, rtol=1e-12)
        assert np.allclose(cd, p.cd0 + p.k_drag * cl * cl, rtol=1e-12)
        assert prandtl_glauert_factor(m) == pytest.approx(factor, rel=1e-12)
    off = ParametricPolar(compressibility=False)
    assert np.array_equal(off.coefficients(alpha, np.full(alpha.shape, 0.6))[0], cl0)
    # past stall the Viterna branch starts from the corrected stall point: still continuous
    a_s = p.stall_angle_rad
    lo, _ = p.coefficients(np.array([a_s - 1e-9]), np.array([0.6]))
    hi, _ = p.coefficients(np.array([a_s + 1e-9]), np.array([0.6]))
    assert lo[0] == pytest.approx(hi[0], rel=1e-6)
    # a table measured at M = 0 gets the same factor; switched off, it ignores M
    args = (np.radians([-10.0, 0.0, 10.0]), [-0.8, 0.2, 1.1], [0.02, 0.01, 0.03])
    t = TablePolar(*args)
    m06 = np.full(alpha.shape, 0.6)
    assert np.allclose(t.coefficients(alpha, m06)[0], 1.25 * t.coefficients(alpha)[0], rtol=1e-12)
    t_off = TablePolar(*args, compressibility=False)
    assert np.array_equal(t_off.coefficients(alpha, m06)[0], t_off.coefficients(alpha)[0])


def test_bemt_with_the_speed_of_sound_raises_the_lift_by_prandtl_glauert():
    """Hover at fixed collective: with the section Mach numbers the thrust rises, by less
    than the tip's Prandtl-Glauert factor (inboard sections are slower) and more than 1."""
    rotor = replace(quadrotor().rotors[0], collective_rad=np.radians(4.0))
    c = 340.0
    inc = solve_rotor(rotor, np.zeros(3), 1.2)
    comp = solve_rotor(rotor, np.zeros(3), 1.2, speed_of_sound_m_s=c)
    m_tip = rotor.omega_rad_s * rotor.radius_m / c
    assert 1.0 < comp.thrust_n / inc.thrust_n < 1 / np.sqrt(1 - m_tip**2)
