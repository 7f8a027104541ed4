"""The status read (``GET /v1/jobs/{id}``), the API's hottest path, as one SQL statement.

Dashboards poll it. Through the ORM one read cost 1.5 ms of CPU (session, unit of work, an
explicit ``BEGIN``/``ROLLBACK``, the row's JSON columns including the stored footprint);
this module runs one ``SELECT`` of the columns the status shows (not ``artifacts``), with the
sweep's and the parent's public ids joined in, on a pooled DBAPI connection of the same
engine (so the pool's storage checks still run: a replaced or deleted SQLite file is a
:class:`service.db.StorageFault`), and reads it into :func:`service.crud.job_out`.
"""

from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any

from sqlalchemy.engine import Engine

from . import crud
from .schemas.jobs import JobOut

#: (attribute of :class:`service.models.Job`, column of ``jobs``), in the SELECT's order.
_COLUMNS = (
    ("public_id", "public_id"),
    ("owner", "owner"),
    ("kind", "kind"),
    ("name", "name"),
    ("tags", "tags"),
    ("status", "status"),
    ("progress", "progress"),
    ("progress_message", "progress_message"),
    ("progress_rate", "progress_rate"),
    ("attempts", "attempts"),
    ("max_attempts", "max_attempts"),
    ("created_at", "created_at"),
    ("updated_at", "updated_at"),
    ("started_at", "started_at"),
    ("finished_at", "finished_at"),
    ("duration_s", "duration_s"),
    ("error", "error"),
    ("last_error", "last_error"),
    ("estimated_cost_s", "estimated_cost_s"),
    ("result", "result"),
    ("payload", "payload"),
    ("request_hash", "spec_hash"),
    ("sweep_id", "sweep_id"),
    ("parent_id", "parent_id"),
)
_JSON = frozenset({"tags", "result", "payload"})
_SQL = (
    "SELECT "
    + ", ".join(f"j.{col}" for _, col in _COLUMNS)
    + ", s.public_id, p.public_id FROM jobs j"
    " LEFT JOIN sweeps s ON s.id = j.sweep_id"
    " LEFT JOIN jobs p ON p.id = j.parent_id"
    " WHERE j.public_id = {param}"
)


def _sql(engine: Engine) -> str:
    return _SQL.format(param="?" if engine.dialect.paramstyle == "qmark" else "%s")


def _json(value: Any) -> Any:
    # SQLite hands JSON columns back as text, psycopg as Python objects
    return json.loads(value) if isinstance(value, str | bytes) else value


def job_status(engine: Engine, public_id: str) -> tuple[JobOut, str] | None:
    """``(status document, owner)`` of the job with ``public_id``, or ``None``."""
    if "\x00" in public_id:  # no id holds one (PostgreSQL refuses it in a text parameter)
        return None
    conn = engine.raw_connection()
    try:
        cur = conn.cursor()
        try:
            cur.execute(_sql(engine), (public_id,))
            row = cur.fetchone()
        finally:
            cur.close()
    finally:
        conn.close()  # back to the pool (reset: rolled back)
    if row is None:
        return None
    attrs = {
        name: _json(v) if name in _JSON else v for (name, _), v in zip(_COLUMNS, row, strict=False)
    }
    sweep_pid, parent_pid = row[-2], row[-1]
    job = SimpleNamespace(
        **attrs,
        sweep=SimpleNamespace(public_id=sweep_pid) if sweep_pid else None,
        parent=SimpleNamespace(public_id=parent_pid) if parent_pid else None,
    )
    return crud.job_out(job), attrs["owner"]  # type: ignore[arg-type]  # duck-typed Job
