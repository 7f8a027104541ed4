"""One executor for the parallel parts of a job: a local process pool, or a Dask cluster.

The parallel parts of a study (the sectors of a paper sweep, the cases of a sweep, the points of
an optimiser batch, the full-model evaluations of a multi-fidelity batch) are independent
tasks ``fn(item, **shared)``. :func:`make_executor` returns an :class:`Executor` that runs them:

* ``make_executor()`` or ``concurrency=1``: in this process, one after the other;
* ``concurrency=N``: a local pool of N processes (forked from a fresh fork server, so numba's
  OpenMP threads in this process do not break them);
* ``dask_address="tcp://host:8786"``: a Dask distributed cluster (``dask scheduler`` plus
  ``dask worker`` on any number of hosts, Kubernetes, ``dask-jobqueue`` on SLURM/PBS). The
  ``distributed`` package is imported only then (the ``dask`` extra).

``scatter(obj)`` sends a large input (a per-rotor field, a vehicle) once per executor instead of
once per task and returns a handle to pass in ``shared``; ``map(fn, items, **shared)`` returns
the results in the order of ``items``. Every task runs with single-threaded BLAS, so a result is
the same to the last bit whichever executor ran it (parallelism is across tasks), and with
numba's threads capped (:func:`numba_threads_for`): one task per core's share, so N parallel
full-interaction simulations do not run N x cores threads on the cores.

Cancellation: ``check`` (given to :func:`make_executor`) is called while the executor waits; if
it raises, queued tasks are cancelled, running tasks see :func:`raise_if_cancelled` raise
:class:`TaskCancelled` at their next check (a Dask ``Event`` on a cluster), and ``check``'s
exception propagates to the caller. A lost cluster or pool (scheduler gone, pool process
killed) raises :class:`ExecutorLost`, which callers treat as an infrastructure failure (the
service requeues the job), not as the task's error.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import multiprocessing as mp
import os
import queue
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

#: A task: ``fn(item, **shared)``.
Task = Callable[..., Any]
#: ``on_result(index, value)`` as each task finishes.
OnResult = Callable[[int, Any], None]
Probe = Callable[[], None]

#: How often the executor calls ``check`` and looks at its tasks while it waits [s].
POLL_S = 0.1
#: A running Dask task asks the scheduler whether the job was cancelled at most this often [s].
CANCEL_POLL_S = 0.5
#: A cluster that stays unreachable this long while tasks are pending is lost [s].
LOST_AFTER_S = 10.0


class TaskCancelled(Exception):
    """Raised inside a task by :func:`raise_if_cancelled` once its executor was cancelled."""


class ExecutorLost(RuntimeError):
    """The cluster or the pool went away while tasks were pending (retry the whole job)."""


# -- inside a task --------------------------------------------------------------------------------
_probe: Callable[[], None] | None = None  # set around a task: raises when the job is cancelled


def raise_if_cancelled() -> None:
    """For long tasks: raise :class:`TaskCancelled` (or the caller's cancellation in the serial
    executor) when the executor running this task was cancelled; a no-op elsewhere."""
    if _probe is not None:
        _probe()


def numba_threads_for(tasks_per_host: int, cpus: int | None = None) -> int:
    """numba threads per task when ``tasks_per_host`` tasks run at once on a host of ``cpus``
    cores (default: this host's): the cores' even share, at least one."""
    n_cpu = (os.cpu_count() or 1) if cpus is None else int(cpus)
    return max(1, n_cpu // max(1, int(tasks_per_host)))


@contextmanager
def numba_threads(n: int | None) -> Iterator[None]:
    """numba's parallel kernels use at most ``n`` threads inside the block (None: unchanged;
    a no-op without numba). ``numba.set_num_threads`` is per thread, so a Dask worker's
    threads each keep their own cap."""
    if n is None:
        yield
        return
    from engine.accel import numba

    if numba is None:  # pragma: no cover - numba is the optional accelerator
        yield
        return
    previous = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), int(numba.config.NUMBA_NUM_THREADS))))
    try:
        yield
    finally:
        numba.set_num_threads(previous)


def _run_task(
    fn: Task,
    item: Any,
    shared: dict[str, Any],
    probe: Probe | None,
    threads: int | None = None,
) -> Any:
    """A task's body wherever it runs: single-threaded BLAS, at most ``threads`` numba
    threads, cancellation probe installed."""
    global _probe
    from threadpoolctl import threadpool_limits

    previous, _probe = _probe, probe
    try:
        with threadpool_limits(limits=1), numba_threads(threads):
            return fn(item, **shared)
    finally:
        _probe = previous


class _Shared:
    """Handle of a scattered object in the local executors."""

    __slots__ = ("key",)

    def __init__(self, key: str) -> None:
        self.key = key


def _resolve(shared: dict[str, Any], scattered: dict[str, Any]) -> dict[str, Any]:
    """``shared`` with the local executors' handles replaced by the objects they stand for."""
    return {k: scattered[v.key] if isinstance(v, _Shared) else v for k, v in shared.items()}


