"""The footprint document is one: ``rotorphase footprint --json`` and a job's
``GET /v1/jobs/{id}/footprint.json`` for the same case (quadrotor hover, analytic model, 5 m
grid, the job's optimised phases) have the same keys and values within 0.01 dB, against a real
``rotorphase serve`` on loopback. The API's document is tonal only (it has no broadband option
yet), so the CLI is asked for the tonal-only document with ``--no-broadband``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from service_support import run_job, run_python, serve_client

REQUEST = {
    "vehicle": {"preset": "quadrotor"},
    "flight": {"mode": "hover"},
    "observers": {"plane": {"spacing_m": 5}},
    "target": {"sector": {"az_min_deg": -20, "az_max_deg": 20}},
    "optimizer": {"method": "sbo", "budget": 12, "seed": 0},
    "model": "analytic",
}


@pytest.mark.slow
def test_cli_and_api_serve_the_same_footprint_document(tmp_path):
    with serve_client(tmp_path) as (settings, client):
        job, _ = run_job(client, "/v1/optimizations", REQUEST)
        api = client.get(f"/v1/jobs/{job['id']}/footprint.json")
        assert api.status_code == 200 and api.headers["content-type"] == "application/json"
        api = api.json()
        phases = client.get(f"/v1/jobs/{job['id']}/result").json()["result"]["phases_deg"]
    out = tmp_path / "cli.json"
    line = (
        "footprint --preset quadrotor --flight hover --model analytic --grid-spacing 5"
        " --no-broadband"
    )
    args = [*line.split(), "--phases", ",".join(repr(p) for p in phases), "--json", str(out)]
    cli = run_python(settings, "-m", "cli", *args)
    assert cli.returncode == 0, cli.stderr
    doc = json.loads(out.read_text())
    keys = {"x_m", "y_m", "z_m", "spl_db", "unsynchronized_spl_db", "sectors", "meta"}
    assert set(doc) == set(api) == keys
    assert set(doc["meta"]) == set(api["meta"])
    assert doc["x_m"] == api["x_m"] and doc["y_m"] == api["y_m"] and doc["z_m"] == api["z_m"]
    for key in ("spl_db", "unsynchronized_spl_db"):
        a, b = np.array(doc[key]), np.array(api[key])
        assert a.shape == b.shape == (21, 21)
        assert np.max(np.abs(a - b)) <= 0.01
    assert len(doc["sectors"]) == len(api["sectors"]) == 9
    for c, s in zip(doc["sectors"], api["sectors"], strict=True):
        assert set(c) == set(s)
        assert c["label"] == s["label"] and c["n_observers"] == s["n_observers"]
        for k, v in c.items():
            if k.endswith("_db"):
                assert abs(v - s[k]) <= 0.01, k
    # the same field, named alike; only the API's footprint has a target sector
    assert doc["meta"]["field_hash"] == api["meta"]["field_hash"]
    assert doc["meta"]["phases_deg"] == pytest.approx(api["meta"]["phases_deg"], abs=1e-9)
    assert doc["meta"]["target_sector"] is None
    assert api["meta"]["target_sector"]["az_min_deg"] == pytest.approx(-20.0)
