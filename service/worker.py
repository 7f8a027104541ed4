"""The worker: claims jobs and runs each in a child process.

* One single-threaded loop per worker process: reap finished children, renew leases and the
  worker heartbeat every ``heartbeat_s``, claim jobs while slots are free, sleep ``poll_s``.
* Each job runs in a forked child process, so a crash or a memory blow-up in one job does not
  take the worker down. The child writes its own progress, result or error (conditional on
  the lease token); the parent only deals with children that die (requeue or fail at
  ``max_attempts``, :func:`service.queue.crashed`). The child gets ``PR_SET_PDEATHSIG`` so a
  killed worker does not leave orphans running.
* Cancellation: the child's progress callback sees ``cancelling`` and stops; a child that does
  not reach a progress point within ``cancel_grace_s`` is killed and the job ends cancelled.
* SIGTERM / SIGINT: stop claiming, let running jobs finish within ``grace_s``, then kill the
  rest and release their leases (the job goes back to the queue, the claim not counted).
  A second signal skips the grace period.
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing as mp
import multiprocessing.connection
import os
import signal
import socket
import time
import traceback
import uuid
from dataclasses import dataclass, field

from sqlalchemy import insert, update
from sqlalchemy.exc import OperationalError

from studies.executor import ExecutorLost

from . import queue
from .db import get_engine, listener_for
from .kinds import UnknownKind, get_handler, load_kinds
from .models import JobStatus, now_s
from .models import Worker as WorkerRow
from .progress import JobCancelled, LeaseLost, Progress
from .settings import Settings, get_settings, set_settings

log = logging.getLogger("rotorphase.worker")

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:  # not Linux: the lease still protects the job
        pass


def _child_main(settings: Settings, job: queue.Claimed, parent_pid: int) -> None:
    """Body of a job's child process: run the handler, write the outcome."""
    _die_with_parent()
    if os.getppid() != parent_pid:  # parent died between fork and prctl
        os._exit(1)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_settings(settings)  # the forked copy of the parent's settings
    if settings.job_memory_mb:
        import resource

        cap = settings.job_memory_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    engine = get_engine(settings)  # the fork's pid check drops the parent's connections
    progress = Progress(
        lambda f, m: queue.report_progress(engine, job.id, job.token, f, m),
        settings.progress_min_interval_s,
    )
    try:
        handler = get_handler(job.kind)
        out = handler(job.payload, progress)
        result, artifacts = out if isinstance(out, tuple) else (out, None)
        queue.complete(engine, job.id, job.token, result, artifacts)
    except JobCancelled:
        queue.mark_cancelled(engine, job.id, job.token)
    except LeaseLost:
        pass
    except ExecutorLost as exc:  # infrastructure, not the job: requeue (or fail at max_attempts)
        queue.crashed(engine, job.id, job.token, f"ExecutorLost: {exc}")
    except MemoryError:
        queue.fail(
            engine,
            job.id,
            job.token,
            "MemoryError: the job ran out of memory "
            f"(ROTORPHASE_JOB_MEMORY_MB={settings.job_memory_mb})",
        )
    except UnknownKind as exc:
        queue.fail(engine, job.id, job.token, str(exc.args[0]))
    except Exception as exc:  # the handler's error is the job's error
        log.debug("job %s failed:\n%s", job.id, traceback.format_exc())
        queue.fail(engine, job.id, job.token, f"{type(exc).__name__}: {exc}")
    finally:
        engine.dispose()


@dataclass
class _Slot:
    job: queue.Claimed
    process: mp.process.BaseProcess
    started: float = field(default_factory=time.monotonic)
    status: str = "running"


