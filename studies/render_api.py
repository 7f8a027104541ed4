"""PNG rendering of a job's footprint (matplotlib's object API, safe in server threads)."""

from __future__ import annotations

import io

import numpy as np


def footprint_png(fp: dict, z_db: np.ndarray, field: str, title: str = "") -> bytes:
    """Filled contour map of ``z_db[iy, ix]`` over the footprint's ``x_m``/``y_m`` axes.

    Parameters
    ----------
    fp : footprint artifact (``x_m``, ``y_m`` axes [m], ``sector`` with ``az_min_deg``,
        ``az_max_deg``, ``r_max_m``).
    z_db : SPL [dB re 20 uPa] (or an SPL difference [dB]) on the grid.
    field : ``optimized``, ``unsynchronized`` or ``difference`` (label and colour map).
    """
    from matplotlib.figure import Figure

    x, y = np.asarray(fp["x_m"]), np.asarray(fp["y_m"])
    z = np.asarray(z_db, dtype=float)
    fig = Figure(figsize=(6.4, 5.2), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    if field == "difference":
        lim = max(1.0, float(np.nanmax(np.abs(z))))
        levels = np.linspace(-lim, lim, 21)
        cs = ax.contourf(x, y, z, levels=levels, cmap="RdBu_r")
        label = "optimised - unsynchronised [dB]"
    else:
        cs = ax.contourf(x, y, z, levels=20, cmap="viridis")
        label = f"{field} tonal OASPL [dB re 20 uPa]"
    fig.colorbar(cs, ax=ax, label=label)
    sec = fp.get("sector") or {}
    if "az_min_deg" in sec:
        r = sec.get("r_max_m") or float(np.hypot(np.abs(x).max(), np.abs(y).max()))
        for az in (sec["az_min_deg"], sec["az_max_deg"]):
            a = np.radians(az)
            ax.plot([0, r * np.cos(a)], [0, r * np.sin(a)], color="white", lw=1.2, ls="--")
        width = (sec["az_max_deg"] - sec["az_min_deg"]) % 360
        arc = np.radians(sec["az_min_deg"] + np.linspace(0, width, 60))
        if sec.get("r_max_m"):
            ax.plot(r * np.cos(arc), r * np.sin(arc), color="white", lw=1.2, ls="--")
    ax.set_xlim(x.min(), x.max())
    ax.set_ylim(y.min(), y.max())
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (forward)")
    ax.set_ylabel("y [m] (port)")
    ax.set_title(title or "footprint")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
