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
  A second signal skips the grace period. The children ignore SIGTERM and SIGINT and run in
  their own process group: a process manager signalling the worker's group (systemd,
  supervisord's ``stopasgroup``) or the whole cgroup reaches only the worker, which decides.
* Limits: a child past its kind's wall-time limit (``Settings.time_limit_s``) is killed and the
  job fails saying so; ``job_memory_mb`` caps its address space; BLAS/OpenMP pools get
  ``job_threads`` threads.
* Infrastructure errors (the database or the disk failed, :func:`infrastructure_error`) cost
  no attempt: the job is requeued with a backoff (:func:`service.queue.infra_retry`). A child
  that cannot even write that hands the error to the parent (exit code ``INFRA_EXIT``).
"""

from __future__ import annotations

import ctypes
import errno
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
from sqlalchemy.exc import DBAPIError, OperationalError

from studies.executor import ExecutorLost

from . import queue
from .db import Listener, StorageFault, get_engine, listener_for
from .kinds import UnknownKind, get_handler, load_kinds
from .models import JobStatus, now_s
from .models import Worker as WorkerRow
from .progress import InfrastructureError, JobCancelled, LeaseLost, Progress
from .settings import Settings, get_settings, set_settings

log = logging.getLogger("rotorphase.worker")

_PR_SET_PDEATHSIG = 1
#: Exit code of a child that met an infrastructure error it could not record itself.
INFRA_EXIT = 75
#: Errors of the database driver and the loop that mean "retry later", not "the job is bad".
STORAGE_ERRORS = (OperationalError, StorageFault)
_DISK_ERRNOS = {errno.ENOSPC, errno.EROFS, errno.EDQUOT, errno.EIO}
#: Thread-count variables of the BLAS/OpenMP libraries a child may load after the fork.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def infrastructure_error(exc: BaseException) -> str | None:
    """The message of an infrastructure error (the service's storage failed, not the job), or
    ``None`` when ``exc`` is the job's own error."""
    if isinstance(exc, (StorageFault, InfrastructureError)):
        return str(exc)
    if isinstance(exc, DBAPIError):
        return f"database error: {exc.orig}"
    if isinstance(exc, OSError) and exc.errno in _DISK_ERRNOS:
        return f"{type(exc).__name__}: {exc}"
    return None


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:  # not Linux: the lease still protects the job
        pass


def _child_main(settings: Settings, job: queue.Claimed, parent_pid: int, conn) -> None:
    """Body of a job's child process: run the handler, write the outcome."""
    _die_with_parent()
    if os.getppid() != parent_pid:  # parent died between fork and prctl
        os._exit(1)
    # the parent decides when a job stops: signals to the worker's group or cgroup skip us
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.setpgid(0, 0)
    except OSError:
        pass
    for name in THREAD_VARIABLES:  # libraries loaded after the fork read these
        os.environ[name] = str(settings.job_threads)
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
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=settings.job_threads):
            _run_job(engine, settings, job, progress, conn)
    finally:
        engine.dispose()


def _run_job(engine, settings: Settings, job: queue.Claimed, progress, conn) -> None:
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
        infra = infrastructure_error(exc)
        if infra is None:
            log.debug("job %s failed:\n%s", job.id, traceback.format_exc())
            queue.fail(engine, job.id, job.token, f"{type(exc).__name__}: {exc}")
            return
        log.warning("job %s: infrastructure error: %s", job.id, infra)
        try:
            queue.infra_retry(
                engine,
                job.id,
                job.token,
                infra,
                settings.infra_backoff_s,
                settings.infra_backoff_max_s,
            )
        except Exception:  # the database itself is failing: the parent records it later
            conn.send(infra)
            conn.close()
            os._exit(INFRA_EXIT)


@dataclass
class _Slot:
    job: queue.Claimed
    process: mp.process.BaseProcess
    conn: multiprocessing.connection.Connection
    time_limit_s: float = 0.0
    started: float = field(default_factory=time.monotonic)
    status: str = "running"
    infra_error: str | None = None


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
        self._listener: Listener | None = None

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
                except STORAGE_ERRORS as exc:  # locked, read-only, gone: retry, jobs are kept
                    log.warning(
                        "database error in the worker loop (%s); retrying",
                        getattr(exc, "orig", None) or exc,
                    )
                    if self.stopping and time.monotonic() >= (self.stop_deadline or 0) + 30:
                        break  # stopping and the database stays unusable: leases expire
                    time.sleep(min(1.0, 10 * self.settings.poll_s))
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
        self._enforce_time_limits(engine)
        now = time.monotonic()
        if now - self._last_beat >= self.settings.heartbeat_s:
            self._heartbeat(engine)
        if self.stopping:
            if not self.slots:
                return True
            assert self.stop_deadline is not None  # set with ``stopping``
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
        recv, send = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(
            target=_child_main,
            name=f"rotorphase-job-{job.id}",
            args=(self.settings, job, os.getpid(), send),
            daemon=False,
        )
        proc.start()
        send.close()
        self.slots[job.token] = _Slot(
            job=job, process=proc, conn=recv, time_limit_s=self.settings.time_limit_s(job.kind)
        )
        self.jobs_started += 1
        log.info(
            "job %s (%s) attempt %d started in pid %s", job.id, job.kind, job.attempts, proc.pid
        )

    def _enforce_time_limits(self, engine) -> None:
        """Kill children past their kind's wall-time limit; their jobs fail (no retry)."""
        for token, slot in list(self.slots.items()):
            elapsed = time.monotonic() - slot.started
            if not slot.time_limit_s or elapsed <= slot.time_limit_s or slot.status != "running":
                continue
            slot.process.kill()
            slot.process.join()
            slot.status = "timed out"
            error = (
                f"time limit exceeded: the job ran {elapsed:.1f} s; the limit for kind "
                f"{slot.job.kind!r} is {slot.time_limit_s:g} s (ROTORPHASE_JOB_TIME_LIMITS, "
                "ROTORPHASE_JOB_TIME_LIMIT_S)"
            )
            log.warning("job %s: %s", slot.job.id, error)
            if not queue.fail(engine, slot.job.id, token, error):
                queue.crashed(engine, slot.job.id, token, error)  # cancelling: ends cancelled
            self._drop(token)

    def _drop(self, token: str) -> None:
        slot = self.slots.pop(token)
        slot.conn.close()

    def _reap(self, engine) -> None:
        for token, slot in list(self.slots.items()):
            if slot.process.is_alive():
                continue
            slot.process.join()
            code = slot.process.exitcode
            assert code is not None  # joined
            if slot.infra_error is None and slot.conn.poll():
                try:
                    slot.infra_error = str(slot.conn.recv())
                except (EOFError, OSError):
                    pass
            if code == INFRA_EXIT and slot.infra_error is not None:
                # a storage failure, not the job's: requeue without counting the attempt (this
                # raises while the database is still failing; the slot is kept for the retry)
                queue.infra_retry(
                    engine,
                    slot.job.id,
                    token,
                    slot.infra_error,
                    self.settings.infra_backoff_s,
                    self.settings.infra_backoff_max_s,
                )
                log.warning("job %s requeued: %s", slot.job.id, slot.infra_error)
            elif code != 0:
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
            self._drop(token)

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
                    self._drop(token)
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
            self._drop(token)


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
