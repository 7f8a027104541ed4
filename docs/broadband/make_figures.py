"""Figures of docs/acoustics.md, section "Broadband self-noise" (run from the repository root:
``python docs/broadband/make_figures.py``; writes docs/broadband/*.png and prints the tables).

* bpm_report.png: the BPM model against the report's own predictions (NASA RP-1218), the
  digitised curves of tests/engine/bpm_data;
* quadrotor_hover_spectrum.png: one-third-octave spectra of the quadrotor in hover at the
  observer (0, 30, -25) m: tones (unsynchronised), broadband and total.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from engine.acoustics.broadband.bpm import section_self_noise
from engine.acoustics.metrics import spl_db
from engine.broadband import broadband_field, tonal_bands
from engine.case import compute_field, paper_case
from engine.observers import ObserverGrid

HERE = Path(__file__).parent
DATA = HERE.parent.parent / "tests" / "engine" / "bpm_data"
NOMINAL = np.array(
    [100, 125, 160, 200, 250, 315, 400, 500, 630, 800, 1000, 1250, 1600, 2000, 2500, 3150]
    + [4000, 5000, 6300, 8000, 10000, 12500, 16000, 20000, 25000, 31500, 40000],
    dtype=float,
)
FIELDS = {
    "TBL-TE-suction": ("tbl_suction_pa2", "C0", "suction"),
    "TBL-TE-pressure": ("tbl_pressure_pa2", "C1", "pressure"),
    "separation": ("separation_pa2", "C2", "separation"),
    "LBL-VS": ("lbl_vs_pa2", "C3", "LBL-VS"),
    "tip": ("tip_pa2", "C4", "tip"),
    "bluntness": ("bluntness_pa2", "C5", "bluntness"),
}
# (title, stem, conditions, mechanisms)
PANELS = [
    ("Fig. 11a: c 30.48 cm, 71.3 m/s, 0 deg", "figure11-a", (0.3048, 71.3, 0.0, True), {}),
    ("Fig. 12a: c 30.48 cm, 71.3 m/s, 1.5 deg", "figure12-U71.3", (0.3048, 71.3, 1.5, True), {}),
    ("Fig. 28a: c 10.16 cm, 71.3 m/s, 6.7 deg", "figure28-a", (0.1016, 71.3, 6.7, True), {}),
    ("Fig. 39d: c 2.54 cm, 31.7 m/s, 4.8 deg", "figure39-d", (0.0254, 31.7, 4.8, True), {}),
    ("Fig. 45a: untripped, 71.3 m/s, 1.5 deg", "figure45-a", (0.3048, 71.3, 1.5, False), {}),
    ("Fig. 54a: LBL-VS, c 15.24 cm, 2.7 deg", "figure54-a", (0.1524, 71.3, 2.7, False), {}),
    ("Fig. 69a: stall, c 5.08 cm, 15.4 deg", "figure69-a", (0.0508, 71.3, 15.4, False), {}),
    (
        "Fig. 91: tip vortex, 10.8 deg",
        "figure91",
        (0.1524, 71.3, 10.8, False),
        {"span_m": 0.3048, "tip_alpha_rad": 0.71 * np.radians(10.8)},
    ),
    (
        "Fig. 98b: bluntness h 1.1 mm, 69.5 m/s",
        "figure98-b",
        (0.6096, 69.5, 0.0, True),
        {"te_thickness_m": 1.1e-3},
    ),
    (
        "Fig. 99d: bluntness h 2.5 mm, 38.6 m/s",
        "figure99-d",
        (0.6096, 38.6, 0.0, True),
        {"te_thickness_m": 2.5e-3},
    ),
]


def _png(fig: Figure, name: str) -> None:
    FigureCanvasAgg(fig)
    fig.savefig(HERE / name, dpi=110)
    print(f"wrote {HERE / name}")


def bpm_report() -> None:
    fig = Figure(figsize=(13, 10), layout="constrained")
    axes = fig.subplots(4, 3).ravel()
    for ax, (title, stem, (c, u, a, trip), extra) in zip(axes, PANELS, strict=False):
        kw = {"span_m": 0.4572, **extra}
        noise = section_self_noise(
            NOMINAL,
            c,
            kw.pop("span_m"),
            u,
            np.radians(a),
            1.22,
            np.pi / 2,
            np.pi / 2,
            kinematic_viscosity_m2_s=1.4529e-5,
            speed_of_sound_m_s=340.46,
            tripped=trip,
            lbl_vs_on=not trip,
            **kw,
        )
        for mech, (attr, colour, label) in FIELDS.items():
            path = DATA / f"{stem}-{mech}.csv"
            if not path.exists():
                continue
            d = np.loadtxt(path, delimiter=",", ndmin=2)
            ax.plot(d[:, 0] * 1e3, d[:, 1], "o", color=colour, ms=3.5, mfc="none")
            ax.plot(NOMINAL, spl_db(getattr(noise, attr)), "-", color=colour, label=label)
        ax.set_xscale("log")
        ax.set_xlim(200, 40000)
        ax.set_ylim(30, 80)
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in axes[len(PANELS) :]:
        ax.set_visible(False)
    fig.supxlabel("one-third-octave band centre frequency [Hz]")
    fig.supylabel("SPL [dB re 20 uPa], r = 1.22 m")
    fig.suptitle("BPM model (lines) against the report's predictions (circles, digitised)")
    _png(fig, "bpm_report.png")


def quadrotor_hover() -> None:
    case = paper_case("quadrotor", "hover")
    point = ObserverGrid(x_m=np.array([0.0]), y_m=np.array([30.0]), z_m=-25.0)
    for weighted in (False, True):
        from dataclasses import replace

        c = replace(case, plane=point, a_weighting=weighted)
        field = compute_field(c)
        bb = broadband_field(c)
        tones_u = tonal_bands(field.spectra, None)[0]
        tones_s = tonal_bands(field.spectra, np.zeros(4))[0]
        broad = bb.band_pa2[0]
        unit = "dB(A)" if weighted else "dB"
        print(
            f"quadrotor hover at (0, 30, -25) m [{unit}]: tonal unsync {spl_db(tones_u.sum()):.1f},"
            f" sync(0) {spl_db(tones_s.sum()):.1f}, broadband {spl_db(broad.sum()):.1f}, total "
            f"unsync {spl_db((tones_u + broad).sum()):.1f}, sync(0) "
            f"{spl_db((tones_s + broad).sum()):.1f}"
        )
        if weighted:
            continue
        fig = Figure(figsize=(8, 4.5), layout="constrained")
        ax = fig.subplots()
        f = bb.bands.nominal_hz
        ax.step(f, spl_db(tones_u), where="mid", label="tonal, unsynchronised", color="C0")
        ax.step(f, spl_db(broad), where="mid", label="broadband (BPM)", color="C2")
        ax.step(f, spl_db(tones_u + broad), where="mid", label="total", color="k")
        ax.set_xscale("log")
        ax.set_ylim(0, max(spl_db(tones_u + broad)) + 5)
        ax.set_xlabel("one-third-octave band [Hz]")
        ax.set_ylabel("SPL [dB re 20 uPa]")
        ax.set_title("quadrotor, hover, observer (0, 30, -25) m")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        _png(fig, "quadrotor_hover_spectrum.png")


if __name__ == "__main__":
    bpm_report()
    quadrotor_hover()
