"""Generate docs/validation.md: the paper's sector studies reproduced next to its Tables 4 and 6.

For both presets it runs the hover sweep (nine 40-degree sectors, analytic model, paper
Table 4) and the level-flight sweep (front/port/starboard within 200 m, blade-element fast
model, paper Table 6) with ``sbo`` at the given budget, next to the ``direct`` reference
optimum, and writes footprint figures in the style of the paper's Figures 9 and 11 into
``docs/validation/``. Every number in the generated page is the one measured in that run.

    OPENBLAS_NUM_THREADS=1 python bench/bench_validation.py        # writes docs/validation.md
    python bench/bench_validation.py --budget 40 --reference-evals 3000   # quicker
"""

from __future__ import annotations

import argparse
import datetime
import os
import time

import numpy as np

from engine import __version__
from engine.acoustics.metrics import mean_db, spl_db
from engine.case import compute_field, paper_case
from studies.footprint import footprint
from studies.render import footprint_png
from studies.sector import optimize_sector

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Paper Table 4 (hover, optimised sector means) and its unsynchronised row [dB].
PAPER_HOVER = {
    "quadrotor": [60.4, 62.4, 57.9, 59.6, 61.3, 62.4, 58.1, 57.2, 59.4],
    "hexarotor": [63.4, 59.7, 61.7, 60.4, 61.5, 62.9, 60.7, 60.1, 60.9],
}
PAPER_HOVER_UNSYNC = {"quadrotor": 68.5, "hexarotor": 70.3}
PAPER_HOVER_MEAN_REDUCTION = {"quadrotor": 8.6, "hexarotor": 9.1}
#: Paper Table 6 (level flight 28.33 m/s): (reference, optimised) per region [dB].
PAPER_LEVEL = {
    "quadrotor": {"front": (71.1, 61.5), "port": (70.0, 60.4), "starboard": (70.0, 60.4)},
    "hexarotor": {"front": (71.6, 61.8), "port": (70.6, 62.9), "starboard": (70.6, 62.9)},
}
#: Sectors shown in the Figure-9-style panels (the paper shows five of nine).
FIG9_SECTORS = (0, 2, 4, 6, 8)


def fmt_ph(p):
    return "[" + ", ".join(f"{v:.1f}" for v in p) + "]"


def figure(path, field, phases_rad, sector, title, levels):
    fp = footprint(field, phases_rad, target=sector)
    png = footprint_png(fp, title=title, outline_sectors=False, levels_db=levels)
    with open(path, "wb") as fh:
        fh.write(png)


