"""Service benchmark: submissions per second and status-GET latency (p50, p99) over loopback
HTTP against a real ``rotorphase serve`` on SQLite, with its one embedded worker busy.

    python bench/bench_service.py [--submissions 400] [--gets 1000] [--threads 4]

Targets: >= 200 submissions/s and a status p99 <= 50 ms. The worker is kept busy
with a real optimisation (quadrotor hover, large budget) when the optimiser glue is available,
else with a sleeping test job; the line "worker busy with" says which.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
from http_load import status_latencies_ms, submit_concurrently  # this folder's module

# the test suite's process helpers (serve, workers, databases), after the installed packages
sys.path.append(str(Path(__file__).resolve().parents[1] / "tests"))
from service_support import MINIMAL, enqueue, free_port, make_settings, start_serve, stop  # noqa: E402


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process [s] (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--submissions", type=int, default=400)
    ap.add_argument("--gets", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=4, help="concurrent submitting clients")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="rotorphase-bench-"))
    physics = importlib.util.find_spec("studies.sector") is not None
    settings = make_settings(
        tmp, kind_modules="service.kinds.testing", lease_s=30.0, heartbeat_s=5.0, poll_s=0.5
    )
    if physics:
        busy = dict(MINIMAL, optimizer={"method": "sbo", "budget": 2000, "seed": 0})
    else:
        enqueue(settings, "test.sleep", {"duration_s": 600, "steps": 600})
    port = free_port()
    proc = start_serve(settings, port, "--workers", "1", "--no-scheduler", log=tmp / "serve.log")
    base = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(base_url=base, timeout=30) as c:
            if physics:
                first = c.post("/v1/optimizations", json=busy).json()["id"]
            else:
                first = 1
            t0 = time.monotonic()
            while c.get(f"/v1/jobs/{first}").json()["status"] != "running":
                if time.monotonic() - t0 > 30:
                    raise SystemExit("the worker never started the busy job")
                time.sleep(0.1)
            print(
                f"worker busy with: {'a real optimisation (sbo, budget 2000)' if physics else 'a sleeping test job (optimiser glue not available)'}"
            )

        # -- submissions ---------------------------------------------------------------------
        per_thread = args.submissions // args.threads
        c0 = cpu_s(proc.pid)
        ids, dt = submit_concurrently(base, MINIMAL, args.threads, per_thread)
        cpu = cpu_s(proc.pid) - c0
        n = per_thread * args.threads
        print(
            f"submissions: {n} in {dt:.2f} s with {args.threads} clients -> "
            f"{n / dt:.0f} submissions/s (target >= 200)"
        )
        print(
            f"  API process CPU per submission {cpu / n * 1e3:.2f} ms -> "
            f"{n / cpu:.0f} submissions per CPU-second (load average "
            f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores during the run)"
        )

        # -- status GETs -----------------------------------------------------------------------
        lat_ms = status_latencies_ms(base, ids, args.gets)
        print(
            f"status GET: {args.gets} sequential requests, p50 {np.percentile(lat_ms, 50):.1f} "
            f"ms, p99 {np.percentile(lat_ms, 99):.1f} ms, max {lat_ms.max():.1f} ms "
            f"(target p99 <= 50 ms)"
        )
    finally:
        stop(proc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
