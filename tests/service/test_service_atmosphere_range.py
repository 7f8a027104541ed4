"""The atmosphere's documented range (docs/aero.md, "Input ranges"): ambient temperature
T = T0 - L h + dT (ISA troposphere, eq. of engine.atmosphere.isa) within 183 .. 333 K, the
coldest and hottest air temperatures recorded at the surface (-89.2 C, +56.7 C) rounded
outward. ISA -60 K at 11 km (T = 156.65 K) was accepted; it is refused at submit with a 422
at ``body.flight`` naming the value and the range, and by the engine itself."""

from __future__ import annotations

from service_support import MINIMAL, make_settings
from starlette.testclient import TestClient

from service.api.main import create_app


def test_isa_minus_60_k_at_11_km_is_a_422_naming_the_flight(tmp_path):
    app = create_app(make_settings(tmp_path))
    body = dict(MINIMAL, flight={"mode": "hover", "altitude_m": 11000, "isa_offset_k": -60})
    with TestClient(app) as c:
        r = c.post("/v1/optimizations", json=body)
    assert r.status_code == 422, r.text
    (e,) = r.json()["errors"]
    assert e["loc"][:2] == ["body", "flight"]
    assert "temperature_k 156.65" in e["msg"] and "[183, 333]" in e["msg"]
