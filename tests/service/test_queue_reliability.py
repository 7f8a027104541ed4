"""Queue and worker reliability with real processes, on a real SQLite file and on a real
PostgreSQL database (``database_url`` is parametrised over both, tests/service/conftest.py)."""

from __future__ import annotations

import json
import signal
import sqlite3
import time
from collections import Counter

import httpx
import pytest
from service_support import (
    enqueue,
    events,
    free_port,
    job,
    job_row,
    jobs,
    make_settings,
    spawn,
    start_serve,
    stop,
    url_id,
    wait_for,
)


@pytest.fixture
def settings(tmp_path, database_url):
    return make_settings(tmp_path, database_url=database_url)


def test_sigkill_worker_mid_job_is_finished_once_by_another(settings, tmp_path):
    """1. SIGKILL a worker mid-job: after the lease expires another worker finishes it; the job
    succeeds once with attempts = 2 and no other job changes state."""
    (done,) = enqueue(settings, "test.echo", {"x": 1})
    (cancelled,) = enqueue(settings, "test.echo", {"x": 2})
    a = spawn(settings, "worker", log=tmp_path / "a.log")
    try:
        wait_for(lambda: job(settings, done).status == "succeeded", 20, what="first job")
        from service import queue
        from service.db import session_scope
        from service.models import Job

        with session_scope(settings, write=True) as s:
            queue.request_cancel(s, s.get(Job, cancelled))
        (target,) = enqueue(settings, "test.sleep", {"duration_s": 1.5, "steps": 30})
        (later,) = enqueue(settings, "test.raise", {"message": "should stay queued"})
        wait_for(lambda: job(settings, target).progress > 0.1, 20, what="job progress")
        before = {i: job_row(settings, i) for i in (done, cancelled)}
        a.kill()  # SIGKILL: no chance to release the lease
        a.wait()
        killed_at = time.monotonic()
        # the orphaned child died with its parent (PDEATHSIG): progress stops moving
        p0 = job(settings, target).progress
        time.sleep(0.5)
        assert job(settings, target).progress == p0
        assert job(settings, target).status == "running"
        assert job(settings, later).status == "queued"
        b = spawn(settings, "worker", log=tmp_path / "b.log")
        try:
            wait_for(
                lambda: job(settings, target).status not in ("running", "queued"),
                30,
                what="job done by worker b",
            )
            assert time.monotonic() - killed_at >= settings.lease_s - 0.1
            j = job(settings, target)
            assert j.status == "succeeded" and j.attempts == 2
            assert j.result["slept_s"] == 1.5
            statuses = [e.status for e in events(settings, target)]
            assert statuses.count("succeeded") == 1
            assert statuses.count("queued") == 2  # enqueued, then requeued after the expiry
            for i, row in before.items():
                assert job_row(settings, i) == row
        finally:
            assert stop(b) == 0
    finally:
        stop(a, signal.SIGKILL)


def test_four_workers_run_200_jobs_exactly_once(tmp_path, database_url):
    """2. Four worker processes and 200 queued short jobs: every job executes exactly once
    (executions counted in a side table written by the jobs).

    No worker fails here, so no lease may expire: the lease is 6 s (24 heartbeats of 0.25 s)
    instead of the 1.5 s of the expiry tests, which a heartbeat starved of CPU on a loaded
    2-core machine could overrun. An overrun lease is re-claimed by design (at-least-once;
    test 1 covers it), so it is not what this test is about."""
    settings = make_settings(tmp_path, database_url=database_url, lease_s=6.0)
    side = tmp_path / "side.db"
    ids = []
    for k in range(200):
        ids += enqueue(settings, "test.count", {"side_db": str(side), "key": k})
    workers = [spawn(settings, "worker", log=tmp_path / f"w{i}.log") for i in range(4)]
    try:

        def finished():
            return all(j.status == "succeeded" for j in jobs(settings, ids))

        wait_for(finished, 120, 0.2, what="200 jobs done")
    finally:
        codes = [stop(w) for w in workers]
    assert codes == [0, 0, 0, 0]
    with sqlite3.connect(side) as c:
        keys = [int(r[0]) for r in c.execute("SELECT job_key FROM executions")]
        pids = {r[0] for r in c.execute("SELECT pid FROM executions")}
    counts = Counter(keys)
    assert sorted(counts) == list(range(200))
    assert set(counts.values()) == {1}
    assert all(j.attempts == 1 for j in jobs(settings, ids))
    assert len(pids) == 200  # one child process per job


