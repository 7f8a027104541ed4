"""Fast-path benchmark: vehicle spec -> trim -> isolated-rotor loads -> per-rotor
spectra, with the split between trim, aerodynamics and acoustic spectra.

Cases (target: at most 5 s each, trim included):
* hexarotor, level flight at 28.33 m/s, the paper's 450 m x 300 m plane 150 m below on a 10 m
  grid (1,426 observers), shaft harmonics up to 10 x BPF;
* quadrotor in hover, the 100 m x 100 m plane 25 m below on a 1 m grid (10,201 observers), the
  same harmonics.

For each case it also prints the cache hit (same case again), the paper's
``identical_rotors=True`` variant, and, as a slow reference in the same run, the spectra computed
rotor by rotor without the exact mirror-image reuse, with the ratio.

Run: PYTHONPATH=. python bench/fastpath.py
"""

from __future__ import annotations

import time

import numpy as np

from engine import fastpath
from engine.fastpath import FastPathSettings, fast_path
from engine.flight import paper_hover, paper_level
from engine.observers import paper_plane
from engine.presets import hexarotor, quadrotor

HARMONICS = np.arange(2, 21, 2)  # BPF 1..10 for B = 2


def run_case(label, vehicle, flight, plane):
    obs = plane.points_m
    fastpath.clear_cache()
    t0 = time.perf_counter()
    res = fast_path(vehicle, flight, obs, HARMONICS)
    total = time.perf_counter() - t0
    t = res.timings_s
    print(
        f"{label}: {obs.shape[0]} observers, {HARMONICS.size} harmonics, {vehicle.n_rotors} rotors"
    )
    print(
        f"  cold      {total:6.2f} s  (trim {t['trim']:.2f} s, aero {t['aero']:.2f} s, "
        f"spectra {t['spectra']:.2f} s)  target <= 5 s"
    )
    t0 = time.perf_counter()
    again = fast_path(vehicle, flight, obs, HARMONICS)
    hit = time.perf_counter() - t0
    assert again is res
    print(f"  cache hit {hit * 1e3:6.2f} ms")
    t0 = time.perf_counter()
    ident = fast_path(vehicle, flight, obs, HARMONICS, identical_rotors=True)
    t_ident = time.perf_counter() - t0
    print(
        f"  identical_rotors=True (trim cached) {t_ident:6.2f} s "
        f"(aero {ident.timings_s['aero']:.2f} s, spectra {ident.timings_s['spectra']:.2f} s)"
    )
    t0 = time.perf_counter()
    slow = fast_path(
        vehicle, flight, obs, HARMONICS, settings=FastPathSettings(use_mirror_symmetry=False)
    )
    t_slow = time.perf_counter() - t0
    err = np.max(np.abs(slow.spectra.spectra - res.spectra.spectra)) / np.max(
        np.abs(res.spectra.spectra)
    )
    print(
        f"  reference without mirror reuse (trim cached) {t_slow:6.2f} s: spectra "
        f"{slow.timings_s['spectra']:.2f} s, ratio {slow.timings_s['spectra'] / t['spectra']:.2f}"
        f" x, max relative difference {err:.1e}"
    )
    return total


def main():
    a = run_case(
        "hexarotor level 28.33 m/s, 10 m grid", hexarotor(), paper_level(), paper_plane("level")
    )
    b = run_case("quadrotor hover, 1 m grid", quadrotor(), paper_hover(), paper_plane("hover"))
    print(
        f"summary: hexarotor forward flight {a:.2f} s, quadrotor hover {b:.2f} s "
        f"(target <= 5 s each)"
    )


def run_broadband():
    """Broadband (issue 23): the hexarotor in level flight on the paper's plane, the fast-path
    footprint field cold, then its broadband field (BPM per element, trim cached) in the same
    run. Target: broadband adds at most 50 %."""
    import os

    from engine import broadband
    from engine.acoustics.broadband.bands import third_octave_bands
    from engine.case import clear_cache, compute_field, paper_case

    third_octave_bands()  # the band library's import, once per process
    case = paper_case("hexarotor", "level")
    fastpath.clear_cache()
    clear_cache()
    broadband.clear_cache()
    print(f"broadband, hexarotor level 28.33 m/s, {case.plane.points_m.shape[0]} observers")
    t0 = time.perf_counter()
    compute_field(case)
    t_tonal = time.perf_counter() - t0
    load_tonal = os.getloadavg()[0]
    t0 = time.perf_counter()
    broadband.broadband_field(case)
    t_bb = time.perf_counter() - t0
    load_bb = os.getloadavg()[0]
    print(f"  tonal fast-path field (cold)  {t_tonal:6.2f} s  (load {load_tonal:.2f})")
    print(f"  broadband field (trim cached) {t_bb:6.2f} s  (load {load_bb:.2f})")
    print(f"  broadband / tonal = {t_bb / t_tonal:.2f}  (target <= 0.50)")


if __name__ == "__main__":
    main()
    run_broadband()
