"""SQLAlchemy 2.0 ORM models: the job queue, its events, sweeps, schedules and workers.

Times are UNIX seconds (float, UTC) so that lease arithmetic stays exact in SQL; the API turns
them into ISO 8601 strings.
"""

from __future__ import annotations

import base64
import enum
import secrets
import time

from sqlalchemy import (
    JSON,
    Boolean,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


#: Job states. ``queued -> running -> succeeded | failed | cancelled``; ``running ->
#: cancelling -> cancelled``; an expired lease sends ``running`` back to ``queued``.
class JobStatus(enum.StrEnum):
    """A job's state; stored as its string value."""

    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLING = "cancelling"
    CANCELLED = "cancelled"


JOB_STATUSES = tuple(JobStatus)
TERMINAL_STATUSES = (JobStatus.SUCCEEDED, JobStatus.FAILED, JobStatus.CANCELLED)
ACTIVE_STATUSES = (JobStatus.RUNNING, JobStatus.CANCELLING)


def now_s() -> float:
    return time.time()


def new_public_id(prefix: str) -> str:
    """An opaque id for URLs (``job_``, ``swp_``, ``sch_`` + 128 random bits, base32):
    ids cannot be enumerated; the integer primary keys stay internal."""
    raw = base64.b32encode(secrets.token_bytes(16)).decode().rstrip("=").lower()
    return f"{prefix}_{raw}"


def _public(prefix: str):
    return mapped_column(
        String(40), unique=True, nullable=False, default=lambda: new_public_id(prefix)
    )


def _owner():
    return mapped_column(String(100), nullable=False, default="", index=True)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)


class Sweep(Base):
    """A product of vehicles x flights x targets; one child job per case."""

    __tablename__ = "sweeps"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    public_id: Mapped[str] = _public("swp")
    owner: Mapped[str] = _owner()
    created_at: Mapped[float] = mapped_column(Float, default=now_s)
    spec: Mapped[dict] = mapped_column(JSON)
    n_cases: Mapped[int] = mapped_column(Integer, default=0)
    schedule_id: Mapped[int | None] = mapped_column(
        ForeignKey("schedules.id", ondelete="SET NULL"), nullable=True, index=True
    )
    schedule: Mapped[Schedule | None] = relationship("Schedule", lazy="select")


class Job(Base):
    """One unit of work; the table is the queue (see :mod:`service.queue`)."""

    __tablename__ = "jobs"
    __table_args__ = (
        Index("ix_jobs_status_id", "status", "id"),
        UniqueConstraint("owner", "idempotency_key", name="uq_jobs_owner_idempotency_key"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    public_id: Mapped[str] = _public("job")
    owner: Mapped[str] = _owner()
    kind: Mapped[str] = mapped_column(String(64), index=True)
    status: Mapped[str] = mapped_column(String(16), default=JobStatus.QUEUED.value)
    payload: Mapped[dict] = mapped_column(JSON)
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    artifacts: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    last_error: Mapped[str | None] = mapped_column(Text, nullable=True)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    progress_message: Mapped[str] = mapped_column(String(500), default="")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    lease_owner: Mapped[str | None] = mapped_column(String(200), nullable=True)
    lease_token: Mapped[str | None] = mapped_column(String(64), nullable=True)
    lease_expires_at: Mapped[float | None] = mapped_column(Float, nullable=True, index=True)
    name: Mapped[str | None] = mapped_column(String(200), nullable=True, index=True)
    tags: Mapped[list | None] = mapped_column(JSON, nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now_s, index=True)
    updated_at: Mapped[float] = mapped_column(Float, default=now_s)
    started_at: Mapped[float | None] = mapped_column(Float, nullable=True)
    finished_at: Mapped[float | None] = mapped_column(Float, nullable=True)
    duration_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    cancel_requested_at: Mapped[float | None] = mapped_column(Float, nullable=True)
    idempotency_key: Mapped[str | None] = mapped_column(String(200), nullable=True)
    #: ``request_hash`` (SHA-256 of the explicit request); the column keeps its first name
    request_hash: Mapped[str | None] = mapped_column("spec_hash", String(64), nullable=True)
    sweep_id: Mapped[int | None] = mapped_column(
        ForeignKey("sweeps.id", ondelete="SET NULL"), nullable=True, index=True
    )
    parent_id: Mapped[int | None] = mapped_column(
        ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True, index=True
    )
    #: admission estimate of the job's run time [s]
    estimated_cost_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    #: measured progress rate [fraction/s], smoothed over the progress reports (the ETA)
    progress_rate: Mapped[float | None] = mapped_column(Float, nullable=True)
    #: a requeued job is not claimed before this time (backoff after infrastructure errors)
    run_after: Mapped[float | None] = mapped_column(Float, nullable=True)
    #: infrastructure errors (database or disk) met by this job; they cost no attempt
    infra_errors: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    sweep: Mapped[Sweep | None] = relationship(Sweep, lazy="select")
    parent: Mapped[Job | None] = relationship("Job", remote_side=[id], lazy="select")


class JobEvent(Base):
    """Status and progress history of a job; the ids are the SSE event ids."""

    __tablename__ = "job_events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    at: Mapped[float] = mapped_column(Float, default=now_s)
    status: Mapped[str] = mapped_column(String(16))
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(String(500), default="")


class Schedule(Base):
    """A cron expression and the sweep it starts."""

    __tablename__ = "schedules"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    public_id: Mapped[str] = _public("sch")
    owner: Mapped[str] = _owner()
    name: Mapped[str] = mapped_column(String(200))
    cron: Mapped[str] = mapped_column(String(200))
    timezone: Mapped[str] = mapped_column(String(64), default="UTC", server_default="UTC")
    sweep: Mapped[dict] = mapped_column(JSON)
    enabled: Mapped[bool] = mapped_column(Boolean, default=True)
    next_run_at: Mapped[float] = mapped_column(Float, index=True)
    last_run_at: Mapped[float | None] = mapped_column(Float, nullable=True)
    created_at: Mapped[float] = mapped_column(Float, default=now_s)
    updated_at: Mapped[float] = mapped_column(Float, default=now_s)


class ScheduleRun(Base):
    """One claimed due time of a schedule; the unique key makes a due time fire once."""

    __tablename__ = "schedule_runs"
    __table_args__ = (
        UniqueConstraint("schedule_id", "due_at", name="uq_schedule_runs_schedule_id_due_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    schedule_id: Mapped[int] = mapped_column(ForeignKey("schedules.id", ondelete="CASCADE"))
    due_at: Mapped[float] = mapped_column(Float)
    started_at: Mapped[float] = mapped_column(Float, default=now_s)
    claimed_by: Mapped[str] = mapped_column(String(200), default="")
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    sweep_id: Mapped[int | None] = mapped_column(
        ForeignKey("sweeps.id", ondelete="SET NULL"), nullable=True
    )
    sweep: Mapped[Sweep | None] = relationship(Sweep, lazy="select")


class Worker(Base):
    """A worker process's heartbeat (``/readyz`` wants a recent one)."""

    __tablename__ = "workers"

    id: Mapped[str] = mapped_column(String(200), primary_key=True)
    hostname: Mapped[str] = mapped_column(String(200), default="")
    pid: Mapped[int] = mapped_column(Integer, default=0)
    concurrency: Mapped[int] = mapped_column(Integer, default=1)
    running: Mapped[int] = mapped_column(Integer, default=0)
    state: Mapped[str] = mapped_column(String(16), default="running")
    started_at: Mapped[float] = mapped_column(Float, default=now_s)
    last_seen_at: Mapped[float] = mapped_column(Float, default=now_s)