def study(preset, flight, args, fig_dir, rel_dir):
    """Sweep one preset/flight; returns markdown lines and a summary dict."""
    t0 = time.perf_counter()
    try:
        case = paper_case(preset, flight, airspeed_m_s=28.33)
        field = compute_field(case)
    except (ValueError, ImportError) as exc:
        return [f"*Not computed in this build: {exc}*", ""], None
    t_field = time.perf_counter() - t0
    levels = (60, 65, 70, 75) if flight == "hover" else (60, 65, 70, 72, 75)
    unsync_plane = float(mean_db(spl_db(field.spectra.unsynchronized_mean_square_pa2())))
    rows, figs = [], []
    for k, sector in enumerate(field.sectors):
        budget = args.budget_hexarotor if preset == "hexarotor" else args.budget
        sbo = optimize_sector(
            field, sector, method=args.method, budget=budget, seed=args.seed, include_history=False
        )
        ref = min(
            (
                optimize_sector(
                    field,
                    sector,
                    method="direct",
                    budget=args.reference_evals,
                    seed=100 + r,
                    include_history=False,
                    options={"tol": 0.0},
                )
                for r in range(args.reference_runs)
            ),
            key=lambda row: row["optimized_mean_db"],
        )
        rows.append((sector, sbo, ref))
        if flight == "level" or k in FIG9_SECTORS:
            name = f"{flight}_{preset}_{sector.label.replace(' ', '_')}.png"
            figure(
                os.path.join(fig_dir, name),
                field,
                np.radians(sbo["phases_deg"]),
                sector,
                f"{preset} {flight}: {sector.label} deg, dPsi = {fmt_ph(sbo['phases_deg'])}",
                levels,
            )
            figs.append((sector.label, f"{rel_dir}/{name}"))
    name = f"{flight}_{preset}_unsynchronized.png"
    figure(
        os.path.join(fig_dir, name), field, None, None, f"{preset} {flight}: unsynchronized", levels
    )
    figs.insert(0, ("unsynchronized", f"{rel_dir}/{name}"))
    elapsed = time.perf_counter() - t0

    out = []
    out.append(
        f"Model `{case.model}`, {len(case.harmonics)} harmonics kept "
        f"({case.harmonics.min()}..{case.harmonics.max()}), ground grid "
        f"{case.plane.shape[1]} x {case.plane.shape[0]} at "
        f"{case.plane.x_m[1] - case.plane.x_m[0]:g} m, "
        f"{-case.plane.z_m:g} m below; spectra {t_field:.1f} s, study {elapsed:.0f} s. "
        f"Unsynchronised mean over the whole plane: {unsync_plane:.1f} dB"
        + (f" (paper Table 4: {PAPER_HOVER_UNSYNC[preset]} dB)." if flight == "hover" else ".")
    )
    out.append("")
    if flight == "hover":
        out.append(
            "| sector [deg] | unsync. dB | optimised dB (sbo) | paper optimised dB "
            "| direct dB | reduction dB (sbo) | largest increase elsewhere dB "
            "| Delta Psi (sbo) [deg] |"
        )
        out.append("|---|---|---|---|---|---|---|---|")
        for (sector, sbo, ref), paper in zip(rows, PAPER_HOVER[preset], strict=False):
            out.append(
                f"| {sector.label} | {sbo['unsynchronized_mean_db']:.1f} | "
                f"{sbo['optimized_mean_db']:.1f} | {paper:.1f} | "
                f"{ref['optimized_mean_db']:.1f} | {sbo['reduction_db']:.1f} | "
                f"{sbo['max_increase_elsewhere_db']:.1f} | "
                f"{fmt_ph(sbo['phases_deg'])} |"
            )
        paper_red = PAPER_HOVER_MEAN_REDUCTION[preset]
    else:
        out.append(
            "| region | unsync. dB | paper reference dB | optimised dB (sbo) "
            "| paper optimised dB | direct dB | reduction dB (sbo) "
            "| largest increase elsewhere dB | Delta Psi (sbo) [deg] |"
        )
        out.append("|---|---|---|---|---|---|---|---|---|")
        for sector, sbo, ref in rows:
            p_ref, p_opt = PAPER_LEVEL[preset][sector.label]
            out.append(
                f"| {sector.label} | {sbo['unsynchronized_mean_db']:.1f} | {p_ref:.1f} | "
                f"{sbo['optimized_mean_db']:.1f} | {p_opt:.1f} | "
                f"{ref['optimized_mean_db']:.1f} | {sbo['reduction_db']:.1f} | "
                f"{sbo['max_increase_elsewhere_db']:.1f} | "
                f"{fmt_ph(sbo['phases_deg'])} |"
            )
        paper_red = float(np.mean([a - b for a, b in PAPER_LEVEL[preset].values()]))
    red_sbo = float(np.mean([r[1]["reduction_db"] for r in rows]))
    red_ref = float(np.mean([r[2]["reduction_db"] for r in rows]))
    out.append("")
    out.append(
        f"Mean sector reduction: sbo {red_sbo:.2f} dB, direct {red_ref:.2f} dB, "
        f"paper {paper_red:.1f} dB."
    )
    out.append("")
    out.append(" ".join(f"![{label}]({path})" for label, path in figs))
    out.append("")
    return out, {"sbo": red_sbo, "direct": red_ref, "paper": paper_red}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--method", default="sbo")
    ap.add_argument("--budget", type=int, default=80, help="evaluations per sector (quadrotor)")
    ap.add_argument("--budget-hexarotor", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reference-evals", type=int, default=20000)
    ap.add_argument("--reference-runs", type=int, default=3)
    ap.add_argument("--presets", default="quadrotor,hexarotor")
    ap.add_argument("--flights", default="hover,level")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "validation.md"))
    args = ap.parse_args(argv)
    fig_dir = os.path.join(os.path.dirname(args.out), "validation")
    os.makedirs(fig_dir, exist_ok=True)
    rel_dir = "validation"
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Validation: the paper's sector studies",
        "",
        f"Generated by `bench/bench_validation.py` on {stamp} (engine {__version__}); every number "
        "below was measured in that run. Method "
        f"`{args.method}` with {args.budget} (quadrotor) / {args.budget_hexarotor} (hexarotor) "
        f"evaluations per sector, seed {args.seed}; "
        f"`direct` = the best of {args.reference_runs} differential-evolution runs of up to "
        f"{args.reference_evals} evaluations (the reference optimum). Sector means are the paper's eq. 12 (mean of dB over the "
        "sector's ground observers); the unsynchronised reference is the energy sum over rotors "
        "(paper 2.1.3). The largest increase elsewhere is the maximum, over the plane outside "
        "the sector, of the optimised SPL minus the unsynchronised SPL (paper 3.3 reports up "
        "to 10 dB).",
        "",
        "The paper's optimised values come from its full toolchain (UPM/APSIM with "
        "interactions) evaluated at phases optimised on a simpler model, so they are not "
        "expected to match ours to the decibel; the comparison is of the achievable "
        "reduction and of its pattern over the sectors. The figures here are of the case's "
        "model (analytic in hover, the isolated-rotor fast path in level flight); phases "
        "optimised and verified on the full-interaction model are in docs/optimizer.md "
        "(in level flight the fast path overestimates its own phases' reductions by "
        "4-17 dB).",
        "",
    ]
    summary = {}
    for flight in args.flights.split(","):
        title = {
            "hover": "Hover, 25 m (paper Table 4, Figure 9)",
            "level": "Level flight 28.33 m/s, 150 m (paper Table 6, Figure 11)",
        }[flight]
        lines += [f"## {title}", ""]
        for preset in args.presets.split(","):
            print(f"{flight} {preset} ...", flush=True)
            lines += [f"### {preset}", ""]
            body, summ = study(preset, flight, args, fig_dir, rel_dir)
            lines += body
            summary[(flight, preset)] = summ
    lines += [
        "## Summary",
        "",
        "| flight | preset | mean reduction sbo dB | direct dB | paper dB |",
        "|---|---|---|---|---|",
    ]
    for (flight, preset), s in summary.items():
        if s is None:
            lines.append(f"| {flight} | {preset} | not computed | | |")
        else:
            lines.append(
                f"| {flight} | {preset} | {s['sbo']:.2f} | {s['direct']:.2f} | {s['paper']:.1f} |"
            )
    lines.append("")
    with open(args.out, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
    print("\n".join(lines[-(len(summary) + 3) :]))
    print(f"wrote {args.out} and figures in {fig_dir}")


if __name__ == "__main__":
    main()
