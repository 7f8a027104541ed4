"""PNG figures: ground-footprint contour maps in the style of the paper's Figures 9 and 11."""

from __future__ import annotations

import numpy as np


def footprint_png(
    path,
    x_m,
    y_m,
    spl_db,
    hubs_m=(),
    rotor_radius_m: float = 0.0,
    sectors=(),
    highlight=None,
    title: str = "",
    levels_db=(60, 65, 70, 75),
    colorbar_label: str = "SPL [dB]",
) -> None:
    """Write a contour map of a ground field.

    Parameters
    ----------
    path : output file (PNG).
    x_m, y_m : (nx,), (ny,) grid axes [m]; spl_db : (ny, nx) values [dB].
    hubs_m : (n, 3) rotor hubs, drawn as white circles (not to scale, as in the paper).
    sectors : engine.observers.Sector outlines drawn dotted; ``highlight`` is drawn red.
    levels_db : contour lines.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_m, y_m, spl = np.asarray(x_m), np.asarray(y_m), np.asarray(spl_db)
    fig, ax = plt.subplots(figsize=(6.4, 5.4), dpi=110)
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
    cbar = fig.colorbar(mesh, ax=ax)
    cbar.set_label(colorbar_label)
    lv = [lvl for lvl in levels_db if np.nanmin(spl) < lvl < np.nanmax(spl)]
    if lv:
        cs = ax.contour(x_m, y_m, spl, levels=lv, colors="k", linewidths=0.8)
        ax.clabel(cs, fmt="%g", fontsize=7)
    extent = max(np.abs(x_m).max(), np.abs(y_m).max()) * 1.5
    for sector in sectors:
        _draw_sector(ax, sector, extent, "w", ":")
    if highlight is not None:
        _draw_sector(ax, highlight, extent, "r", ":")
    scale = 0.03 * (x_m.max() - x_m.min())
    for hub in np.atleast_2d(np.asarray(hubs_m)) if len(hubs_m) else []:
        ax.add_patch(
            plt.Circle((hub[0], hub[1]), max(rotor_radius_m, scale), fill=False, color="w", lw=1.0)
        )
    ax.set_xlim(x_m.min(), x_m.max())
    ax.set_ylim(y_m.min(), y_m.max())
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (forward)")
    ax.set_ylabel("y [m] (port)")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _draw_sector(ax, sector, extent, color, style):
    r_out = min(sector.r_max_m, extent)
    r_in = sector.r_min_m
    phi = sector.az_min_rad + np.linspace(0.0, sector.width_rad, 60)
    xs = np.concatenate([r_in * np.cos(phi), r_out * np.cos(phi[::-1]), [r_in * np.cos(phi[0])]])
    ys = np.concatenate([r_in * np.sin(phi), r_out * np.sin(phi[::-1]), [r_in * np.sin(phi[0])]])
    ax.plot(xs, ys, color=color, ls=style, lw=1.2)
