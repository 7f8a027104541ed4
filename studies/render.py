"""The footprint PNG: a ground contour map in the style of the paper's Figures 9 and 11.

One renderer for the CLI (footprint, optimize, sweep, verify), the API route and the bench.
It uses matplotlib's object API only (``Figure`` and the Agg canvas): no pyplot, no
``matplotlib.use``, so it never changes the caller's backend and is safe in server threads.
matplotlib is imported when a figure is drawn, not when :mod:`studies` loads.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import Any

import numpy as np

from engine.observers import Sector

from .footprint import Footprint, MapName

COLORBAR_LABELS: dict[str, str] = {
    "synchronized": "SPL [dB]",
    "unsynchronized": "unsynchronized SPL [dB]",
    "difference": "synchronized - unsynchronized [dB]",
}


def footprint_png(
    fp: Footprint,
    which: MapName = "synchronized",
    title: str = "",
    highlight: Sector | None = None,
    outline_sectors: bool | None = None,
    levels_db: Sequence[float] = (60, 65, 70, 75),
) -> bytes:
    """PNG bytes of one map of a footprint.

    Parameters
    ----------
    fp : the footprint.
    which : ``synchronized`` (default), ``unsynchronized`` or ``difference``
        (synchronised minus unsynchronised, on a diverging colour map centred on 0 dB).
    title : figure title.
    highlight : sector drawn in red (default: the footprint's target sector, if any).
    outline_sectors : draw the tabulated sectors dotted in white (default: only when the
        footprint has no target sector).
    levels_db : contour lines of the SPL maps [dB] (those inside the map's range are drawn).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    x_m, y_m = fp.x_m, fp.y_m
    spl = fp.map_db(which)
    fig = Figure(figsize=(6.4, 5.4), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if which == "difference":
        lim = max(1.0, float(np.nanmax(np.abs(spl))))
        mesh = ax.pcolormesh(x_m, y_m, spl, shading="auto", cmap="RdBu_r", vmin=-lim, vmax=lim)
    else:
        top = float(np.nanmax(spl))
        mesh = ax.pcolormesh(
            x_m,
            y_m,
            spl,
            shading="auto",
            cmap="viridis",
            vmin=max(float(np.nanmin(spl)), top - 30.0),
            vmax=top,
        )
        lv = [lvl for lvl in levels_db if np.nanmin(spl) < lvl < np.nanmax(spl)]
        if lv:
            cs = ax.contour(x_m, y_m, spl, levels=lv, colors="k", linewidths=0.8)
            ax.clabel(cs, fmt="%g", fontsize=7)
    fig.colorbar(mesh, ax=ax).set_label(COLORBAR_LABELS[which])
    extent = max(float(np.abs(x_m).max()), float(np.abs(y_m).max())) * 1.5
    target = highlight if highlight is not None else fp.target
    if outline_sectors is None:
        outline_sectors = target is None
    if outline_sectors:
        for levels in fp.sectors:
            _draw_sector(ax, levels.sector, extent, "w")
    if target is not None:
        _draw_sector(ax, target, extent, "r")
    scale = 0.03 * float(x_m.max() - x_m.min())
    radius = max(float(fp.meta.get("rotor_radius_m") or 0.0), scale)
    for hub in fp.meta.get("hubs_m") or []:
        ax.add_patch(Circle((hub[0], hub[1]), radius, fill=False, color="w", lw=1.0))
    ax.set_xlim(float(x_m.min()), float(x_m.max()))
    ax.set_ylim(float(y_m.min()), float(y_m.max()))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (forward)")
    ax.set_ylabel("y [m] (port)")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _draw_sector(ax: Any, sector: Sector, extent: float, color: str) -> None:
    r_out = min(sector.r_max_m, extent)
    r_in = sector.r_min_m
    phi = sector.az_min_rad + np.linspace(0.0, sector.width_rad, 60)
    xs = np.concatenate([r_in * np.cos(phi), r_out * np.cos(phi[::-1]), [r_in * np.cos(phi[0])]])
    ys = np.concatenate([r_in * np.sin(phi), r_out * np.sin(phi[::-1]), [r_in * np.sin(phi[0])]])
    ax.plot(xs, ys, color=color, ls=":", lw=1.2)