# -- the interface --------------------------------------------------------------------------------
class Executor:
    """Runs independent tasks ``fn(item, **shared)``; use as a context manager."""

    kind = "executor"
    workers = 1
    #: numba threads of each task (None: the process's own setting)
    numba_threads: int | None = None

    def __init__(self, check: Callable[[], Any] | None = None) -> None:
        self.check = check

    def scatter(self, obj: Any) -> Any:
        """Send ``obj`` to the workers once; returns a handle for ``map``'s ``shared``."""
        raise NotImplementedError

    def map(
        self,
        fn: Task,
        items: Iterable[Any],
        *,
        on_result: OnResult | None = None,
        **shared: Any,
    ) -> list[Any]:
        """``[fn(item, **shared) for item in items]``, in order; ``on_result(index, value)``
        is called as each task finishes. A task's exception propagates (the other tasks are
        cancelled)."""
        return self._map(fn, items, on_result, shared)

    def _map(
        self, fn: Task, items: Iterable[Any], on_result: OnResult | None, shared: dict[str, Any]
    ) -> list[Any]:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return self.kind

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_executor(
    concurrency: int | None = None,
    dask_address: str | None = None,
    check: Callable[[], Any] | None = None,
    numba_threads: int | None = None,
) -> Executor:
    """The executor for ``concurrency`` local processes, or for the Dask scheduler at
    ``dask_address`` (which wins when given; ``concurrency`` is then ignored).

    ``numba_threads``: numba threads per task; default the host's cores shared evenly among
    the tasks that run at once there (:func:`numba_threads_for`; in this process: unchanged).
    """
    if dask_address:
        return DaskExecutor(dask_address, check=check, numba_threads=numba_threads)
    n = 1 if concurrency is None else int(concurrency)
    if n < 1:
        raise ValueError(f"concurrency must be >= 1, got {concurrency!r}")
    if numba_threads is not None and numba_threads < 1:
        raise ValueError(f"numba_threads must be >= 1, got {numba_threads!r}")
    if n == 1:
        ex: Executor = SerialExecutor(check=check)
        ex.numba_threads = numba_threads
        return ex
    return ProcessExecutor(n, check=check, numba_threads=numba_threads)


# -- in this process ------------------------------------------------------------------------------
class SerialExecutor(Executor):
    """Tasks run here, one after the other; ``check`` runs between and inside tasks."""

    kind = "serial"

    def __init__(self, check: Callable[[], Any] | None = None) -> None:
        super().__init__(check)
        self._shared: dict[str, Any] = {}

    def scatter(self, obj: Any) -> _Shared:
        key = uuid.uuid4().hex
        self._shared[key] = obj
        return _Shared(key)

    def _map(
        self, fn: Task, items: Iterable[Any], on_result: OnResult | None, shared: dict[str, Any]
    ) -> list[Any]:
        kw = _resolve(shared, self._shared)
        out: list[Any] = []
        for i, item in enumerate(items):
            if self.check is not None:
                self.check()
            out.append(_run_task(fn, item, kw, self.check, self.numba_threads))
            if on_result is not None:
                on_result(i, out[-1])
        return out


# -- a local process pool -------------------------------------------------------------------------
_pool_shared: dict[str, Any] = {}
_pool_cancel: Any = None  # the pool's multiprocessing Event
_pool_threads: int | None = None  # numba threads per task in this pool process


def _pool_init(shared: dict[str, Any], cancel_event: Any, threads: int | None) -> None:
    global _pool_shared, _pool_cancel, _pool_threads
    _die_with_parent()
    _pool_shared, _pool_cancel, _pool_threads = shared, cancel_event, threads


def _pool_probe() -> None:
    if _pool_cancel is not None and _pool_cancel.is_set():
        raise TaskCancelled("cancelled")


