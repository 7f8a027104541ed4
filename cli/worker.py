"""``rotorphase worker [--concurrency N]``: run queued jobs, each in a child process."""

from __future__ import annotations

import logging


def register(sub) -> None:
    p = sub.add_parser(
        "worker",
        help="run queued jobs (each in a child process)",
        description="Claim jobs from the database queue and run them; SIGTERM "
        "finishes running jobs within ROTORPHASE_GRACE_S or releases "
        "them.",
    )
    p.add_argument(
        "--concurrency",
        type=int,
        default=1,
        help="jobs run in parallel, one child process each (default 1)",
    )
    p.add_argument(
        "--dask-address",
        default=None,
        metavar="tcp://HOST:8786",
        help="run the jobs' computations on this Dask scheduler "
        "(default: $ROTORPHASE_DASK_ADDRESS; empty: in each job's process)",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="health check: exit 0 if a worker on this host sent a heartbeat within "
        "ROTORPHASE_WORKER_STALE_S, else 1 (reads the database only)",
    )
    p.add_argument("--log-level", default="INFO", help="logging level (default INFO)")
    p.add_argument(
        "--exit-with-parent",
        action="store_true",
        help="stop gracefully when the parent process exits (used by serve)",
    )
    p.set_defaults(handler=_run)


def _run(args) -> int:
    from service.worker import run_worker

    from . import CliError

    if args.check:
        from service.settings import get_settings
        from service.worker import heartbeat_age_s

        age, stale = heartbeat_age_s(), get_settings().worker_stale_s
        ok = age is not None and age <= stale
        print(
            "no worker heartbeat on this host"
            if age is None
            else f"last heartbeat {age:.1f} s ago (stale after {stale:g} s)"
        )
        return 0 if ok else 1
    if args.concurrency < 1:
        raise CliError("--concurrency must be >= 1")
    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    settings = None
    if args.dask_address is not None:
        from service.settings import get_settings

        settings = get_settings().model_copy(update={"dask_address": args.dask_address})
    run_worker(settings, concurrency=args.concurrency, exit_with_parent=args.exit_with_parent)
    return 0


if __name__ == "__main__":
    import sys

    from ._standalone import run

    sys.exit(run("worker", register))
