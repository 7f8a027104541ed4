"""``/v1/jobs``: status, listing, results, footprints, events, cancellation, verification."""

from __future__ import annotations

import asyncio
import json
from typing import Annotated, Literal

import anyio
from fastapi import APIRouter, Body, Header, HTTPException, Path, Query, Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.responses import StreamingResponse
from sqlalchemy import select
from sqlalchemy.orm import Session

from ... import crud, queue
from ...db import get_engine
from ...models import TERMINAL_STATUSES, Job, JobEvent, JobStatus
from ...schemas import JobList, JobOut, ResultOut, VerificationRequest
from ...schemas.case import OptimizationRequest, check_simulation_cost
from ...schemas.common import LimitError, stored_payload
from .. import examples
from ..deps import BODY_ERRORS, Auth, ReadSession, SettingsDep, WriteSession

router = APIRouter(prefix="/v1/jobs", tags=["jobs"], responses=BODY_ERRORS)

JobId = Annotated[int, Path(ge=1, le=2**62, description="job id")]
NOT_FOUND = {404: {"description": "no such job"}}


def _get(session: Session, job_id: int) -> Job:
    job = session.get(Job, job_id)
    if job is None:
        raise HTTPException(404, f"job {job_id} not found")
    return job


def _pace(response: Response, job: Job, settings) -> None:
    if job.status not in TERMINAL_STATUSES:
        response.headers["Retry-After"] = str(settings.retry_after_s)


@router.get("", response_model=JobList)
def list_jobs(
    session: ReadSession,
    status: Annotated[JobStatus | None, Query()] = None,
    kind: Annotated[str | None, Query(max_length=64)] = None,
    sweep_id: Annotated[int | None, Query(ge=1, le=2**62)] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    cursor: Annotated[str | None, Query(max_length=64)] = None,
) -> JobList:
    """Jobs, newest first, with cursor pagination (``next_cursor``)."""
    after = None
    if cursor:
        try:
            after = crud.decode_cursor(cursor)
        except ValueError:
            raise RequestValidationError(
                [
                    {
                        "type": "value_error",
                        "loc": ("query", "cursor"),
                        "msg": "malformed cursor",
                        "input": cursor,
                    }
                ]
            ) from None
    rows, nxt = crud.list_jobs(session, status, kind, sweep_id, limit, after)
    return JobList(items=[crud.job_out(j) for j in rows], next_cursor=nxt)


@router.get("/{job_id}", response_model=JobOut, responses=NOT_FOUND)
async def get_job(job_id: JobId, settings: SettingsDep) -> JobOut:
    """A job's status, progress (fraction, message, ETA), attempts, error, summary, links.

    While the job is unfinished, ``Retry-After`` paces polling clients.
    """

    def work():
        with Session(get_engine(settings)) as session:
            return crud.job_out(_get(session, job_id))

    out = await anyio.to_thread.run_sync(work)
    headers = (
        {} if out.status in TERMINAL_STATUSES else {"Retry-After": str(settings.retry_after_s)}
    )
    return Response(out.model_dump_json(), media_type="application/json", headers=headers)


@router.get(
    "/{job_id}/result",
    response_model=ResultOut,
    responses={**NOT_FOUND, 409: {"description": "the job has not succeeded"}},
)
def get_result(
    job_id: JobId, response: Response, session: ReadSession, settings: SettingsDep
) -> ResultOut:
    """The full result: phases, sector means, reduction, history, engine version, spec hash."""
    job = _get(session, job_id)
    if job.status != JobStatus.SUCCEEDED or job.result is None:
        _pace(response, job, settings)
        raise HTTPException(
            409, f"job {job_id} is {job.status}; no result", headers=dict(response.headers)
        )
    return ResultOut(
        job_id=job.id,
        kind=job.kind,
        result=job.result,
        verification=crud.latest_verification(session, job),
    )


def _footprint(session: Session, job_id: int) -> dict:
    job = _get(session, job_id)
    fp = (job.artifacts or {}).get("footprint")
    if job.status != JobStatus.SUCCEEDED or fp is None:
        raise HTTPException(409, f"job {job_id} has no footprint (status {job.status})")
    return fp


Map = Annotated[
    Literal["synchronized", "unsynchronized", "difference"],
    Query(
        description="which map: the synchronised (optimised) SPL, the unsynchronised SPL, or "
        "synchronised minus unsynchronised"
    ),
]


@router.get(
    "/{job_id}/footprint.json",
    response_class=Response,
    responses={**NOT_FOUND, 409: {}, 200: {"content": {"application/json": {}}}},
)
async def footprint_json(job_id: JobId, request: Request) -> Response:
    """The footprint document, the same as ``rotorphase footprint --json`` writes: ``x_m``,
    ``y_m``, ``z_m``, ``spl_db[iy][ix]``, ``unsynchronized_spl_db``, ``sectors``, ``meta``."""
    settings = request.app.state.settings

    def load() -> bytes:
        with Session(get_engine(settings)) as s:
            return json.dumps(_footprint(s, job_id), allow_nan=False).encode()

    return Response(await anyio.to_thread.run_sync(load), media_type="application/json")


