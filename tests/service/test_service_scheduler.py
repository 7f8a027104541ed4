"""9. Schedules fire exactly once per due time with two scheduler processes; a schedule missed
while the service was down runs once on start. On SQLite and on PostgreSQL."""

from __future__ import annotations

import time
from datetime import UTC, datetime

from service_support import make_settings, spawn, stop, wait_for
from sqlalchemy import func, select

from service import crud
from service.db import session_scope
from service.models import Schedule, ScheduleRun, Sweep
from service.scheduler import tick

SWEEP = {
    "vehicles": [{"preset": "quadrotor"}],
    "flights": [{"mode": "hover"}],
    "targets": [{"named": "front"}],
    "optimizer": {"budget": 10},
}


def _add(settings, cron: str, next_run_at: float) -> int:
    with session_scope(settings, write=True) as s:
        sch = Schedule(name=cron, cron=cron, sweep=SWEEP, enabled=True, next_run_at=next_run_at)
        s.add(sch)
        s.flush()
        return sch.id


def _runs(settings, sid) -> list[ScheduleRun]:
    with session_scope(settings) as s:
        return list(
            s.scalars(
                select(ScheduleRun)
                .where(ScheduleRun.schedule_id == sid)
                .order_by(ScheduleRun.due_at)
            )
        )


def test_two_scheduler_processes_fire_each_due_time_once(tmp_path, database_url):
    settings = make_settings(tmp_path, database_url=database_url, scheduler_tick_s=0.05)
    now = time.time()
    every_second = _add(settings, "* * * * * *", crud.next_fire_s("* * * * * *", now + 1.5))
    missed = _add(settings, "0 * * * *", now - 3 * 86400)  # hourly, down for three days
    procs = [spawn(settings, "scheduler", log=tmp_path / f"s{i}.log") for i in range(2)]
    try:
        wait_for(lambda: len(_runs(settings, every_second)) >= 1, 30, 0.1, what="first run")
        time.sleep(3.5)
    finally:
        codes = [stop(p) for p in procs]
    assert codes == [0, 0]
    runs = _runs(settings, every_second)
    dues = [r.due_at for r in runs]
    assert len(runs) >= 3
    assert len(set(dues)) == len(dues)  # each due time fired once
    assert all(d == int(d) for d in dues)
    for r1, r2 in zip(runs, runs[1:], strict=False):
        # consecutive seconds, unless the scheduler was late (a loaded machine): the ticks
        # missed meanwhile are folded into the late run (missed runs run once)
        assert r2.due_at - r1.due_at == 1.0 or r1.started_at >= r1.due_at + 1.0
    assert all(r.sweep_id is not None and r.error is None for r in runs)
    assert len({r.claimed_by for r in runs}) >= 1
    m = _runs(settings, missed)
    assert len(m) == 1  # once, not once per missed hour
    with session_scope(settings) as s:
        sch = s.get(Schedule, missed)
        assert sch.next_run_at > time.time()
        assert datetime.fromtimestamp(sch.next_run_at, UTC).minute == 0
        n_sweeps = s.scalar(select(func.count()).select_from(Sweep))
    assert n_sweeps == len(runs) + 1


def test_tick_claims_a_due_run_once_even_when_called_twice_at_the_same_time(tmp_path, database_url):
    settings = make_settings(tmp_path, database_url=database_url)
    t0 = 1_800_000_000.0
    sid = _add(settings, "*/5 * * * *", t0)
    assert tick(settings, "a", now=t0 + 1) == 1
    assert tick(settings, "b", now=t0 + 1) == 0
    assert tick(settings, "b", now=t0 + 299) == 0
    assert tick(settings, "b", now=t0 + 300) == 1
    runs = _runs(settings, sid)
    assert [r.due_at for r in runs] == [t0, t0 + 300]
    assert [r.claimed_by for r in runs] == ["a", "b"]


def test_a_fired_schedule_starts_a_sweep_owned_by_the_schedules_owner(tmp_path):
    """A schedule's sweep and its child jobs belong to the principal that owns the schedule,
    so that key (and not others) sees what its schedule started."""
    from service.models import Job

    settings = make_settings(tmp_path)
    with session_scope(settings, write=True) as s:
        sch = Schedule(
            name="n", cron="0 * * * *", sweep=SWEEP, enabled=True, next_run_at=0.0, owner="alice"
        )
        s.add(sch)
        s.flush()
        sid = sch.id
    assert tick(settings, "test") == 1
    with session_scope(settings) as s:
        sweep = s.scalar(select(Sweep).where(Sweep.schedule_id == sid))
        kids = list(s.scalars(select(Job).where(Job.sweep_id == sweep.id)))
        assert sweep.owner == "alice" and kids and {k.owner for k in kids} == {"alice"}
