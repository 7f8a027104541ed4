"""Job responses."""

from __future__ import annotations

from datetime import UTC, datetime

from pydantic import Field

from .common import ResponseModel


def iso(t: float | None) -> str | None:
    return None if t is None else datetime.fromtimestamp(t, UTC).isoformat()


class ProgressOut(ResponseModel):
    fraction: float = Field(description="0..1")
    message: str = ""
    eta_s: float | None = Field(
        None, description="estimated seconds to completion, from the measured progress rate"
    )


class JobLinks(ResponseModel):
    self: str
    result: str
    events: str
    cancel: str
    footprint_png: str | None = None
    footprint_json: str | None = None
    verification: str | None = None
    sweep: str | None = None
    parent: str | None = None


class JobOut(ResponseModel):
    """A job's status (``GET /v1/jobs/{id}``)."""

    id: int
    kind: str
    status: str = Field(
        description="queued | running | succeeded | failed | cancelling | cancelled"
    )
    progress: ProgressOut
    attempts: int
    max_attempts: int
    created_at: str
    updated_at: str
    started_at: str | None = None
    finished_at: str | None = None
    duration_s: float | None = None
    error: str | None = None
    last_error: str | None = Field(
        None, description="the last attempt's error, an infrastructure error included"
    )
    estimated_cost_s: float | None = Field(
        None, description="admission estimate of the run time [s] (rough)"
    )
    result: dict | None = Field(None, description="result summary (the CLI's row keys)")
    spec_hash: str | None = None
    sweep_id: int | None = None
    parent_id: int | None = None
    links: JobLinks


class JobList(ResponseModel):
    items: list[JobOut]
    next_cursor: str | None = Field(None, description="pass as ?cursor= for the next page")


class ResultOut(ResponseModel):
    """``GET /v1/jobs/{id}/result``: the full result of a succeeded job."""

    job_id: int
    kind: str
    result: dict
    verification: dict | None = Field(None, description="latest succeeded verification")
