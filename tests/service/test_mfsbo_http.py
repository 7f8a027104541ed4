"""An mfsbo optimisation over HTTP on a real ``rotorphase serve``: the request's optimizer
``{"method": "mfsbo", "full_budget": 2}`` and ``simulation`` settings (2 revolutions at
12-deg steps, no trim iteration, 25 m grid, 6 harmonics) run end to end and the result
reports the full model's ``verified_*`` figures, the number of full evaluations and the
fidelity."""

from __future__ import annotations

import httpx
import pytest
from service_support import MINIMAL, free_port, make_settings, poll_job, start_serve, stop

LEVEL = dict(
    MINIMAL,
    flight={"mode": "level"},
    target={"named": "port"},
    observers={"plane": {"spacing_m": 25}},
    optimizer={"method": "mfsbo", "full_budget": 2, "batch_size": 2, "seed": 0},
    simulation={"revolutions": 2, "time_step_deg": 12, "trim_iterations": 0},
    n_harmonics=6,
    model="fast",
)


@pytest.mark.slow
def test_mfsbo_job_over_http(tmp_path):
    settings = make_settings(tmp_path, lease_s=60.0, heartbeat_s=1.0, kind_modules="")
    port = free_port()
    proc = start_serve(settings, port, "--workers", "1", log=tmp_path / "serve.log")
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30.0)
    try:
        bad = client.post(
            "/v1/optimizations",
            json=dict(LEVEL, optimizer={"method": "mfsbo", "phase_jitter_deg": 2}),
        )
        assert bad.status_code == 422 and "mfsbo" in str(bad.json())
        r = client.post("/v1/optimizations", json=LEVEL)
        assert r.status_code == 202, r.text
        job, _ = poll_job(client, r.json()["id"], timeout_s=600)
        assert job["status"] == "succeeded", job["error"]
        res = client.get(f"/v1/jobs/{job['id']}/result").json()["result"]
        for k in (
            "verified_unsynchronized_mean_db",
            "verified_optimized_mean_db",
            "verified_reduction_db",
            "reduction_db",
        ):
            assert isinstance(res[k], float), k
        assert res["full_evaluations"] == 2 and res["fidelity"] == "full_interaction"
        assert res["verified_model"] == "full_interaction" and res["model"] == "fast"
        assert res["simulation"] == {"revolutions": 2, "time_step_deg": 12.0, "trim_iterations": 0}
        assert job["result"]["full_evaluations"] == 2  # in the job summary too
    finally:
        client.close()
        stop(proc)
