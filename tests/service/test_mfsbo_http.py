"""An mfsbo optimisation over HTTP on a real ``rotorphase serve``: the request's optimizer
``{"method": "mfsbo", "full_budget": 2}`` and ``simulation`` settings (2 revolutions at
12-deg steps, no trim iteration, 25 m grid, 6 harmonics) run end to end and the result
reports the full model's ``verified_*`` figures, the number of full evaluations and the
fidelity."""

from __future__ import annotations

import pytest
from service_support import MINIMAL, run_job, serve_client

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
    with serve_client(tmp_path, lease_s=60.0) as (_, client):
        bad = client.post(
            "/v1/optimizations",
            json=dict(LEVEL, optimizer={"method": "mfsbo", "phase_jitter_deg": 2}),
        )
        assert bad.status_code == 422 and "mfsbo" in str(bad.json())
        job, _ = run_job(client, "/v1/optimizations", LEVEL, timeout_s=600)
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
