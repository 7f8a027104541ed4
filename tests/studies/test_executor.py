"""studies.executor: the same sweep rows, to the last bit, in this process, in a local pool
and on a real Dask cluster (``dask scheduler`` + two ``dask worker`` processes on loopback);
a Dask worker killed mid-task is retried; cancellation reaches running tasks; a lost
scheduler raises ExecutorLost."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from dask_support import DaskCluster, blob_size, record_and_sleep, wait_for_cancel

from engine.case import compute_field, paper_case
from studies.executor import (
    DaskExecutor,
    ExecutorLost,
    ProcessExecutor,
    SerialExecutor,
    TaskCancelled,
    make_executor,
)
from studies.sector import sweep

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with DaskCluster(tmp_path_factory.mktemp("dask"), n_workers=2) as c:
        yield c


@pytest.fixture(scope="module")
def small_field():
    return compute_field(paper_case("quadrotor", "hover", grid_spacing_m=2.0))


class Stop(Exception):
    pass


def _stop_after(seconds: float):
    t0 = time.monotonic()

    def check():
        if time.monotonic() - t0 > seconds:
            raise Stop("stop requested")

    return check


def _wait_files(marks: Path, prefix: str, n: int, timeout_s: float = 30.0) -> list[Path]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = sorted(marks.glob(prefix + "*"))
        if len(found) >= n:
            return found
        time.sleep(0.05)
    raise TimeoutError(f"{n} {prefix!r} marks not seen within {timeout_s} s")


def test_make_executor_picks_the_backend(cluster):
    assert isinstance(make_executor(), SerialExecutor)
    with make_executor(3) as ex:
        assert isinstance(ex, ProcessExecutor) and ex.workers == 3
    with make_executor(3, cluster.address) as ex:
        assert isinstance(ex, DaskExecutor) and ex.workers == 2
    with pytest.raises(ValueError, match="concurrency"):
        make_executor(0)
    with pytest.raises(ExecutorLost, match="cannot reach"):
        DaskExecutor("tcp://127.0.0.1:9", lost_after_s=1.0)


def test_sweep_rows_are_bit_identical_on_every_executor(cluster, small_field):
    sectors = [(-20, 20), (60, 100), (140, 180), (220, 260)]
    kw = dict(method="sbo", budget=16, seed=3, batch_size=2, include_history=True)
    results = {}
    for name, ex in (
        ("serial", make_executor(1)),
        ("processes", make_executor(2)),
        ("dask", make_executor(dask_address=cluster.address)),
    ):
        seen = []
        with ex:
            results[name] = sweep(
                small_field,
                sectors,
                executor=ex,
                on_row=lambda i, r, seen=seen: seen.append(i),
                **kw,
            )
        assert sorted(seen) == [0, 1, 2, 3], name
    assert results["serial"]["rows"][0]["az_min_deg"] == pytest.approx(-20)
    assert results["processes"] == results["serial"]  # dict equality: every float to the bit
    assert results["dask"] == results["serial"]


def test_scatter_hands_every_task_the_same_object(cluster):
    blob = b"x" * 2_000_000
    for ex in (make_executor(1), make_executor(2), make_executor(dask_address=cluster.address)):
        with ex:
            h = ex.scatter(blob)
            assert ex.map(blob_size, range(6), blob=h) == [len(blob) + i for i in range(6)]


def test_a_dask_worker_killed_mid_task_is_retried_by_dask(cluster, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    clean = [{"item": i, "square": i * i} for i in range(4)]
    with make_executor(dask_address=cluster.address) as ex:
        killed = []

        def kill_first_runner():
            if not killed:
                found = list(marks.glob("start-*"))
                if found:
                    pid = int(found[0].read_text())
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)

        ex.check = kill_first_runner
        out = ex.map(record_and_sleep, range(4), marks=str(marks), duration_s=1.0)
    assert out == clean
    assert killed and killed[0] in {w.pid for w in cluster.workers}
    starts = [p.name for p in marks.glob("start-*")]
    assert len(starts) >= 5  # the killed worker's task ran again elsewhere
    cluster.workers = [w for w in cluster.workers if w.poll() is None]
    cluster.add_worker()
    cluster.wait_workers(2)


@pytest.mark.parametrize("backend", ["processes", "dask"])
def test_cancellation_reaches_running_tasks(backend, cluster, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    ex = make_executor(2, cluster.address if backend == "dask" else None)
    with ex:
        ex.check = lambda: _wait_files(marks, "start-", 2) and _stop_after(0)()
        t0 = time.monotonic()
        with pytest.raises(Stop):
            ex.map(wait_for_cancel, range(2), marks=str(marks))
    assert len(_wait_files(marks, "cancelled-", 2, timeout_s=10)) == 2
    assert time.monotonic() - t0 < 30


def test_serial_cancellation_is_the_callers_exception(tmp_path):
    with make_executor(1, check=_stop_after(0.3)) as ex:
        with pytest.raises(Stop):
            ex.map(wait_for_cancel, range(2), marks=str(tmp_path))


def test_task_errors_propagate():
    with make_executor(2) as ex:
        with pytest.raises(TypeError):
            ex.map(blob_size, [1, 2], blob=None)


def test_a_lost_scheduler_raises_executor_lost(tmp_path):
    with DaskCluster(tmp_path / "lost", n_workers=1) as c:
        marks = tmp_path / "marks"
        marks.mkdir()
        ex = DaskExecutor(c.address, lost_after_s=2.0)
        ex.check = lambda: list(marks.glob("start-*")) and c.kill_scheduler()
        t0 = time.monotonic()
        with pytest.raises(ExecutorLost, match="lost"):
            ex.map(record_and_sleep, range(3), marks=str(marks), duration_s=30.0)
        assert time.monotonic() - t0 < 25
        ex.close()


def test_task_cancelled_is_an_exception():
    assert issubclass(TaskCancelled, Exception)


def test_cli_optimize_and_sweep_on_dask_equal_the_local_run(cluster, tmp_path, capsys):
    from cli import main

    common = ["--preset", "quadrotor", "--flight", "hover", "--grid-spacing", "4", "--budget", "8"]
    out = {}
    for name, extra in (("local", []), ("dask", ["--dask-address", cluster.address])):
        assert main(["optimize", *common, "--json", str(tmp_path / f"o-{name}.json"), *extra]) == 0
        assert main(["sweep", *common, "--json", str(tmp_path / f"s-{name}.json"), *extra]) == 0
        out[name] = [
            json.loads((tmp_path / f"{kind}-{name}.json").read_text()) for kind in ("o", "s")
        ]
    (o_local, s_local), (o_dask, s_dask) = out["local"], out["dask"]
    assert o_dask["phases_deg"] == o_local["phases_deg"]
    assert o_dask["optimized_mean_db"] == o_local["optimized_mean_db"]
    assert s_dask["rows"] == s_local["rows"]
    capsys.readouterr()
    assert main(["sweep", *common, "--dask-address", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "cannot reach the Dask scheduler" in err[-1]
