"""No request may cost without limit: admission limits on the cost drivers' products, the
estimated cost on the job, the ETA from the measured rate, the queue-depth limit, schedule
frequency, sweep listing and cancellation (over loopback HTTP against ``serve``)."""

from __future__ import annotations

import copy
import time

import httpx
import pytest
from service_support import (
    MINIMAL,
    enqueue,
    events,
    make_settings,
    serve_api,
    serving,
)

from service import crud, queue
from service.db import get_engine, session_scope
from service.models import Job


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("limits")
    with serve_api(
        tmp, "--workers", "0", "--no-scheduler", max_queue_depth=40, max_spectra_cost=4e6
    ) as client:
        yield client


def _body(**changes) -> dict:
    b = copy.deepcopy(MINIMAL)
    for path, value in changes.items():
        d = b
        *head, last = path.split(".")
        for k in head:
            d = d.setdefault(k, {})
        d[last] = value
    return b


def _msg(r) -> str:
    return " ".join(e["msg"] for e in r.json()["errors"])


def test_spectra_cost_over_the_limit_is_refused_naming_it(api):
    """rotors x observers x harmonics past max_spectra_cost (4e6 here) is refused although each
    factor is within its own limit; the default refuses the probe's 16 x 38809 x 50 case."""
    from service.settings import Settings

    r = api.post("/v1/optimizations", json=_body(n_harmonics=50))  # 4 x 10201 x 50
    assert r.status_code == 202, r.text
    r = api.post(
        "/v1/optimizations", json=_body(**{"n_harmonics": 50, "observers.plane.spacing_m": 0.6})
    )
    assert r.status_code == 422
    m = _msg(r)
    assert "rotors x observers x harmonics (4 x 27889 x 50 = 5577800)" in m, m
    assert "max_spectra_cost=4e+06" in m and "ROTORPHASE_MAX_SPECTRA_COST" in m
    assert Settings().max_spectra_cost < 16 * 38809 * 50


def test_budget_times_batch_over_the_limit_is_refused_naming_it(api):
    r = api.post(
        "/v1/optimizations", json=_body(**{"optimizer.budget": 5000, "optimizer.batch_size": 1024})
    )
    assert r.status_code == 422
    m = _msg(r)
    assert "budget x batch_size (5000 x 1024 = 5120000)" in m
    assert "max_optimizer_cost" in m and "ROTORPHASE_MAX_OPTIMIZER_COST" in m


def test_estimated_cost_is_stored_and_shown(api):
    r = api.post("/v1/optimizations", json=MINIMAL)
    assert r.status_code == 202
    j = api.get(f"/v1/jobs/{r.json()['id']}").json()
    assert j["estimated_cost_s"] > 0
    r2 = api.post("/v1/optimizations", json=_body(**{"optimizer.budget": 400}))
    j2 = api.get(f"/v1/jobs/{r2.json()['id']}").json()
    assert j2["estimated_cost_s"] > j["estimated_cost_s"]  # more evaluations, more time


def test_verification_simulation_over_the_limit_is_refused_naming_it(api):
    jid = api.post("/v1/optimizations", json=MINIMAL).json()["id"]
    r = api.post(
        f"/v1/jobs/{jid}/verification",
        json={"simulation": {"revolutions": 24, "time_step_deg": 1}},
    )
    assert r.status_code == 422, r.text
    assert r.json()["errors"][0]["loc"] == ["body", "simulation"]
    assert "(24 x 360 / 1 x 4 = 34560)" in _msg(r) and "max_simulation_cost" in _msg(r)


@pytest.mark.parametrize("cron", ["*/10 * * * * *", "*/5 * * * *", "* * * * * 30", "0,30 3 * * *"])
def test_schedules_firing_more_often_than_the_setting_are_refused(api, cron):
    from service.api.examples import SWEEP_BODY

    r = api.post("/v1/schedules", json={"cron": cron, "sweep": SWEEP_BODY})
    assert r.status_code == 422, r.text
    assert "schedule_min_interval_s=3600" in _msg(r)
    r = api.post("/v1/schedules", json={"cron": "0 * * * *", "sweep": SWEEP_BODY})
    assert r.status_code == 201
    r = api.patch(f"/v1/schedules/{r.json()['id']}", json={"cron": cron})
    assert r.status_code == 422