def _pool_task(fn: Task, item: Any, shared: dict[str, Any]) -> Any:
    return _run_task(fn, item, _resolve(shared, _pool_shared), _pool_probe, _pool_threads)


def _die_with_parent() -> None:
    """Pool processes die with the process that started them (Linux ``PR_SET_PDEATHSIG``)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass


class ProcessExecutor(Executor):
    """A pool of ``n`` processes; scattered objects reach each process once (as the pool's
    initializer arguments), so the pool (re)starts at the first ``map`` after a ``scatter``.

    The processes fork from a fork server (a fresh interpreter), not from this process: a
    process that has run numba's parallel kernels on GNU OpenMP cannot fork safely (the child
    is killed: "fork() called from a process already using GNU OpenMP"). Tasks and their
    arguments therefore travel by pickle: ``fn`` must be importable by name."""

    kind = "processes"

    def __init__(
        self, n: int, check: Callable[[], Any] | None = None, numba_threads: int | None = None
    ) -> None:
        super().__init__(check)
        self.workers = int(n)
        self.numba_threads = numba_threads_for(n) if numba_threads is None else int(numba_threads)
        self._ctx = mp.get_context("forkserver")
        self._shared: dict[str, Any] = {}
        self._pool: cf.ProcessPoolExecutor | None = None
        self._cancel = self._ctx.Event()

    def describe(self) -> str:
        return f"{self.workers} local processes ({self.numba_threads} numba threads each)"

    def scatter(self, obj: Any) -> _Shared:
        key = uuid.uuid4().hex
        self._shared[key] = obj
        self._shutdown()  # the next map starts a pool that has it
        return _Shared(key)

    def _ensure_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(
                self.workers,
                mp_context=self._ctx,
                initializer=_pool_init,
                initargs=(dict(self._shared), self._cancel, self.numba_threads),
            )
        return self._pool

    def _map(
        self, fn: Task, items: Iterable[Any], on_result: OnResult | None, shared: dict[str, Any]
    ) -> list[Any]:
        items = list(items)
        pool = self._ensure_pool()
        futures = [pool.submit(_pool_task, fn, item, shared) for item in items]
        index = {f: i for i, f in enumerate(futures)}
        out: list[Any] = [None] * len(items)
        pending = set(futures)
        try:
            while pending:
                done, pending = cf.wait(pending, timeout=POLL_S, return_when=cf.FIRST_COMPLETED)
                for f in sorted(done, key=index.__getitem__):
                    try:
                        out[index[f]] = f.result()
                    except cf.process.BrokenProcessPool as exc:
                        raise ExecutorLost(f"a local pool process died: {exc}") from None
                    if on_result is not None:
                        on_result(index[f], out[index[f]])
                if self.check is not None and pending:
                    self.check()
        except BaseException:
            self._abort(pending)
            raise
        return out

    def _abort(self, pending: Iterable[cf.Future[Any]]) -> None:
        self._cancel.set()
        for f in pending:
            f.cancel()
        self._shutdown()
        self._cancel = self._ctx.Event()

    def _shutdown(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        self._shutdown()


# -- a Dask distributed cluster ------------------------------------------------------------------
def _dask_probe_for(event_name: str) -> Callable[[], None]:
    last = [0.0]

    def probe() -> None:
        now = time.monotonic()
        if now - last[0] < CANCEL_POLL_S:
            return
        last[0] = now
        from distributed import Event, get_client

        # distributed leaves this call unannotated
        event = Event(event_name, client=get_client())  # type: ignore[no-untyped-call]
        # distributed leaves this call unannotated
        if event.is_set():  # type: ignore[no-untyped-call]
            raise TaskCancelled("cancelled")

    return probe


def _dask_task(item: Any, fn: Task, event_name: str, shared: dict[str, Any], threads: Any) -> Any:
    """A task on a Dask worker; ``threads`` is the cap, or ``{host: worker threads}`` to share
    this host's cores among the worker threads on it."""
    if isinstance(threads, dict):
        from distributed import get_worker

        host = get_worker().address.rsplit(":", 1)[0].split("://")[-1]
        threads = numba_threads_for(threads.get(host, 1))
    return _run_task(fn, item, shared, _dask_probe_for(event_name), threads)


