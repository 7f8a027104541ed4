"""A blade station's geometric pitch must lie within -90 .. 90 deg (docs/aero.md, "Input
ranges"; past 90 deg the section faces backwards): ``Blade`` refuses it naming the value and
the range."""

from __future__ import annotations

import numpy as np
import pytest

from engine.geometry import Blade, GeometryError

X = np.array([0.2, 0.6, 1.0])


def _blade(twist_deg):
    return Blade(
        radius_m=0.2,
        root_cutout_m=0.02,
        r_over_R=X,
        chord_over_R=np.full(3, 0.1),
        twist_rad=np.radians(twist_deg),
    )


def test_blade_refuses_twist_past_90_deg():
    with pytest.raises(
        GeometryError, match=r"twist_deg 1e\+06 is outside the physical range \[-90, 90\]"
    ):
        _blade(np.full(3, 1e6))
    _blade([40.0, 10.0, -5.0])  # inside: accepted
