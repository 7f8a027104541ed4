"""``rotorphase scheduler``: start due schedules' sweeps (safe with several replicas)."""

from __future__ import annotations

import logging


def register(sub) -> None:
    p = sub.add_parser(
        "scheduler",
        help="start the sweeps of due schedules",
        description="Poll the schedules every ROTORPHASE_SCHEDULER_TICK_S and "
        "start each due sweep exactly once.",
    )
    p.add_argument("--log-level", default="INFO", help="logging level (default INFO)")
    p.set_defaults(handler=_run)


def _run(args) -> int:
    from service.scheduler import run_scheduler

    logging.basicConfig(
        level=args.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    run_scheduler()
    return 0


if __name__ == "__main__":
    import sys

    from ._standalone import run

    sys.exit(run("scheduler", register))
