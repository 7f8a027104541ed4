"""What the service benchmarks share: concurrent submissions and sequential status GETs against
a running ``rotorphase serve`` (bench_service, bench_scaleout)."""

from __future__ import annotations

import threading
import time

import httpx
import numpy as np


def submit_concurrently(
    base: str, body: dict, clients: int, per_client: int
) -> tuple[list[str], float]:
    """``per_client`` ``POST /v1/optimizations`` of ``body`` from each of ``clients`` threads
    at once; returns the job ids (checked distinct) and the wall time [s]."""
    ids: list[str] = []
    lock = threading.Lock()

    def submit():
        with httpx.Client(base_url=base, timeout=30) as c:
            mine = [c.post("/v1/optimizations", json=body).json()["id"] for _ in range(per_client)]
        with lock:
            ids.extend(mine)

    threads = [threading.Thread(target=submit) for _ in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    dt = time.perf_counter() - t0
    assert len(set(ids)) == clients * per_client
    return ids, dt


def status_latencies_ms(base: str, ids: list[str], n_get: int) -> np.ndarray:
    """``n_get`` sequential ``GET /v1/jobs/{id}`` cycling through ``ids``: each latency [ms]."""
    lat = []
    with httpx.Client(base_url=base, timeout=30) as c:
        for k in range(n_get):
            t = time.perf_counter()
            r = c.get(f"/v1/jobs/{ids[k % len(ids)]}")
            lat.append(time.perf_counter() - t)
            assert r.status_code == 200
    return np.array(lat) * 1e3
