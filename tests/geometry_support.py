"""A small valid blade for the geometry tests, which vary one of its arguments at a time."""

import numpy as np

from engine.geometry import Blade


def small_blade(**changes) -> Blade:
    """A three-station blade (R = 1 m, root cut-out 0.2 m, chord 0.1..0.06 R, twist 12..4 deg)
    with ``changes`` applied to its constructor's arguments."""
    args = dict(
        radius_m=1.0,
        root_cutout_m=0.2,
        r_over_R=[0.2, 0.6, 1.0],
        chord_over_R=[0.1, 0.08, 0.06],
        twist_rad=np.radians([12.0, 8.0, 4.0]),
    )
    args.update(changes)
    return Blade(**args)
