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