def test_sweeps_are_listed_with_filters_and_cancelled_with_every_child(api):
    body = {
        "name": "to-cancel",
        "vehicles": [{"preset": "quadrotor"}],
        "flights": [{"mode": "hover"}],
        "targets": [{"named": "hover_000"}, {"named": "hover_040"}, {"named": "hover_080"}],
        "optimizer": {"budget": 10},
    }
    a = api.post("/v1/sweeps", json=body).json()
    b = api.post("/v1/sweeps", json=dict(body, name="kept")).json()
    lst = api.get("/v1/sweeps").json()["items"]
    assert [s["id"] for s in lst][:2] == [b["id"], a["id"]]
    assert api.get("/v1/sweeps", params={"name": "kept"}).json()["items"][0]["id"] == b["id"]
    r = api.post(f"/v1/sweeps/{a['id']}/cancel")
    assert r.status_code == 200
    assert r.json()["status"] == "cancelled" and r.json()["counts"] == {"cancelled": 3}
    jobs = api.get("/v1/jobs", params={"sweep_id": a["id"]}).json()["items"]
    assert {j["status"] for j in jobs} == {"cancelled"} and len(jobs) == 3
    assert api.get(f"/v1/sweeps/{b['id']}").json()["counts"] == {"queued": 3}
    c = api.get("/v1/sweeps", params={"status": "cancelled"}).json()["items"]
    assert [s["id"] for s in c] == [a["id"]]
    page = api.get("/v1/sweeps", params={"limit": 1}).json()
    assert len(page["items"]) == 1 and page["next_cursor"] == b["id"]
    assert api.post("/v1/sweeps/999999/cancel").status_code == 404


def test_queue_depth_limit_answers_429_with_retry_after(tmp_path):
    settings = make_settings(tmp_path, max_queue_depth=3)
    with serving(settings, "--workers", "0", "--no-scheduler") as base:
        codes = [httpx.post(f"{base}/v1/optimizations", json=MINIMAL).status_code for _ in range(3)]
        assert codes == [202] * 3
        r = httpx.post(f"{base}/v1/optimizations", json=MINIMAL)
        assert r.status_code == 429 and int(r.headers["retry-after"]) >= 1
        assert "max_queue_depth=3" in r.json()["detail"]
        n = len(httpx.get(f"{base}/v1/jobs").json()["items"])
        assert n == 3  # nothing was half-created


def test_eta_comes_from_the_measured_rate_not_a_straight_line(tmp_path):
    """A job that was slow to start and then moves fast: the ETA is (1 - fraction) / rate,
    the rate measured between the progress reports (the mean of the last two intervals'
    rates), not elapsed x (1 - fraction) / fraction."""
    settings = make_settings(tmp_path)
    (jid,) = enqueue(settings, "test.echo", {})
    eng = get_engine(settings)
    c = queue.claim(eng, "w", 30.0)
    time.sleep(1.0)
    queue.report_progress(eng, jid, c.token, 0.1, "slow start")
    time.sleep(0.1)
    queue.report_progress(eng, jid, c.token, 0.5, "fast now")
    t0, t1, t2 = [e.at for e in events(settings, jid) if e.status == "running"]
    with session_scope(settings) as s:
        j = s.get(Job, jid)
        eta = crud.job_out(j).progress.eta_s
        straight = (time.time() - j.started_at) * 0.5 / 0.5
    rate = 0.5 * (0.1 / (t1 - t0)) + 0.5 * (0.4 / (t2 - t1))
    assert eta == pytest.approx(0.5 / rate, rel=1e-6)
    assert eta != pytest.approx(straight, rel=0.05)
