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


# -- timed loads (bench_service) -----------------------------------------------------------------
def _client_loop(base, kind, body, ids, stop_at, out, start):
    """One keep-alive client: POST ``body`` (kind "submit") or GET a job of ``ids`` in turn
    (kind "poll") until ``stop_at``; appends (kind, latency_s, status, new id) to ``out``."""
    rng = np.random.default_rng(abs(hash((kind, threading.get_ident()))) % 2**32)
    with httpx.Client(base_url=base, timeout=30) as c:
        c.get("/healthz")  # connected (keep-alive) before the clock starts
        start.wait()
        while time.perf_counter() < stop_at[0]:
            t = time.perf_counter()
            if kind == "submit":
                r = c.post("/v1/optimizations", json=body)
                new = r.json().get("id") if r.status_code == 202 else None
            else:
                r = c.get(f"/v1/jobs/{ids[int(rng.integers(len(ids)))]}")
                new = None
            out.append((kind, time.perf_counter() - t, r.status_code, new))


def timed_load(
    base: str, body: dict, ids: list[str], submitters: int, pollers: int, duration_s: float
) -> dict:
    """``submitters`` clients POSTing ``body`` and ``pollers`` clients GETting random jobs of
    ``ids``, all keep-alive and at once, for ``duration_s``. Returns per kind the rate [1/s],
    the latencies [ms], the non-2xx count and the new job ids."""
    out: list = []
    stop_at = [float("inf")]
    barrier = threading.Barrier(submitters + pollers + 1)
    threads = [
        threading.Thread(target=_client_loop, args=(base, k, body, ids, stop_at, out, barrier))
        for k in ["submit"] * submitters + ["poll"] * pollers
    ]
    for t in threads:
        t.start()
    barrier.wait()  # every client connected
    t0 = time.perf_counter()
    stop_at[0] = t0 + duration_s
    for t in threads:
        t.join()
    dt = time.perf_counter() - t0
    res = {}
    for kind in ("submit", "poll"):
        rows = [r for r in out if r[0] == kind]
        lat = np.array([r[1] for r in rows]) * 1e3
        res[kind] = {
            "rate": len(rows) / dt,
            "lat_ms": lat,
            "errors": sum(1 for r in rows if not 200 <= r[2] < 300),
            "ids": [r[3] for r in rows if r[3]],
        }
    return res


def _pinger(base, interval_s, conn):
    lat = []
    with httpx.Client(base_url=base, timeout=60) as c:
        c.get("/healthz")  # connected: the measurement starts
        conn.send("ready")
        while not conn.poll():
            t = time.perf_counter()
            try:
                c.get("/healthz")
                lat.append(time.perf_counter() - t)
            except httpx.HTTPError:
                lat.append(float("inf"))
            time.sleep(max(0.0, interval_s - (time.perf_counter() - t)))
    conn.send(lat)


class HealthPinger:
    """``GET /healthz`` every ``interval_s`` from its own process (so that the load
    generator's threads do not delay it) while the ``with`` block runs; ``.lat_ms`` after."""

    def __init__(self, base: str, interval_s: float = 0.05):
        import multiprocessing as mp

        self._mp = mp.get_context("spawn")
        self.base, self.interval_s = base, interval_s
        self.lat_ms = np.array([])

    def __enter__(self):
        self._conn, child = self._mp.Pipe()
        self._proc = self._mp.Process(target=_pinger, args=(self.base, self.interval_s, child))
        self._proc.start()
        self._conn.recv()  # the child is connected and pings from now on
        return self

    def __exit__(self, *exc):
        self._conn.send("stop")
        self.lat_ms = np.array(self._conn.recv()) * 1e3
        self._proc.join()
        return False