class DaskExecutor(Executor):
    """Tasks go to the Dask scheduler at ``address``. A worker that dies mid-task is retried
    by Dask; a scheduler that goes away raises :class:`ExecutorLost`."""

    kind = "dask"

    def __init__(
        self,
        address: str,
        check: Callable[[], Any] | None = None,
        lost_after_s: float = LOST_AFTER_S,
        numba_threads: int | None = None,
    ) -> None:
        super().__init__(check)
        self.numba_threads = numba_threads
        self.lost_after_s = float(lost_after_s)
        try:
            from distributed import Client, Event
        except ImportError:
            raise RuntimeError(
                "a Dask address needs the 'distributed' package: pip install 'rotorphase[dask]'"
            ) from None
        self.address = address
        try:
            # distributed leaves Client.__init__ unannotated
            self.client = Client(  # type: ignore[no-untyped-call]
                address, timeout=self.lost_after_s, set_as_default=False
            )
        except OSError as exc:
            raise ExecutorLost(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        self._event_name = f"rotorphase-cancel-{uuid.uuid4().hex}"
        # distributed leaves this call unannotated
        self._event = Event(self._event_name, client=self.client)  # type: ignore[no-untyped-call]
        self._counter = itertools.count()
        info = self.client.scheduler_info()
        workers = info.get("workers", {}).values()
        self.workers = sum(w.get("nthreads", 1) for w in workers)
        self._host_threads: dict[str, int] = {}
        for w in workers:
            host = str(w.get("host", ""))
            self._host_threads[host] = self._host_threads.get(host, 0) + int(w.get("nthreads", 1))

    def describe(self) -> str:
        return f"Dask scheduler {self.address} ({self.workers} threads)"

    def scatter(self, obj: Any) -> Any:
        # distributed leaves this call unannotated
        return self.client.scatter(obj, broadcast=False, hash=False)  # type: ignore[no-untyped-call]

    def _map(
        self, fn: Task, items: Iterable[Any], on_result: OnResult | None, shared: dict[str, Any]
    ) -> list[Any]:
        items = list(items)
        if not items:
            return []
        name = getattr(fn, "__name__", "task")
        batch = next(self._counter)
        keys = [f"{name}-{self._event_name[-12:]}-{batch}-{i}" for i in range(len(items))]
        # one dict argument: Client.map has options of its own (batch_size, key, ...) that
        # a task's keyword of the same name would set instead; futures inside are resolved
        futures = self.client.map(
            _dask_task,
            items,
            [fn] * len(items),
            [self._event_name] * len(items),
            [shared] * len(items),
            [self._host_threads if self.numba_threads is None else self.numba_threads] * len(items),
            key=keys,
            pure=False,
        )
        index = {f.key: i for i, f in enumerate(futures)}
        finished: queue.SimpleQueue[Any] = queue.SimpleQueue()
        for fut in futures:
            # distributed leaves this call unannotated
            fut.add_done_callback(finished.put)  # type: ignore[no-untyped-call]
        out: list[Any] = [None] * len(items)
        n_left = len(futures)
        lost_since: float | None = None
        try:
            while n_left:
                try:
                    f = finished.get(timeout=POLL_S)
                except queue.Empty:
                    f = None
                if f is not None:
                    n_left -= 1
                    if f.status == "cancelled":
                        raise ExecutorLost(f"the Dask scheduler at {self.address} was lost")
                    i = index[f.key]
                    out[i] = f.result()
                    if on_result is not None:
                        on_result(i, out[i])
                    continue
                if self.client.status != "running":
                    lost_since = lost_since or time.monotonic()
                    if time.monotonic() - lost_since > self.lost_after_s:
                        raise ExecutorLost(f"the Dask scheduler at {self.address} was lost")
                else:
                    lost_since = None
                if self.check is not None:
                    self.check()
        except BaseException:
            self._abort(futures)
            raise
        return out

    def _abort(self, futures: Sequence[Any]) -> None:
        try:
            if self.client.status == "running":
                # running tasks stop at their next raise_if_cancelled(); distributed leaves
                # Event.set and Client.cancel unannotated
                self._event.set()  # type: ignore[no-untyped-call]
                self.client.cancel(futures)  # type: ignore[no-untyped-call]
        except Exception:  # the cluster may be gone; nothing left to stop then
            pass

    def close(self) -> None:
        try:
            # distributed leaves this call unannotated
            self.client.close(timeout=5)  # type: ignore[no-untyped-call]
        except Exception:
            pass