class Worker:
    """A worker process running up to ``concurrency`` jobs at once.

    Parameters
    ----------
    settings : service settings (lease, heartbeat, poll, grace periods).
    concurrency : number of jobs run in parallel, each in its own child process.
    worker_id : name in the ``workers`` table and the jobs' ``lease_owner``.
    parent_pid : when given, stop gracefully once this process is no longer the parent
        (the embedded worker of ``rotorphase serve`` does not outlive it).
    """

    def __init__(
        self,
        settings: Settings | None = None,
        concurrency: int = 1,
        worker_id: str | None = None,
        parent_pid: int | None = None,
    ):
        if concurrency < 1:
            raise ValueError("concurrency must be >= 1")
        self.settings = settings or get_settings()
        self.concurrency = int(concurrency)
        self.id = worker_id or f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"
        self.slots: dict[str, _Slot] = {}
        self.stopping = False
        self.stop_deadline: float | None = None
        self._ctx = mp.get_context("fork")
        self._last_beat = -1e9
        self.jobs_started = 0
        self.parent_pid = parent_pid
        self._listener = None

    # -- signals --------------------------------------------------------------------------------
    def request_stop(self, *_):
        if self.stopping:  # second signal: no grace
            self.stop_deadline = time.monotonic()
            return
        self.stopping = True
        self.stop_deadline = time.monotonic() + self.settings.grace_s

    def install_signal_handlers(self) -> None:
        signal.signal(signal.SIGTERM, self.request_stop)
        signal.signal(signal.SIGINT, self.request_stop)

    # -- loop -----------------------------------------------------------------------------------
    def run(self, max_jobs: int | None = None) -> None:
        """Run until stopped (or until ``max_jobs`` jobs were started and have finished)."""
        load_kinds(self.settings.kind_module_list)
        engine = get_engine(self.settings)
        queue.warm_up(engine)
        self._listener = listener_for(self.settings, queue.CHANNEL)
        log.info("worker %s started (concurrency %d)", self.id, self.concurrency)
        try:
            while True:
                try:
                    if self._step(engine, max_jobs):
                        break
                except OperationalError as exc:  # e.g. locked past the busy timeout: retry
                    log.warning(
                        "database error in the worker loop (%s); retrying",
                        exc.orig if hasattr(exc, "orig") else exc,
                    )
                    time.sleep(self.settings.poll_s)
        finally:
            self._beat(engine, state="stopped")
            if self._listener is not None:
                self._listener.close()
            log.info("worker %s stopped", self.id)

    def _step(self, engine, max_jobs) -> bool:
        """One pass of the loop; True when the worker should exit."""
        self._reap(engine)
        if self.parent_pid is not None and not self.stopping and os.getppid() != self.parent_pid:
            log.warning("parent process %s is gone; stopping", self.parent_pid)
            self.request_stop()
        now = time.monotonic()
        if now - self._last_beat >= self.settings.heartbeat_s:
            self._heartbeat(engine)
        if self.stopping:
            if not self.slots:
                return True
            if now >= self.stop_deadline:
                self._abandon_all(engine)
                return True
        elif max_jobs is not None and self.jobs_started >= max_jobs:
            if not self.slots:
                return True
        claimed = False
        while (
            not self.stopping
            and len(self.slots) < self.concurrency
            and (max_jobs is None or self.jobs_started < max_jobs)
        ):
            job = queue.claim(engine, self.id, self.settings.lease_s)
            if job is None:
                break
            self._start(job)
            claimed = True
        if not claimed:
            self._sleep(min(self.settings.poll_s, self.settings.heartbeat_s))
        return False

    def _sleep(self, seconds: float) -> None:
        """Sleep, waking early when a child exits or (PostgreSQL) a job is NOTIFY'd."""
        waitables: list = [s.process.sentinel for s in self.slots.values()]
        if self._listener is not None:
            waitables.append(self._listener)
        if not waitables:
            time.sleep(seconds)
            return
        ready = mp.connection.wait(waitables, timeout=seconds)
        if self._listener is not None and self._listener in ready:
            try:
                self._listener.drain()
            except Exception as exc:  # a broken LISTEN connection: poll from now on
                log.warning("LISTEN connection lost (%s); polling", exc)
                self._listener = None

    def _start(self, job: queue.Claimed) -> None:
        proc = self._ctx.Process(
            target=_child_main,
            name=f"rotorphase-job-{job.id}",
            args=(self.settings, job, os.getpid()),
            daemon=False,
        )
        proc.start()
        self.slots[job.token] = _Slot(job=job, process=proc)
        self.jobs_started += 1
        log.info(
            "job %s (%s) attempt %d started in pid %s", job.id, job.kind, job.attempts, proc.pid
        )

    def _reap(self, engine) -> None:
        for token, slot in list(self.slots.items()):
            if slot.process.is_alive():
                continue
            slot.process.join()
            code = slot.process.exitcode
            if code != 0:
                why = (
                    f"child process killed by signal {-code}"
                    if code < 0
                    else f"child process exited with code {code}"
                )
                new = queue.crashed(engine, slot.job.id, token, why)
                log.warning("job %s: %s -> %s", slot.job.id, why, new)
            elif queue.holds(engine, slot.job.id, token):
                # a clean exit must have written the outcome; if not, treat it as a crash
                new = queue.crashed(
                    engine, slot.job.id, token, "child process exited without reporting an outcome"
                )
                if new is not None:
                    log.warning("job %s: child exited silently -> %s", slot.job.id, new)
            del self.slots[token]

    def _heartbeat(self, engine) -> None:
        self._last_beat = time.monotonic()
        held = queue.renew(engine, self.id, list(self.slots), self.settings.lease_s)
        for token, slot in list(self.slots.items()):
            status = held.get(token)
            if status is None:  # lease lost (expired and re-claimed, or finished meanwhile)
                if slot.process.is_alive() and time.monotonic() - slot.started > 1.0:
                    # the child may be between writing its outcome and exiting; give it a
                    # moment, then stop a zombie attempt
                    slot.process.join(0.5)
                    if slot.process.is_alive():
                        slot.process.kill()
                continue
            if status == JobStatus.CANCELLING:
                asked = queue.cancel_requested_at(engine, token) or now_s()
                if now_s() - asked > self.settings.cancel_grace_s and slot.process.is_alive():
                    log.warning("job %s ignored its cancellation; killing it", slot.job.id)
                    slot.process.kill()
                    slot.process.join()
                    queue.mark_cancelled(engine, slot.job.id, token)
                    del self.slots[token]
        self._beat(engine)

    def _beat(self, engine, state: str | None = None) -> None:
        """Upsert this worker's heartbeat row (an UPDATE, then an INSERT for a new worker:
        the same statements on every dialect; only this worker writes its row)."""
        t = now_s()
        state = state or ("stopping" if self.stopping else "running")
        values = dict(running=len(self.slots), state=state, last_seen_at=t)
        try:
            with engine.execution_options(sqlite_immediate=True).begin() as conn:
                done = conn.execute(
                    update(WorkerRow).where(WorkerRow.id == self.id).values(**values)
                ).rowcount
                if not done:
                    conn.execute(
                        insert(WorkerRow).values(
                            id=self.id,
                            hostname=socket.gethostname(),
                            pid=os.getpid(),
                            concurrency=self.concurrency,
                            started_at=t,
                            **values,
                        )
                    )
        except Exception:  # a heartbeat row is advisory; leases are what matter
            log.exception("worker heartbeat failed")

    def _abandon_all(self, engine) -> None:
        """Grace period over: kill running children and give their jobs back."""
        held = queue.renew(engine, self.id, list(self.slots), self.settings.lease_s)
        for token, slot in list(self.slots.items()):
            slot.process.kill()
            slot.process.join()
            if held.get(token) == JobStatus.CANCELLING:
                queue.mark_cancelled(engine, slot.job.id, token)
            else:
                queue.release(engine, slot.job.id, token)
            log.info("job %s released at shutdown", slot.job.id)
            del self.slots[token]


def heartbeat_age_s(settings: Settings | None = None, hostname: str | None = None) -> float | None:
    """Seconds since the newest heartbeat of a running worker on ``hostname`` (default: this
    host), ``None`` without one: the worker container's health check (no HTTP, no API)."""
    from sqlalchemy import func, select

    settings = settings or get_settings()
    host = hostname or socket.gethostname()
    with get_engine(settings).connect() as conn:
        t = conn.execute(
            select(func.max(WorkerRow.last_seen_at)).where(
                WorkerRow.hostname == host, WorkerRow.state != "stopped"
            )
        ).scalar()
    return None if t is None else max(0.0, now_s() - t)


def run_worker(
    settings: Settings | None = None,
    concurrency: int = 1,
    install_signals: bool = True,
    exit_with_parent: bool = False,
) -> None:
    """Entry point of ``rotorphase worker``."""
    w = Worker(settings, concurrency, parent_pid=os.getppid() if exit_with_parent else None)
    if install_signals:
        w.install_signal_handlers()
    w.run()
