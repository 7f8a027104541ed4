"""PNG renders in a pool of processes, one render per ETag at a time.

A footprint render costs about 0.6 s of CPU in matplotlib, which holds the GIL: run in the API
process's threads, 16 concurrent renders starved the event loop (``/healthz`` stalled for
1.4 s, issue 21). So renders run in separate processes (``spawn``, at a lower CPU priority
than the API, one per core but one, at most 4), and concurrent requests for the same ETag
share one render. A render is a picklable plan: a module-level function and its arguments.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

#: ``(function, args, kwargs)``: what one render calls in a pool process; returns PNG bytes.
Plan = tuple[Callable[..., bytes], tuple, dict[str, Any]]

_pool: ProcessPoolExecutor | None = None
_pool_pid = 0
_inflight: dict[str, asyncio.Future] = {}


def processes() -> int:
    """How many render processes: one per core but one (the API keeps a core), 1 to 4."""
    return max(1, min(4, (os.cpu_count() or 2) - 1))


def _init() -> None:
    os.nice(5)  # the API's requests come first
    import matplotlib.backends.backend_agg  # noqa: F401  (once, before the first render)
    import matplotlib.figure  # noqa: F401

    import studies.render  # noqa: F401


def _call(plan: Plan) -> bytes:
    fn, args, kwargs = plan
    return fn(*args, **kwargs)


def _executor() -> ProcessPoolExecutor:
    global _pool, _pool_pid
    if _pool is None or _pool_pid != os.getpid():
        _pool = ProcessPoolExecutor(
            processes(), mp_context=multiprocessing.get_context("spawn"), initializer=_init
        )
        _pool_pid = os.getpid()
    return _pool


async def render(key: str, plan: Plan) -> bytes:
    """The PNG of ``plan``, rendered in the pool; requests with the same ``key`` (the ETag)
    while it renders wait for the same render."""
    fut = _inflight.get(key)
    if fut is None:
        fut = asyncio.ensure_future(_run(plan))
        _inflight[key] = fut
        fut.add_done_callback(lambda _f: _inflight.pop(key, None))
    return await asyncio.shield(fut)


async def _run(plan: Plan) -> bytes:
    global _pool
    loop = asyncio.get_running_loop()
    try:
        return await loop.run_in_executor(_executor(), _call, plan)
    except BrokenProcessPool:  # a render process died (OOM, a signal): a new pool, once
        _pool = None
        return await loop.run_in_executor(_executor(), _call, plan)


def shutdown() -> None:
    """Stop the pool's processes (the app's shutdown)."""
    global _pool
    if _pool is not None and _pool_pid == os.getpid():
        _pool.shutdown(wait=False, cancel_futures=True)
    _pool = None
