"""Flyover physics (engine/flyover): retarded time, slow weighting, hover limit, mirror
symmetry, the directivity table, and the quasi-steady method against the time-domain
Farassat 1A reference of a whole pass."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from engine.acoustics.metrics import spl_db
from engine.acoustics.sources import rotor_sources
from engine.fastpath import FastPathSettings, fast_path
from engine.flyover import reference as ref
from engine.flyover.directivity import build_directivity
from engine.flyover.levels import exponential_time_weighting, pass_spectra
from engine.flyover.path import StraightPath, pass_geometry
from engine.flyover.schedule import PhaseSchedule
from engine.phases import mirrored_phases_rad
from engine.presets import preset

HARM = np.arange(2, 11, 2)  # 1..5 BPF: their Doppler bands do not overlap at 28.33 m/s
SETTINGS = FastPathSettings(n_elements=16)


def _schedule(duration_s: float, n_rot: int) -> PhaseSchedule:
    knots = np.linspace(0.0, duration_s, int(np.ceil(duration_s)) + 1)
    cols = [np.zeros_like(knots)]
    for i in range(1, n_rot):
        cols.append(np.radians(20.0 * np.sin(knots / (2.0 + i)) + 30.0 * (i - 2)))
    return PhaseSchedule(knots, np.column_stack(cols), 2)


def test_emission_time_is_exact():
    """t = tau + |x - y(tau)| / c holds for the closed-form emission time (path.py quadratic)."""
    path = StraightPath((-300.0, 20.0, 150.0), 0.3, 28.33, -2.0, 20.0)
    x = np.array([[10.0, -40.0, 0.0], [500.0, 300.0, 0.0]])
    t = np.linspace(0.0, 30.0, 7)
    tau = path.emission_time_s(x, t, 340.0)
    r = np.linalg.norm(x[:, None] - path.position_m(tau), axis=-1)
    assert np.max(np.abs(tau + r / 340.0 - t)) < 1e-9
    assert np.all(tau < t)


def test_slow_weighting_closed_forms():
    """Exponential time weighting (IEC 61672-1, T = 1 s): a step m0 from t = 0 gives
    m0 (1 - exp(-t/T)); a ramp m = t gives t - T (1 - exp(-t/T)). Exact for piecewise-linear
    histories, on a non-uniform grid too."""
    t = np.sort(np.concatenate([[0.0], np.random.default_rng(1).uniform(0, 5, 40), [5.0]]))
    ramp = exponential_time_weighting(t, t)
    assert np.allclose(ramp, t - (1 - np.exp(-t)), atol=1e-12)
    tt = np.linspace(0, 5, 101)
    step = exponential_time_weighting(np.concatenate([[-1e-9], tt]), np.r_[1.0, np.ones(101)])
    assert np.allclose(step[1:], 1 - np.exp(-(tt + 1e-9)), atol=1e-8)


@pytest.mark.slow
def test_directivity_table_matches_exact_spectra():
    """Interpolated per-rotor spectra (directivity.py) against the fast path's exact spectra at
    random positions 140..700 m from the vehicle: mean square within 0.02 dB."""
    v = preset("quadrotor")
    fl = StraightPath.centred_track(1200.0, 150.0, 28.33).flight_condition()
    rng = np.random.default_rng(0)
    q = np.column_stack(
        [rng.uniform(-600, 600, 30), rng.uniform(-250, 250, 30), np.full(30, -150.0)]
    )
    tab = build_directivity(v, fl, HARM, q, settings=SETTINGS)
    exact = fast_path(v, fl, q, HARM, settings=SETTINGS).spectra.spectra
    approx = tab.spectra(q)
    ms = (2 * np.abs(exact.sum(0)) ** 2).sum(-1)
    ms_t = (2 * np.abs(approx.sum(0)) ** 2).sum(-1)
    assert np.max(np.abs(spl_db(ms_t) - spl_db(ms))) < 0.02


def test_hover_limit_sel_is_steady_level_plus_duration():
    """Speed 0: SEL = L_steady + 10 log10(duration / 1 s), with L_steady the fast path's hover
    level at the receiver (no Doppler: M_r = 0, reception = emission + r/c)."""
    v = preset("quadrotor")
    path = StraightPath.centred_track(0.0, 25.0, 0.0, duration_s=12.5)
    fl = path.flight_condition()
    atm = fl.atmosphere
    rx = np.array([[30.0, 20.0, 0.0]])
    tau = np.linspace(0.0, path.duration_s, 26)
    geo = pass_geometry(path, rx, tau, atm.speed_of_sound_m_s)
    assert np.all(geo.mach_r == 0)
    tab = build_directivity(v, fl, HARM, geo.relative_m, settings=SETTINGS)
    ps = pass_spectra(tab, geo, atm, absorption=False)
    phases = np.radians([0.0, 40.0, -30.0, 70.0])
    lv = ps.levels(ps.harmonic_mean_square_pa2(phases, np.radians(5.0)))
    steady = fast_path(v, fl, rx - path.start_m, HARM, settings=SETTINGS).spectra
    level = spl_db(steady.mean_square_pa2(phases, np.radians(5.0)))[0]
    assert abs(lv.sel_db[0] - (level + 10 * np.log10(12.5))) < 0.02  # table interpolation
    assert abs(lv.lamax_db[0] - level) < 0.05  # 12.5 time constants: 1 - exp(-12.5)


def test_mirror_receivers_mirrored_schedule_same_sel():
    """Paper 3.3 symmetry: receivers at +-y under a mirror-symmetric vehicle, the second pass
    flown with the mirrored schedule (rotor i takes its mirror partner's phase), have equal SEL
    and LAmax (to the table's interpolation, which is itself mirror-symmetric)."""
    v = preset("quadrotor")
    path = StraightPath.centred_track(400.0, 150.0, 28.33)
    fl = path.flight_condition()
    atm = fl.atmosphere
    rx = np.array([[30.0, 150.0, 0.0], [30.0, -150.0, 0.0]])
    tau = np.linspace(0.0, path.duration_s, 141)
    geo = pass_geometry(path, rx, tau, atm.speed_of_sound_m_s)
    tab = build_directivity(v, fl, HARM, geo.relative_m, settings=SETTINGS)
    ps = pass_spectra(tab, geo, atm)
    sch = _schedule(path.duration_s, 4)
    psi = sch.at(tau)
    mirror = mirrored_phases_rad(psi, [3, 2, 1, 0], 2)
    a = ps.levels(ps.harmonic_mean_square_pa2(psi, np.radians(5.0)))
    b = ps.levels(ps.harmonic_mean_square_pa2(mirror, np.radians(5.0)))
    assert abs(a.sel_a_db[0] - b.sel_a_db[1]) < 1e-6
    assert abs(a.lamax_db[0] - b.lamax_db[1]) < 1e-6
    assert abs(a.sel_db[0] - a.sel_db[1]) > 0.1  # the schedule is not symmetric by itself


@pytest.mark.slow
def test_quasi_steady_against_time_domain_reference():
    """Quasi-steady pass (levels.py) against the time-domain Farassat 1A reference with the
    emission time solved per sample (reference.py), paper flyover geometry (level, 28.33 m/s,
    150 m), phases changing along the path, receivers under the track and 150 m abeam:
    SEL and A-weighted SEL within 0.5 dB, Lmax and LAmax (slow) within 1 dB. Absorption off
    (the reference is in a medium at rest without it)."""
    v = preset("quadrotor")
    path = StraightPath.centred_track(300.0, 150.0, 28.33)
    fl = path.flight_condition()
    atm = fl.atmosphere
    c = atm.speed_of_sound_m_s
    rx = np.array([[0.0, 0.0, 0.0], [0.0, 150.0, 0.0]])
    sch = _schedule(path.duration_s, 4)
    tau = np.linspace(0.0, path.duration_s, 241)
    geo = pass_geometry(path, rx, tau, c)
    tab = build_directivity(v, fl, HARM, geo.relative_m, settings=SETTINGS)
    ps = pass_spectra(tab, geo, atm, absorption=False)
    qs = ps.levels(ps.harmonic_mean_square_pa2(sch.at(tau), 0.0))
    res = fast_path(v, fl, rx, HARM, settings=SETTINGS)
    srcs = [
        rotor_sources(
            replace(s.rotor, initial_azimuth_rad=0.0),
            s.loads,
            body_to_acoustic=res.body_to_acoustic,
        )
        for s in res.solutions
    ]
    rate = sch.increments_rad() / np.diff(sch.knot_times_s)[:, None]

    def phases(t):
        k = np.clip(np.searchsorted(sch.knot_times_s, t, side="right") - 1, 0, rate.shape[0] - 1)
        inside = ((t >= 0) & (t <= path.duration_s))[..., None]
        return sch.at(t.ravel()).reshape(t.shape + (4,)), np.where(inside, rate[k], 0.0)

    cut = ref.band_limit_cutoff_hz(int(HARM.max()), 2, v.omega_rad_s, path.speed_m_s / c)
    for k in range(2):
        t = np.arange(geo.t_s[k, 0], geo.t_s[k, -1], 1 / 600.0)
        p = ref.pass_pressure(srcs, path, phases, rx[k : k + 1], t, atm.density_kg_m3, c)
        m = ref.pass_metrics(t, p, cut)
        assert abs(m["sel_db"][0] - qs.sel_db[k]) < 0.5
        assert abs(m["sel_a_db"][0] - qs.sel_a_db[k]) < 0.5
        assert abs(m["lamax_db"][0] - qs.lamax_db[k]) < 1.0
        assert abs(m["lamax_a_db"][0] - qs.lamax_a_db[k]) < 1.0
