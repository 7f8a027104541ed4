"""Scale-out benchmark, in one run:

1. the queue on PostgreSQL against SQLite: API submissions/s (4 clients), claims/s with 4
   claiming processes (claim + complete, no job body) with the claim latency, and the p99 of
   a status GET;
2. the hexarotor hover paper sweep (9 sectors, sbo) on a real Dask cluster of 1 and then 2
   single-threaded workers: the wall-time ratio (2 cores here: ~1.8x is the limit), and the
   per-task scheduling overhead (no-op tasks through the same executor).

    OPENBLAS_NUM_THREADS=1 python bench/bench_scaleout.py [--jobs 400] [--budget 60]

PostgreSQL: ROTORPHASE_TEST_POSTGRES_URL, else 127.0.0.1:5432 (the tests' rules, a throwaway
database dropped at the end). Figures go to docs/service.md "Scaling out" as printed.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from http_load import status_latencies_ms, submit_concurrently  # this folder's module

# the test suite's process helpers (serve, workers, databases), after the installed packages
sys.path.append(str(Path(__file__).resolve().parents[1] / "tests"))
from dask_support import DaskCluster  # noqa: E402
from pg_support import Server  # noqa: E402
from service_support import MINIMAL, enqueue, free_port, make_settings, start_serve, stop  # noqa: E402

from service import queue  # noqa: E402
from service.db import dispose_engines, get_engine  # noqa: E402


def _claimer(settings, out, barrier):
    from service.settings import set_settings

    set_settings(settings)
    dispose_engines()
    engine = get_engine(settings)
    queue.warm_up(engine)
    lat = []
    barrier.wait()
    while True:
        t = time.perf_counter()
        job = queue.claim(engine, f"bench:{os.getpid()}", 30.0)
        lat.append(time.perf_counter() - t)
        if job is None:
            break
        queue.complete(engine, job.id, job.token, {"ok": True})
    out.put(lat[:-1])


def bench_queue(name: str, url: str, tmp: Path, n_jobs: int, n_sub: int, n_get: int) -> None:
    settings = make_settings(
        tmp / name,
        database_url=url,
        kind_modules="service.kinds.testing",
        lease_s=30.0,
        heartbeat_s=5.0,
    )
    # claims: 4 processes take n_jobs queued jobs (claim + complete each)
    enqueue(settings, "test.echo", {"x": 1}, n=n_jobs)
    dispose_engines()
    ctx = mp.get_context("fork")
    out, barrier = ctx.Queue(), ctx.Barrier(5)
    procs = [ctx.Process(target=_claimer, args=(settings, out, barrier)) for _ in range(4)]
    for p in procs:
        p.start()
    barrier.wait()
    t0 = time.perf_counter()
    lats = [out.get() for _ in procs]
    dt = time.perf_counter() - t0
    for p in procs:
        p.join()
    lat_ms = np.concatenate([np.array(x) for x in lats]) * 1e3
    assert len(lat_ms) == n_jobs, len(lat_ms)
    print(
        f"{name:<10} claims: {n_jobs} by 4 processes in {dt:.2f} s -> {n_jobs / dt:.0f} claims/s;"
        f" claim latency p50 {np.percentile(lat_ms, 50):.1f} ms, p99 "
        f"{np.percentile(lat_ms, 99):.1f} ms",
        flush=True,
    )
    # submissions and status GETs over HTTP (API only: no worker takes the jobs)
    port = free_port()
    proc = start_serve(
        settings, port, "--workers", "0", "--no-scheduler", log=tmp / f"{name}-serve.log"
    )
    base = f"http://127.0.0.1:{port}"
    try:
        per = n_sub // 4
        ids, dt = submit_concurrently(base, MINIMAL, 4, per)
        lat_ms = status_latencies_ms(base, ids, n_get)
        print(
            f"{name:<10} submissions: {per * 4} by 4 clients in {dt:.2f} s -> "
            f"{per * 4 / dt:.0f} submissions/s; status GET p50 {np.percentile(lat_ms, 50):.1f} ms,"
            f" p99 {np.percentile(lat_ms, 99):.1f} ms ({n_get} sequential)",
            flush=True,
        )
    finally:
        stop(proc)
        dispose_engines()


def _noop(item):
    return item


def bench_dask(tmp: Path, budget: int, n_noop: int) -> None:
    from engine.case import compute_field, paper_case
    from studies.executor import make_executor
    from studies.sector import sweep

    case = paper_case("hexarotor", "hover")
    field = compute_field(case)
    sectors = list(case.sectors)
    kw = dict(method="sbo", budget=budget, seed=0, include_history=False)
    print(
        f"hexarotor hover paper sweep: {len(sectors)} sectors, sbo budget {budget}, "
        f"{case.plane.n_points} observers",
        flush=True,
    )
    with make_executor(1) as ex:
        t0 = time.perf_counter()
        ref = sweep(field, sectors, executor=ex, **kw)
        t_serial = time.perf_counter() - t0
    print(f"  in this process (reference): {t_serial:.1f} s", flush=True)
    times = {}
    with DaskCluster(tmp / "dask", n_workers=1) as cluster:
        for n in (1, 2):
            if n == 2:
                cluster.add_worker()
                cluster.wait_workers(2)
            with make_executor(dask_address=cluster.address) as ex:
                t0 = time.perf_counter()
                res = sweep(field, sectors, executor=ex, **kw)
                times[n] = time.perf_counter() - t0
                assert res == ref, "the rows differ from the in-process run"
                t0 = time.perf_counter()
                ex.map(_noop, range(n_noop))
                per_task = (time.perf_counter() - t0) / n_noop
            print(
                f"  {n} Dask worker(s) x 1 thread: {times[n]:.1f} s (rows identical to the "
                f"in-process run); {n_noop} no-op tasks: {per_task * 1e3:.1f} ms per task",
                flush=True,
            )
    print(
        f"  speed-up 1 -> 2 workers: {times[1] / times[2]:.2f}x (limit ~1.8x on 2 cores); "
        f"Dask 1 worker / in-process: {times[1] / t_serial:.2f}",
        flush=True,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=400, help="jobs claimed per backend")
    ap.add_argument("--submissions", type=int, default=200)
    ap.add_argument("--gets", type=int, default=500)
    ap.add_argument("--budget", type=int, default=60, help="sbo budget per sector")
    ap.add_argument("--noop", type=int, default=200, help="no-op tasks for the overhead")
    ap.add_argument("--skip-queue", action="store_true")
    ap.add_argument("--skip-dask", action="store_true")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="rotorphase-bench-scaleout-"))
    load = os.getloadavg()
    print(f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores")
    if not args.skip_queue:
        server = Server()
        backends = [("sqlite", f"sqlite:///{tmp / 'q.db'}")]
        pg_url = None
        if server.admin_url:
            pg_url = server.create_database()
            backends.append(("postgresql", pg_url))
        else:
            print(f"postgresql: skipped ({server.skip_reason})")
        try:
            for name, url in backends:
                bench_queue(name, url, tmp, args.jobs, args.submissions, args.gets)
        finally:
            if pg_url:
                server.drop_database(pg_url)
            server.close()
    if not args.skip_dask:
        bench_dask(tmp, args.budget, args.noop)
    load = os.getloadavg()
    print(f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
