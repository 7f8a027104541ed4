"""BLAS threads in the sbo optimiser: the default thread pool against the cap of one thread,
in the same run (the problem of ``rotorphase optimize --method sbo --budget 60``).

    python bench/bench_threads.py [--budget 60] [--repeats 2] [--load 0]

The two settings alternate, so both see the same machine load; ``--load N`` adds N spinning
processes for the duration (the figure the cap is for: a loaded machine). Prints the load
average, the wall time of each run and the ratio default / capped.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import time


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10000))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--load", type=int, default=0, help="extra spinning processes")
    args = ap.parse_args()

    from threadpoolctl import threadpool_info

    import studies.sector as sector
    from engine.case import compute_field, paper_case

    case = paper_case("quadrotor", "hover", model="analytic")
    field = compute_field(case)
    target = case.sectors[0]
    blas = [i for i in threadpool_info() if i["user_api"] == "blas"]
    print(
        f"cpus {os.cpu_count()}, BLAS {[(i['internal_api'], i['num_threads']) for i in blas]}, "
        f"load average {os.getloadavg()[0]:.2f} before, extra load {args.load}"
    )
    stop = mp.Event()
    spinners = [mp.Process(target=_spin, args=(stop,), daemon=True) for _ in range(args.load)]
    for p in spinners:
        p.start()
    times: dict[str, list[float]] = {"default": [], "capped": []}
    try:
        for _ in range(args.repeats):
            for name, threads in (("default", None), ("capped", 1)):
                sector.BLAS_THREADS = threads
                t0 = time.perf_counter()
                row = sector.optimize_sector(field, target, method="sbo", budget=args.budget)
                dt = time.perf_counter() - t0
                times[name].append(dt)
                print(
                    f"{name:<8} sbo budget {args.budget}: {dt:6.2f} s "
                    f"(reduction {row['reduction_db']:.2f} dB, load {os.getloadavg()[0]:.2f})",
                    flush=True,
                )
    finally:
        stop.set()
        for p in spinners:
            p.join()
    d, c = statistics.median(times["default"]), statistics.median(times["capped"])
    print(f"median default {d:.2f} s, capped {c:.2f} s: default / capped = {d / c:.2f}")


if __name__ == "__main__":
    main()
