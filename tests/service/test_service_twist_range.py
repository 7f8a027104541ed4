"""A blade's twist outside its documented range (docs/aero.md, "Input ranges": every station's
geometric pitch within -90 .. 90 deg; past 90 deg the section faces backwards) is refused at
submit: ``twist_deg`` 1e6 on every station was accepted and gave the untwisted vehicle's
result (the hover analytic model does not use the twist)."""

from __future__ import annotations

from service_support import MINIMAL, make_settings
from starlette.testclient import TestClient

from service.api.main import create_app


def test_twist_1e6_deg_is_a_422_naming_the_vehicle(tmp_path):
    with TestClient(create_app(make_settings(tmp_path))) as c:
        v = c.get("/v1/presets/quadrotor").json()
        for rotor in v["rotors"]:
            rotor["blade"]["twist_deg"] = [1e6] * len(rotor["blade"]["twist_deg"])
        r = c.post("/v1/optimizations", json=dict(MINIMAL, vehicle=v))
    assert r.status_code == 422, r.text
    e = r.json()["errors"][0]
    assert e["loc"][:2] == ["body", "vehicle"]
    assert "twist_deg 1e+06" in e["msg"] and "[-90, 90]" in e["msg"]
