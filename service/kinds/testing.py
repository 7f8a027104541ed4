"""Tiny job kinds for the queue's tests and the benchmark (no physics).

Enabled with ``ROTORPHASE_KIND_MODULES=service.kinds.testing``; the API never creates them.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import time

from . import register


@register("test.sleep")
def sleep_job(payload: dict, progress) -> dict:
    """Sleep ``duration_s`` in ``steps`` steps, reporting progress after each."""
    duration_s = float(payload.get("duration_s", 0.1))
    steps = max(1, int(payload.get("steps", 10)))
    for k in range(steps):
        time.sleep(duration_s / steps)
        progress((k + 1) / steps, f"step {k + 1}/{steps}")
    return {"slept_s": duration_s, "pid": os.getpid()}


@register("test.count")
def count_job(payload: dict, progress) -> dict:
    """Record one execution row ``(job_key, pid)`` in the side database ``side_db``."""
    con = sqlite3.connect(payload["side_db"], timeout=30, isolation_level=None)
    try:
        con.execute("PRAGMA busy_timeout = 30000")
        con.execute("CREATE TABLE IF NOT EXISTS executions (job_key TEXT, pid INTEGER)")
        con.execute("INSERT INTO executions VALUES (?, ?)", (str(payload["key"]), os.getpid()))
    finally:
        con.close()
    progress(1.0, "counted")
    return {"key": payload["key"]}


@register("test.raise")
def raise_job(payload: dict, progress) -> dict:
    raise ValueError(payload.get("message", "boom"))


@register("test.crash")
def crash_job(payload: dict, progress) -> dict:
    """Kill the child process itself (like a segfault or the OOM killer)."""
    progress(0.5, "about to crash")
    os.kill(os.getpid(), signal.SIGKILL)
    return {}


@register("test.echo")
def echo_job(payload: dict, progress) -> dict:
    return {"echo": payload}


def _square_slowly(item: int, duration_s: float, marks: str = "") -> dict:
    """One task of ``test.executor``: sleep (checking for cancellation), return item squared.
    With ``marks``, write ``<marks>/start-<item>-<pid>`` first (the fault tests kill that pid)."""
    from pathlib import Path

    from studies.executor import raise_if_cancelled

    if marks:
        Path(marks, f"start-{item}-{os.getpid()}").write_text(str(os.getpid()))
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        raise_if_cancelled()
        time.sleep(0.02)
    return {"item": item, "square": item * item}


@register("test.executor")
def executor_job(payload: dict, progress) -> dict:
    """``n`` tasks of ``duration_s`` on the job's executor (Dask with ROTORPHASE_DASK_ADDRESS)."""
    from ..physics import job_executor

    n = int(payload.get("n", 4))
    done = []

    def on_result(i: int, r: object) -> None:
        done.append(i)
        progress(len(done) / n, f"task {i} done")

    with job_executor(progress) as ex:
        rows = ex.map(
            _square_slowly,
            range(n),
            on_result=on_result,
            duration_s=float(payload.get("duration_s", 0.1)),
            marks=str(payload.get("marks", "")),
        )
    return {"rows": rows, "executor": ex.kind}
