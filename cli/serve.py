"""``rotorphase serve``: migrate, then run the API, the embedded worker(s) and the scheduler.

One command for the embedded default: SQLite under ``./var/`` (or
``ROTORPHASE_DATABASE_URL``), the API on 127.0.0.1:8000, a worker child process
(``--workers N`` = its concurrency, 0 = none) and a scheduler thread (``--no-scheduler``).
Ctrl-C or SIGTERM stops the API, then the scheduler, then the worker (which finishes or
releases its jobs within ``ROTORPHASE_GRACE_S``); a second signal makes the worker release its
jobs at once, and ``serve`` still waits for it, so no worker outlives ``serve``. A worker that
cannot be started (or exits) is started again, with a growing delay.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import subprocess
import sys
import threading
import time

log = logging.getLogger("rotorphase.serve")


def register(sub) -> None:
    p = sub.add_parser(
        "serve",
        help="run the REST API with an embedded worker and scheduler",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument(
        "--host", default=None, help="bind address (default ROTORPHASE_HOST or 127.0.0.1)"
    )
    p.add_argument("--port", type=int, default=None, help="port (default ROTORPHASE_PORT or 8000)")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="embedded worker concurrency; 0 runs no worker (default 1)",
    )
    p.add_argument("--no-scheduler", action="store_true", help="do not run the scheduler")
    p.add_argument("--no-migrate", action="store_true", help="do not migrate at start")
    p.add_argument("--log-level", default="info", help="logging level (default info)")
    p.set_defaults(handler=_run)


class _WorkerSupervisor(threading.Thread):
    """Keeps one worker child process running until stopped (restarts it, with a growing
    delay, when it exits or cannot be started)."""

    def __init__(self, concurrency: int, log_level: str):
        super().__init__(name="rotorphase-worker-supervisor", daemon=True)
        self.cmd = [
            sys.executable,
            "-m",
            "cli.worker",
            "--concurrency",
            str(concurrency),
            "--log-level",
            log_level.upper(),
            "--exit-with-parent",
        ]
        self.proc: subprocess.Popen | None = None
        self.stopping = threading.Event()
        self._lock = threading.Lock()
        self.starts = 0

    def run(self):
        delay = 1.0
        while not self.stopping.is_set():
            try:
                with self._lock:
                    if self.stopping.is_set():
                        break
                    self.proc = subprocess.Popen(self.cmd, start_new_session=True)
                    self.starts += 1
                t0 = time.monotonic()
                code = self.proc.wait()
            except Exception as exc:  # e.g. the interpreter or a fork failed: try again
                log.error("cannot start the embedded worker (%s); retrying in %.0f s", exc, delay)
                self.stopping.wait(delay)
                delay = min(60.0, delay * 2)
                continue
            if not self.stopping.is_set():
                log.warning("embedded worker exited with %s; restarting", code)
                if time.monotonic() - t0 > 60.0:
                    delay = 1.0
                self.stopping.wait(delay)
                delay = min(60.0, delay * 2)

    def signal_worker(self) -> None:
        """SIGTERM to the worker (a second one skips its grace period)."""
        with self._lock:
            proc = self.proc
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)

    def stop(self, grace_s: float, hurry: threading.Event | None = None):
        """Stop the worker: SIGTERM, then wait for it; ``hurry`` (set by a second signal to
        ``serve``) sends the second SIGTERM. Killed only if it overruns its grace period."""
        self.stopping.set()
        with self._lock:
            proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s + 5.0
        hurried = False
        while proc.poll() is None and time.monotonic() < deadline:
            if hurry is not None and hurry.is_set() and not hurried:
                hurried = True
                proc.send_signal(signal.SIGTERM)
                deadline = min(deadline, time.monotonic() + 10.0)
            try:
                proc.wait(0.1)
            except subprocess.TimeoutExpired:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _server_class(uvicorn, hurry: threading.Event):
    class Server(uvicorn.Server):
        """uvicorn's server without re-raising the signal after shutdown, so that ``serve``
        can stop its scheduler and worker and exit 0. A second signal sets ``hurry``."""

        def handle_exit(self, sig, frame):
            if self.should_exit:
                hurry.set()
            super().handle_exit(sig, frame)

        @contextlib.contextmanager
        def capture_signals(self):
            if threading.current_thread() is not threading.main_thread():
                yield
                return
            old = {s: signal.signal(s, self.handle_exit) for s in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for s, h in old.items():
                    signal.signal(s, h)

    return Server


def _run(args) -> int:
    import uvicorn

    from service import migrate
    from service.api.main import create_app
    from service.api.server import http_protocol
    from service.scheduler import run_scheduler
    from service.settings import get_settings

    from . import CliError

    if args.workers < 0:
        raise CliError("--workers must be >= 0")
    settings = get_settings()
    host = args.host or settings.host
    port = settings.port if args.port is None else args.port
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    if not args.no_migrate:
        migrate.upgrade(settings)
        log.info(
            "database at %s is at revision %s",
            settings.database_url,
            migrate.current_revision(settings),
        )

    supervisor = None
    if args.workers > 0:
        supervisor = _WorkerSupervisor(args.workers, args.log_level)
        supervisor.start()
    stop_sched = threading.Event()
    sched = None
    if not args.no_scheduler:
        sched = threading.Thread(
            target=run_scheduler,
            name="rotorphase-scheduler",
            kwargs=dict(settings=settings, stop=stop_sched, install_signals=False),
            daemon=True,
        )
        sched.start()

    config = uvicorn.Config(
        create_app(settings),
        host=host,
        port=port,
        log_level=args.log_level.lower(),
        access_log=False,
        timeout_graceful_shutdown=5,
        timeout_keep_alive=settings.keep_alive_s,
        http=http_protocol(settings.header_timeout_s),
    )
    hurry = threading.Event()
    server = _server_class(uvicorn, hurry)(config)
    try:
        server.run()  # returns on SIGINT / SIGTERM (uvicorn's handlers)
    finally:
        # from here on a further signal hurries the worker instead of killing serve (which
        # would orphan the worker and its jobs)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: hurry.set())
        t0 = time.monotonic()
        stop_sched.set()
        if sched is not None:
            sched.join(10)
        if supervisor is not None:
            supervisor.stop(settings.grace_s, hurry)
        log.info("stopped in %.1f s", time.monotonic() - t0)
    return 0


if __name__ == "__main__":
    from ._standalone import run

    sys.exit(run("serve", register))