@router.get(
    "/{job_id}/footprint.png",
    response_class=Response,
    responses={**NOT_FOUND, 409: {}, 200: {"content": {"image/png": {}}}},
)
async def footprint_png(job_id: JobId, request: Request, map: Map = "synchronized"):
    """The footprint contour map as a PNG, the target sector outlined in red."""
    from studies.footprint import Footprint
    from studies.render import footprint_png as render

    settings = request.app.state.settings

    def load():
        with Session(get_engine(settings)) as s:
            return _footprint(s, job_id)

    fp = Footprint.from_json(await anyio.to_thread.run_sync(load))
    png = await anyio.to_thread.run_sync(lambda: render(fp, map, title=f"job {job_id}: {map}"))
    return Response(content=png, media_type="image/png")


@router.get(
    "/{job_id}/events",
    response_class=StreamingResponse,
    responses={**NOT_FOUND, 200: {"content": {"text/event-stream": {}}}},
)
async def job_events(
    job_id: JobId,
    request: Request,
    last_event_id: Annotated[str | None, Header(max_length=32)] = None,
):
    """Server-Sent Events (``event: status``) with status and progress; resumable with
    ``Last-Event-ID``. The stream ends after the job's terminal event."""
    settings = request.app.state.settings
    eng = get_engine(settings)
    try:
        after = max(0, int(last_event_id)) if last_event_id else 0
    except ValueError:
        after = 0

    def fetch(after_id):
        with Session(eng) as s:
            job = s.get(Job, job_id)
            if job is None:
                return None, []
            evs = list(
                s.scalars(
                    select(JobEvent)
                    .where(JobEvent.job_id == job_id, JobEvent.id > after_id)
                    .order_by(JobEvent.id)
                    .limit(500)
                )
            )
            return job.status, evs

    status, first = await anyio.to_thread.run_sync(fetch, after)
    if status is None:
        raise HTTPException(404, f"job {job_id} not found")

    async def stream():
        nonlocal after
        evs, st, idle = first, status, 0.0
        yield f"retry: {int(settings.sse_poll_s * 4000)}\n\n"
        while True:
            for e in evs:
                after = e.id
                data = json.dumps(
                    {
                        "job_id": job_id,
                        "status": e.status,
                        "progress": e.progress,
                        "message": e.message,
                        "at": e.at,
                    }
                )
                yield f"id: {e.id}\nevent: status\ndata: {data}\n\n"
            if st in TERMINAL_STATUSES and not evs:
                return
            if await request.is_disconnected():
                return
            await asyncio.sleep(settings.sse_poll_s)
            idle = idle + settings.sse_poll_s if not evs else 0.0
            if idle >= 15.0:
                idle = 0.0
                yield ": keep-alive\n\n"
            st, evs = await anyio.to_thread.run_sync(fetch, after)
            if st is None:
                return

    return StreamingResponse(
        stream(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )


@router.post(
    "/{job_id}/cancel", response_model=JobOut, dependencies=[Auth], responses={**NOT_FOUND, 401: {}}
)
def cancel_job(
    job_id: JobId, response: Response, session: WriteSession, settings: SettingsDep
) -> JobOut:
    """Cancel: a queued job ends ``cancelled`` at once; a running one turns ``cancelling``,
    stops at its next progress point and ends ``cancelled``. Finished jobs are unchanged."""
    job = _get(session, job_id)
    queue.request_cancel(session, job)
    session.flush()
    _pace(response, job, settings)
    return crud.job_out(job)


@router.post(
    "/{job_id}/verification",
    status_code=202,
    response_model=JobOut,
    dependencies=[Auth],
    responses={**NOT_FOUND, 401: {}, 409: {}},
)
def verify(
    job_id: JobId,
    response: Response,
    session: WriteSession,
    settings: SettingsDep,
    body: Annotated[
        VerificationRequest | None, Body(openapi_examples=examples.VERIFICATION)
    ] = None,
) -> JobOut:
    """Queue a verification of a succeeded optimisation (its phases and case).

    Runs the full-interaction model once the engine has it; until then the fast path, and the
    result's ``verified_model`` says which ran.
    """
    body = body or VerificationRequest()
    job = _get(session, job_id)
    if job.kind not in (crud.OPTIMIZATION, crud.SWEEP_CHILD):
        raise HTTPException(409, f"job {job_id} is a {job.kind} job, not an optimisation")
    with stored_payload():
        req = OptimizationRequest.model_validate(job.payload["request"])
    if body.phases_deg is not None and len(body.phases_deg) != req.n_rotors:
        raise RequestValidationError(
            [
                {
                    "type": "value_error",
                    "loc": ("body", "phases_deg"),
                    "input": body.phases_deg,
                    "msg": f"phase vector has {len(body.phases_deg)} entries, the vehicle has "
                    f"{req.n_rotors} rotors",
                }
            ]
        )
    cost_s = None
    if body.model == "full_interaction":
        try:
            cost_s = check_simulation_cost(body.simulation, req.flight.mode, req.n_rotors)
        except LimitError as exc:
            raise RequestValidationError(
                [
                    {
                        "type": "value_error",
                        "loc": ("body", "simulation"),
                        "input": body.simulation.model_dump(),
                        "msg": str(exc),
                    }
                ]
            ) from None
    if job.status != JobStatus.SUCCEEDED:
        raise HTTPException(409, f"job {job_id} is {job.status}; verify a succeeded optimisation")
    phases = body.phases_deg if body.phases_deg is not None else job.result["phases_deg"]
    v = crud.submit_verification(
        session,
        job,
        phases,
        body.model,
        settings,
        simulation=body.simulation.model_dump(exclude_none=True),
        estimated_cost_s=cost_s,
    )
    response.headers["Location"] = f"/v1/jobs/{v.id}"
    response.headers["Retry-After"] = str(settings.retry_after_s)
    return crud.job_out(v)