def test_cancel_running_job_within_5_s_then_next_job_runs(tmp_path, database_url):
    """3. Cancelling a running job (over HTTP) ends it cancelled within 5 s, and the worker
    takes the next job."""
    settings = make_settings(tmp_path, database_url=database_url)
    port = free_port()
    (long_job,) = enqueue(settings, "test.sleep", {"duration_s": 60, "steps": 600})
    (nxt,) = enqueue(settings, "test.echo", {"after": "cancel"})
    lj, nx = url_id(settings, long_job), url_id(settings, nxt)
    proc = start_serve(settings, port, "--workers", "1", log=tmp_path / "serve.log")
    base = f"http://127.0.0.1:{port}"
    try:
        wait_for(
            lambda: httpx.get(f"{base}/v1/jobs/{lj}").json()["progress"]["fraction"] > 0,
            20,
            what="running with progress",
        )
        t0 = time.monotonic()
        r = httpx.post(f"{base}/v1/jobs/{lj}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelling"
        wait_for(
            lambda: httpx.get(f"{base}/v1/jobs/{lj}").json()["status"] == "cancelled",
            5,
            what="cancelled",
        )
        assert time.monotonic() - t0 < 5.0
        wait_for(
            lambda: httpx.get(f"{base}/v1/jobs/{nx}").json()["status"] == "succeeded",
            10,
            what="next job",
        )
        assert job(settings, long_job).progress < 0.5
        # the event stream replays the job's life and ends after the terminal event
        with httpx.stream("GET", f"{base}/v1/jobs/{lj}/events", timeout=10) as s:
            evs = [json.loads(line[6:]) for line in s.iter_lines() if line.startswith("data: ")]
        assert [e["status"] for e in evs][:2] == ["queued", "running"]
        assert any(e["status"] == "running" and e["progress"] > 0 for e in evs)
        assert [e["status"] for e in evs][-2:] == ["cancelling", "cancelled"]
    finally:
        assert stop(proc) == 0


def test_raising_job_fails_with_message_and_crashing_job_after_max_attempts(settings, tmp_path):
    """4. A job that raises ends failed with its message; a job that always crashes its child
    process fails after max_attempts, and the worker survives both."""
    (raising,) = enqueue(settings, "test.raise", {"message": "bad blade table"})
    (crashing,) = enqueue(settings, "test.crash", {}, max_attempts=3)
    (after,) = enqueue(settings, "test.echo", {"x": "still alive"})
    w = spawn(settings, "worker", log=tmp_path / "w.log")
    try:
        wait_for(lambda: job(settings, after).status == "succeeded", 30, what="last job")
        r = job(settings, raising)
        assert r.status == "failed" and r.error == "ValueError: bad blade table"
        assert r.attempts == 1
        c = job(settings, crashing)
        assert c.status == "failed" and c.attempts == 3
        assert "killed by signal 9" in c.error and "3 attempts" in c.error
        assert [e.status for e in events(settings, crashing)].count("queued") == 3
        assert w.poll() is None
    finally:
        assert stop(w) == 0


def test_restart_api_with_jobs_queued_and_running_loses_nothing(tmp_path, database_url):
    """5. Restart the service (SIGTERM, then SIGKILL) while jobs are queued and running:
    nothing is lost and every job finishes exactly once."""
    settings = make_settings(tmp_path, database_url=database_url, grace_s=5.0)
    port = free_port()
    ids = enqueue(settings, "test.sleep", {"duration_s": 0.3, "steps": 3}, n=6)
    urls = [url_id(settings, i) for i in ids]
    base = f"http://127.0.0.1:{port}"
    proc = start_serve(settings, port, "--workers", "1", log=tmp_path / "s1.log")
    try:
        # the first job has been claimed (a 0.3 s job may be done by the time a poll sees it);
        # 60 s: serve's start-up imports alone take over 10 s on a loaded 2-core machine
        wait_for(
            lambda: (
                httpx.get(f"{base}/v1/jobs/{urls[0]}").json()["status"] in ("running", "succeeded")
            ),
            60,
            what="first claimed",
        )
        assert stop(proc) == 0  # graceful: the running job finishes within the grace period
        states = Counter(j.status for j in jobs(settings, ids))
        assert states["running"] == 0 and states["queued"] >= 1
        proc = start_serve(settings, port, "--workers", "1", log=tmp_path / "s2.log")
        wait_for(
            lambda: any(j.status == "running" for j in jobs(settings, ids)),
            60,
            what="running again",
        )
        proc.kill()  # crash: the embedded worker notices and stops gracefully
        proc.wait()
        time.sleep(0.5)
        proc = start_serve(settings, port, "--workers", "1", log=tmp_path / "s3.log")
        wait_for(
            lambda: all(
                httpx.get(f"{base}/v1/jobs/{u}").json()["status"] == "succeeded" for u in urls
            ),
            60,
            0.2,
            what="all done",
        )
    finally:
        stop(proc)
    for i in ids:
        assert [e.status for e in events(settings, i)].count("succeeded") == 1


def test_sigterm_releases_a_job_that_outlasts_the_grace_period(tmp_path, database_url):
    """SIGTERM: a job longer than the grace period is stopped and released (queued again, the
    abandoned claim not counted); a job that fits in it finishes."""
    settings = make_settings(tmp_path, database_url=database_url, grace_s=0.8)
    (long_job,) = enqueue(settings, "test.sleep", {"duration_s": 30, "steps": 300})
    w = spawn(settings, "worker", log=tmp_path / "w.log")
    try:
        wait_for(lambda: job(settings, long_job).progress > 0, 20, what="running")
        t0 = time.monotonic()
        assert stop(w) == 0
        assert time.monotonic() - t0 < settings.grace_s + 5
        j = job(settings, long_job)
        assert j.status == "queued" and j.attempts == 0 and j.lease_token is None
        assert [e.status for e in events(settings, long_job)][-1] == "queued"
    finally:
        stop(w, signal.SIGKILL)
    (short,) = enqueue(settings, "test.sleep", {"duration_s": 0.3, "steps": 3})
    settings2 = make_settings(tmp_path, database_url=database_url, grace_s=10.0)
    from service.db import session_scope
    from service.models import Job

    with session_scope(settings2, write=True) as s:  # run the short job first
        s.get(Job, long_job).status = "cancelled"
    w = spawn(settings2, "worker", log=tmp_path / "w2.log")
    try:
        wait_for(lambda: job(settings2, short).status == "running", 20, what="short running")
        assert stop(w) == 0
        assert job(settings2, short).status == "succeeded"
    finally:
        stop(w, signal.SIGKILL)


def test_concurrency_runs_jobs_in_parallel_child_processes(settings, tmp_path):
    """``worker --concurrency 3`` runs three jobs at once, each in its own child process."""
    ids = enqueue(settings, "test.sleep", {"duration_s": 1.0, "steps": 5}, n=3)
    w = spawn(settings, "worker", "--concurrency", "3", log=tmp_path / "w.log")
    try:
        wait_for(
            lambda: all(j.status == "succeeded" for j in jobs(settings, ids)), 30, what="three jobs"
        )
    finally:
        assert stop(w) == 0
    js = jobs(settings, ids)
    assert max(j.started_at for j in js) < min(j.finished_at for j in js)  # overlapping
    assert len({j.result["pid"] for j in js}) == 3


def test_worker_check_reads_this_hosts_heartbeat(settings, tmp_path):
    """``rotorphase worker --check`` (the container health check) fails without a heartbeat
    from this host and passes while a worker runs; it needs no API."""
    import subprocess

    from service_support import PY, REPO, env_for

    def check() -> int:
        return subprocess.run(
            [PY, "-m", "cli", "worker", "--check"],
            env=env_for(settings),
            cwd=REPO,
            capture_output=True,
            timeout=60,
        ).returncode

    assert check() == 1
    w = spawn(settings, "worker", log=tmp_path / "w.log")
    try:
        wait_for(lambda: check() == 0, 90, 0.2, what="a fresh heartbeat")
    finally:
        assert stop(w) == 0
    assert check() == 1  # a stopped worker is not healthy
