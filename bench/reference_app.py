"""The benchmark's reference: a bare FastAPI app that stores one row per POST and reads one row
per GET, on the same database as the service (SQLite in WAL mode, or PostgreSQL).

It is the ceiling of the machine for bench_service.py: the same uvicorn (one process,
httptools, no access log), the same load generator, the same database, no validation, no
queue. ``REFERENCE_DATABASE_URL`` names the database; ``uvicorn --app-dir bench
reference_app:app`` runs it.
"""

from __future__ import annotations

import json
import os
import secrets
import time

from fastapi import FastAPI, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from sqlalchemy import (
    Column,
    Float,
    Integer,
    MetaData,
    String,
    Table,
    Text,
    create_engine,
    event,
    insert,
    select,
)

url = os.environ["REFERENCE_DATABASE_URL"]
if url.startswith("sqlite"):
    engine = create_engine(url, connect_args={"timeout": 10.0, "check_same_thread": False})

    @event.listens_for(engine, "connect")
    def _pragmas(dbapi_conn, _record):  # the service's own SQLite settings
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode = WAL")
        cur.execute("PRAGMA synchronous = NORMAL")
        cur.close()

else:
    engine = create_engine(url)

meta = MetaData()
rows = Table(
    "reference_rows",
    meta,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("public_id", String(40), unique=True, nullable=False),
    Column("status", String(16), nullable=False),
    Column("body", Text, nullable=False),
    Column("created_at", Float, nullable=False),
)
meta.create_all(engine)
app = FastAPI()


@app.post("/v1/optimizations", status_code=202)
async def submit(request: Request) -> dict:
    body = await request.json()
    public_id = "ref_" + secrets.token_hex(12)

    def store() -> None:
        with engine.begin() as c:
            c.execute(
                insert(rows).values(
                    public_id=public_id,
                    status="queued",
                    body=json.dumps(body),
                    created_at=time.time(),
                )
            )

    await run_in_threadpool(store)
    return {"id": public_id, "status": "queued"}


@app.get("/v1/jobs/{job_id}")
def get_row(job_id: str) -> dict:
    with engine.connect() as c:
        row = c.execute(select(rows).where(rows.c.public_id == job_id)).first()
    if row is None:
        raise HTTPException(404, "not found")
    return {"id": row.public_id, "status": row.status, "created_at": row.created_at}


@app.get("/healthz")
async def healthz() -> dict:
    return {"status": "ok"}
