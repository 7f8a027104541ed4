"""The atmosphere's documented range (docs/aero.md, "Input ranges"): the ISA troposphere's
ambient temperature T = T0 - L h + dT (engine.atmosphere.isa) must lie within 183 .. 333 K,
the coldest and hottest air temperatures recorded at the surface, rounded outward."""

from __future__ import annotations

import pytest

from engine.atmosphere import isa
from engine.limits import RangeError


def test_isa_minus_60_k_at_11_km_is_refused_by_the_engine():
    """216.65 K - 60 K = 156.65 K: below the range."""
    with pytest.raises(
        RangeError, match=r"temperature_k 156\.65 is outside the physical range \[183, 333\]"
    ):
        isa(11000.0, -60.0)
    assert isa(11000.0, -30.0).temperature_k == pytest.approx(186.65)  # inside: accepted
    with pytest.raises(RangeError, match="temperature_k"):
        isa(-500.0, 60.0)  # 291.4 K + 60 K
