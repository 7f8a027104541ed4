"""A real Dask cluster on loopback for the tests: ``dask scheduler`` and ``dask worker``
processes (no nanny, so killing a worker's pid kills the worker), plus tiny task functions
that the workers import from this module (``tests/`` is on their ``PYTHONPATH``)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
DASK = str(Path(sys.executable).with_name("dask"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(TESTS), env.get("PYTHONPATH", "")])
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    return env


class DaskCluster:
    """``dask scheduler`` plus ``n_workers`` single-threaded ``dask worker`` processes."""

    def __init__(self, workdir: Path, n_workers: int = 2, port: int | None = None):
        pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.port = port or _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self._spawned = 0
        self.start_scheduler()
        for _ in range(n_workers):
            self.add_worker()
        self.wait_workers(n_workers)

    def _spawn(self, args, log: str) -> subprocess.Popen:
        with open(self.workdir / log, "ab") as out:
            return subprocess.Popen(
                [DASK, *args],
                env=_env(),
                cwd=str(self.workdir),
                stdout=out,
                stderr=subprocess.STDOUT,
            )

    def start_scheduler(self) -> None:
        self.scheduler = self._spawn(
            ["scheduler", "--host", "127.0.0.1", "--port", str(self.port), "--no-dashboard"],
            "scheduler.log",
        )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    return
            except OSError:
                if self.scheduler.poll() is not None:
                    raise RuntimeError("dask scheduler exited; see scheduler.log") from None
                time.sleep(0.1)
        raise TimeoutError("dask scheduler did not listen within 60 s")

    def add_worker(self) -> subprocess.Popen:
        # a new name each time: the scheduler refuses a second worker with a live one's name
        k = self._spawned
        self._spawned += 1
        w = self._spawn(
            [
                "worker",
                self.address,
                "--host",
                "127.0.0.1",
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--name",
                f"w{k}",
                "--local-directory",
                str(self.workdir / f"w{k}"),
            ],
            f"worker{k}.log",
        )
        self.workers.append(w)
        return w

    def n_connected(self) -> int:
        from distributed import Client

        with Client(self.address, timeout=10, set_as_default=False) as c:
            return len(c.scheduler_info()["workers"])

    def wait_workers(self, n: int, timeout_s: float = 90.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.n_connected() >= n:
                return
            time.sleep(0.2)
        raise TimeoutError(f"{n} dask workers did not connect within {timeout_s} s")

    def kill_scheduler(self) -> None:
        if self.scheduler is not None and self.scheduler.poll() is None:
            self.scheduler.kill()
            self.scheduler.wait()

    def close(self) -> None:
        for p in self.workers + ([self.scheduler] if self.scheduler else []):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.workers + ([self.scheduler] if self.scheduler else []):
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# -- tasks the workers import --------------------------------------------------------------------
def record_and_sleep(item, marks: str, duration_s: float = 0.0) -> dict:
    """Write ``<item> <pid>`` to ``marks/start-<item>-<pid>``, sleep, return item and pid."""
    pid = os.getpid()
    Path(marks, f"start-{item}-{pid}").write_text(str(pid))
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        time.sleep(0.05)
    return {"item": item, "square": item * item}


def wait_for_cancel(item, marks: str, limit_s: float = 60.0) -> str:
    """Loop on ``raise_if_cancelled()``; marks ``cancelled-<item>`` when it raises."""
    from studies.executor import TaskCancelled, raise_if_cancelled

    Path(marks, f"start-{item}").write_text("")
    end = time.monotonic() + limit_s
    try:
        while time.monotonic() < end:
            raise_if_cancelled()
            time.sleep(0.05)
    except TaskCancelled:
        Path(marks, f"cancelled-{item}").write_text("")
        raise
    return "not cancelled"


def blob_size(item, blob) -> int:
    return len(blob) + item
