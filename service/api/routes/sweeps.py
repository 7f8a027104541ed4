"""``/v1/sweeps``: products of vehicles x flights x sectors."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Body, HTTPException, Path, Query, Response

from ... import crud
from ...models import Sweep
from ...schemas import SweepOut, SweepRequest
from ...schemas.sweeps import SweepList
from .. import examples
from ..deps import BODY_ERRORS, Auth, ReadSession, SettingsDep, WriteSession

router = APIRouter(prefix="/v1/sweeps", tags=["sweeps"], responses=BODY_ERRORS)


@router.post(
    "", status_code=202, response_model=SweepOut, dependencies=[Auth], responses={401: {}, 413: {}}
)
def create_sweep(
    body: Annotated[SweepRequest, Body(openapi_examples=examples.SWEEP)],
    response: Response,
    session: WriteSession,
    settings: SettingsDep,
) -> SweepOut:
    """Create one child optimisation job per (vehicle, flight, sector); cases with the same
    vehicle, flight and observers share their cached spectra."""
    sweep = crud.create_sweep(session, body, settings)
    session.flush()
    response.headers["Location"] = f"/v1/sweeps/{sweep.id}"
    return crud.sweep_out(session, sweep)


SweepId = Annotated[int, Path(ge=1, le=2**62)]


def _get(session, sweep_id: int) -> Sweep:
    sweep = session.get(Sweep, sweep_id)
    if sweep is None:
        raise HTTPException(404, f"sweep {sweep_id} not found")
    return sweep


@router.get("", response_model=SweepList)
def list_sweeps(
    session: ReadSession,
    schedule_id: Annotated[int | None, Query(ge=1, le=2**62)] = None,
    name: Annotated[str | None, Query(max_length=200)] = None,
    status: Annotated[
        Literal["queued", "running", "succeeded", "failed", "partial", "cancelled"] | None,
        Query(),
    ] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    cursor: Annotated[int | None, Query(ge=1, le=2**62)] = None,
) -> SweepList:
    """Sweeps, newest first, with their status and child counts; filters by schedule, name
    and status; ``next_cursor`` pages on."""
    items, nxt = crud.list_sweeps(session, schedule_id, name, status, limit, cursor)
    return SweepList(items=items, next_cursor=nxt)


@router.get("/{sweep_id}", response_model=SweepOut, responses={404: {}})
def get_sweep(sweep_id: SweepId, session: ReadSession) -> SweepOut:
    """The aggregate table in the form of the paper's Tables 4 and 6: one row per case
    (unsynchronised and optimised sector means, reduction, phases) and per-vehicle/flight
    averages."""
    return crud.sweep_out(session, _get(session, sweep_id))


@router.post(
    "/{sweep_id}/cancel", response_model=SweepOut, dependencies=[Auth], responses={401: {}, 404: {}}
)
def cancel_sweep(sweep_id: SweepId, session: WriteSession) -> SweepOut:
    """Cancel every unfinished case: queued ones end cancelled at once, running ones stop at
    their next progress point."""
    sweep = _get(session, sweep_id)
    crud.cancel_sweep(session, sweep)
    session.flush()
    return crud.sweep_out(session, sweep)
