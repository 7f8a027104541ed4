"""``/v1/sweeps``: products of vehicles x flights x sectors."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Body, HTTPException, Path, Query, Request, Response
from sqlalchemy import select

from ... import crud
from ...models import Sweep
from ...schemas import SweepOut, SweepRequest
from ...schemas.sweeps import SweepList
from .. import examples
from ..deps import BODY_ERRORS, Auth, ReadSession, SettingsDep, Who, WriteSession, link_next

router = APIRouter(prefix="/v1/sweeps", tags=["sweeps"], responses=BODY_ERRORS)


@router.post(
    "", status_code=202, response_model=SweepOut, dependencies=[Auth], responses={401: {}, 413: {}}
)
def create_sweep(
    body: Annotated[SweepRequest, Body(openapi_examples=examples.SWEEP)],
    response: Response,
    session: WriteSession,
    settings: SettingsDep,
    who: Who,
) -> SweepOut:
    """Create one child optimisation job per (vehicle, flight, sector); cases with the same
    vehicle, flight and observers share their cached spectra."""
    sweep = crud.create_sweep(session, body, settings, owner=who.name)
    session.flush()
    response.headers["Location"] = f"/v1/sweeps/{sweep.public_id}"
    response.headers["Retry-After"] = str(settings.retry_after_s)
    return crud.sweep_out(session, sweep)


SweepId = Annotated[str, Path(min_length=1, max_length=64, description="opaque sweep id")]


def _get(session, sweep_id: str, who) -> Sweep:
    sweep = session.scalar(select(Sweep).where(Sweep.public_id == sweep_id))
    if sweep is None or not who.sees(sweep.owner):
        raise HTTPException(404, f"sweep {sweep_id} not found")
    return sweep


@router.get("", response_model=SweepList)
def list_sweeps(
    request: Request,
    response: Response,
    session: ReadSession,
    who: Who,
    schedule_id: Annotated[str | None, Query(max_length=64, description="a schedule's id")] = None,
    name: Annotated[str | None, Query(max_length=200)] = None,
    status: Annotated[
        Literal["queued", "running", "succeeded", "failed", "partial", "cancelled"] | None,
        Query(),
    ] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    cursor: Annotated[
        str | None, Query(min_length=1, max_length=64, description="next_cursor of a page")
    ] = None,
) -> dict:
    """Sweeps you can see, newest first: name, status, case count and the cases' status
    counts; filters by schedule, name and status (``next_cursor`` and a ``Link`` header for
    the next page)."""
    try:
        items, nxt = crud.list_sweeps(
            session,
            limit,
            cursor,
            owner=None if who.admin else who.name,
            schedule=schedule_id,
            name=name,
            status=status,
        )
    except ValueError:
        raise HTTPException(422, "unknown cursor") from None
    link_next(request, response, nxt)
    return {"items": items, "next_cursor": nxt}


@router.get(
    "/{sweep_id}/table.csv",
    response_class=Response,
    responses={404: {}, 200: {"content": {"text/csv": {}}}},
)
def sweep_table_csv(sweep_id: SweepId, session: ReadSession, who: Who):
    """The sweep's rows as CSV (the paper's Table 4/6 layout; phases as ``a;b;c`` deg)."""
    from studies.exports import sweep_csv

    out = crud.sweep_out(session, _get(session, sweep_id, who))
    return Response(
        sweep_csv([r.model_dump() for r in out.rows]),
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="sweep-{sweep_id}.csv"'},
    )


@router.get("/{sweep_id}", response_model=SweepOut, responses={404: {}})
def get_sweep(sweep_id: SweepId, session: ReadSession, who: Who) -> SweepOut:
    """The aggregate table in the form of the paper's Tables 4 and 6: one row per case
    (unsynchronised and optimised sector means, reduction, phases) and per-vehicle/flight
    averages."""
    return crud.sweep_out(session, _get(session, sweep_id, who))


@router.post(
    "/{sweep_id}/cancel", response_model=SweepOut, dependencies=[Auth], responses={401: {}, 404: {}}
)
def cancel_sweep(sweep_id: SweepId, session: WriteSession, who: Who) -> SweepOut:
    """Cancel every unfinished case: queued ones end cancelled at once, running ones stop at
    their next progress point."""
    sweep = _get(session, sweep_id, who)
    crud.cancel_sweep(session, sweep)
    session.flush()
    return crud.sweep_out(session, sweep)
