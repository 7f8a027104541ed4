"""``rotorphase presets``: list the built-in vehicles."""

from __future__ import annotations

import numpy as np

from engine.presets import PRESETS


def register(sub) -> None:
    p = sub.add_parser("presets", help="list the preset vehicles (paper Tables 1 and 2)")
    p.set_defaults(handler=run)


def run(args) -> int:
    print(
        f"{'name':<10} {'rotors':>6} {'mass_kg':>8} {'R_m':>5} {'B':>2} {'omega_rad_s':>11} "
        f"{'hub_circle_m':>12}"
    )
    for name, make in PRESETS.items():
        v = make()
        r0 = v.rotors[0]
        print(
            f"{name:<10} {v.n_rotors:>6} {v.mass_kg:>8.0f} {r0.radius_m:>5.2f} "
            f"{r0.n_blades:>2} {r0.omega_rad_s:>11.1f} "
            f"{np.hypot(*r0.hub_m[:2]):>12.4f}"
        )
    return 0
