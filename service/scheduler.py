"""The scheduler loop: every ``scheduler_tick_s`` it starts the due schedules' sweeps.

Several schedulers may run at once (compose replicas, an embedded one in ``serve``): the claim
of a due run happens in the database (:func:`service.crud.fire_due_schedules`), so each due time
fires exactly once.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading

from .crud import fire_due_schedules
from .db import session_scope
from .settings import Settings, get_settings

log = logging.getLogger("rotorphase.scheduler")


def tick(settings: Settings, owner: str, now: float | None = None) -> int:
    """One pass; returns the number of runs started."""
    with session_scope(settings, write=True) as s:
        runs = fire_due_schedules(s, settings, owner, now)
        for r in runs:
            log.info(
                "schedule %s due %s -> sweep %s%s",
                r.schedule_id,
                r.due_at,
                r.sweep_id,
                f" (error: {r.error})" if r.error else "",
            )
        return len(runs)


def run_scheduler(
    settings: Settings | None = None,
    stop: threading.Event | None = None,
    install_signals: bool = True,
) -> None:
    """Run ticks until ``stop`` is set (or SIGTERM/SIGINT when ``install_signals``)."""
    settings = settings or get_settings()
    stop = stop or threading.Event()
    owner = f"{socket.gethostname()}:{os.getpid()}"
    if install_signals:
        # The handler runs on the main thread, which may be inside stop.wait() holding the
        # event's (non-reentrant) lock: setting the event there can deadlock, so another
        # thread sets it.
        def on_signal(*_: object) -> None:
            threading.Thread(target=stop.set, daemon=True).start()

        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGINT, on_signal)
    log.info("scheduler %s started (tick %.3g s)", owner, settings.scheduler_tick_s)
    while not stop.is_set():
        try:
            tick(settings, owner)
        except Exception:  # keep ticking: a locked database or a bad row must not stop it
            log.exception("scheduler tick failed")
        stop.wait(settings.scheduler_tick_s)
    log.info("scheduler %s stopped", owner)
