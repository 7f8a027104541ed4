"""``/healthz``, ``/readyz`` and ``/metrics`` (Prometheus text format)."""

from __future__ import annotations

from fastapi import APIRouter, Depends
from fastapi.responses import JSONResponse, PlainTextResponse
from sqlalchemy import case, func, select, text

from ... import migrate
from ...db import get_engine, storage_problem
from ...models import Job, JobStatus, Worker, now_s
from ..deps import ReadSession, SettingsDep, metrics_access

router = APIRouter(tags=["health"])

DURATION_BUCKETS_S = (0.1, 0.5, 1.0, 5.0, 10.0, 30.0, 60.0, 300.0, 1800.0)


@router.get("/healthz")
async def healthz() -> dict:
    """The process is alive (answered on the event loop: no thread, no database)."""
    return {"status": "ok"}


@router.get("/readyz", responses={503: {"description": "not ready (see checks)"}})
def readyz(session: ReadSession, settings: SettingsDep):
    """Ready: the database answers and is writable (the same file it opened), its migrations
    are at head, a worker heartbeat is recent."""
    checks: dict[str, dict] = {}
    try:
        session.execute(text("SELECT 1"))
        checks["database"] = {"ok": True}
    except Exception as exc:
        checks["database"] = {"ok": False, "error": f"{type(exc).__name__}: {exc}"[:300]}
    problem = storage_problem(get_engine(settings))
    checks["database_writable"] = {"ok": problem is None, **({"error": problem} if problem else {})}
    try:
        cur, head = migrate.current_revision(settings), migrate.head_revision(settings)
        checks["migrations"] = {"ok": cur == head, "current": cur, "head": head}
    except Exception as exc:
        checks["migrations"] = {"ok": False, "error": type(exc).__name__}
    try:
        last = session.scalar(
            select(func.max(Worker.last_seen_at)).where(Worker.state != "stopped")
        )
        age = None if last is None else now_s() - last
        checks["worker"] = {
            "ok": age is not None and age <= settings.worker_stale_s,
            "last_heartbeat_age_s": age,
        }
    except Exception as exc:
        checks["worker"] = {"ok": False, "error": type(exc).__name__}
    ok = all(c["ok"] for c in checks.values())
    return JSONResponse(
        {"status": "ready" if ok else "not ready", "checks": checks}, status_code=200 if ok else 503
    )


def _esc(v: str) -> str:
    return v.replace("\\", "\\\\").replace("\n", "\\n").replace('"', '\\"')


@router.get(
    "/metrics",
    response_class=PlainTextResponse,
    dependencies=[Depends(metrics_access)],
    responses={401: {"description": "keys are configured: the scrape key or an admin key"}},
)
def metrics(session: ReadSession, settings: SettingsDep) -> PlainTextResponse:
    """Queue depth by status, job durations (histogram) and failures, worker count."""
    lines = [
        "# HELP rotorphase_jobs Jobs in the queue table by status and kind.",
        "# TYPE rotorphase_jobs gauge",
    ]
    rows = session.execute(
        select(Job.status, Job.kind, func.count()).group_by(Job.status, Job.kind)
    ).all()
    for st, kind, n in rows:
        lines.append(f'rotorphase_jobs{{status="{_esc(st)}",kind="{_esc(kind)}"}} {n}')
    lines += [
        "# HELP rotorphase_queue_depth Jobs waiting to be claimed.",
        "# TYPE rotorphase_queue_depth gauge",
        f"rotorphase_queue_depth {sum(n for st, _, n in rows if st == 'queued')}",
    ]
    lines += [
        "# HELP rotorphase_job_failures_total Jobs that ended failed, by kind.",
        "# TYPE rotorphase_job_failures_total counter",
    ]
    kinds = sorted({k for _, k, _ in rows})
    for kind in kinds:
        n = sum(c for st, k, c in rows if st == JobStatus.FAILED and k == kind)
        lines.append(f'rotorphase_job_failures_total{{kind="{_esc(kind)}"}} {n}')
    lines += [
        "# HELP rotorphase_job_duration_seconds Wall time of finished jobs.",
        "# TYPE rotorphase_job_duration_seconds histogram",
    ]
    cols = [func.sum(case((Job.duration_s <= b, 1), else_=0)) for b in DURATION_BUCKETS_S]
    hist = session.execute(
        select(Job.kind, func.count(), func.coalesce(func.sum(Job.duration_s), 0.0), *cols)
        .where(Job.duration_s.is_not(None), Job.status.in_((JobStatus.SUCCEEDED, JobStatus.FAILED)))
        .group_by(Job.kind)
    ).all()
    for kind, n, total, *counts in hist:
        k = _esc(kind)
        for b, c in zip(DURATION_BUCKETS_S, counts, strict=False):
            lines.append(
                f'rotorphase_job_duration_seconds_bucket{{kind="{k}",le="{b:g}"}} {int(c or 0)}'
            )
        lines.append(f'rotorphase_job_duration_seconds_bucket{{kind="{k}",le="+Inf"}} {n}')
        lines.append(f'rotorphase_job_duration_seconds_sum{{kind="{k}"}} {float(total):.6f}')
        lines.append(f'rotorphase_job_duration_seconds_count{{kind="{k}"}} {n}')
    alive = session.scalar(
        select(func.count())
        .select_from(Worker)
        .where(Worker.state != "stopped", Worker.last_seen_at >= now_s() - settings.worker_stale_s)
    )
    lines += [
        "# HELP rotorphase_workers_alive Workers with a recent heartbeat.",
        "# TYPE rotorphase_workers_alive gauge",
        f"rotorphase_workers_alive {alive}",
    ]
    return PlainTextResponse(
        "\n".join(lines) + "\n", media_type="text/plain; version=0.0.4; charset=utf-8"
    )
