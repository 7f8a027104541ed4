"""Database engine and sessions: SQLite in WAL mode with a busy timeout, or PostgreSQL.

``ROTORPHASE_DATABASE_URL`` picks the backend: ``sqlite:///path`` (the default, one host) or
``postgresql+psycopg://user:password@host:5432/db`` (psycopg 3; the ``postgres`` extra), for
API, workers and schedulers on several hosts. The code and the migrations are the same; the
queue picks each dialect's claim (:mod:`service.queue`).

SQLite:

The pysqlite driver's own transaction handling is switched off (``isolation_level=None``) and
SQLAlchemy emits ``BEGIN`` itself, so that a connection or session created with
``execution_options(sqlite_immediate=True)`` starts its transaction with ``BEGIN IMMEDIATE``
(takes the write lock up front: no lock-upgrade deadlocks between writers).
"""

from __future__ import annotations

import os
import threading
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import create_engine, event
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.orm import Session, sessionmaker

from .settings import Settings, get_settings

_lock = threading.Lock()
_engines: dict[tuple, Engine] = {}
_engines_pid = os.getpid()


def is_sqlite(url: str) -> bool:
    return make_url(url).get_backend_name() == "sqlite"


def _ensure_sqlite_dir(url: str) -> None:
    u = make_url(url)
    if u.get_backend_name() == "sqlite" and u.database and u.database != ":memory:":
        Path(u.database).expanduser().resolve().parent.mkdir(parents=True, exist_ok=True)


def make_engine(url: str, busy_timeout_ms: int = 10000) -> Engine:
    """A new engine for ``url``; SQLite gets WAL, the busy timeout and explicit BEGINs."""
    u = make_url(url)
    if u.get_backend_name() != "sqlite":
        return create_engine(url, pool_pre_ping=True)
    _ensure_sqlite_dir(url)
    engine = create_engine(
        url, connect_args={"timeout": busy_timeout_ms / 1000.0, "check_same_thread": False}
    )

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn, _record):
        dbapi_conn.isolation_level = None  # we emit BEGIN ourselves (see module docstring)
        cur = dbapi_conn.cursor()
        cur.execute(f"PRAGMA busy_timeout = {int(busy_timeout_ms)}")
        cur.execute("PRAGMA journal_mode = WAL")
        cur.execute("PRAGMA synchronous = NORMAL")
        cur.execute("PRAGMA foreign_keys = ON")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn):
        if conn.get_execution_options().get("sqlite_immediate"):
            conn.exec_driver_sql("BEGIN IMMEDIATE")
        else:
            conn.exec_driver_sql("BEGIN")

    return engine


def get_engine(settings: Settings | None = None) -> Engine:
    """The process-wide engine for the settings' URL (re-created after a fork)."""
    global _engines_pid
    settings = settings or get_settings()
    key = (settings.database_url, settings.busy_timeout_ms)
    with _lock:
        if os.getpid() != _engines_pid:
            # forked: drop (without closing) the parent's pooled connections, keep the engines
            # and their compiled-statement caches (SQLAlchemy's recipe for fork)
            for eng in _engines.values():
                eng.dispose(close=False)
            _engines_pid = os.getpid()
        eng = _engines.get(key)
        if eng is None:
            eng = _engines[key] = make_engine(*key)
        return eng


def dispose_engines() -> None:
    """Close every pooled connection of this process's engines."""
    with _lock:
        for eng in _engines.values():
            eng.dispose()
        _engines.clear()


@contextmanager
def session_scope(settings: Settings | None = None, *, write: bool = False):
    """A session in one transaction, committed on success and rolled back on error.

    ``write=True`` starts the transaction with ``BEGIN IMMEDIATE``.
    """
    eng = get_engine(settings)
    if write:
        eng = eng.execution_options(sqlite_immediate=True)
    with Session(eng, expire_on_commit=False) as session:
        with session.begin():
            yield session


def sessionmaker_for(settings: Settings | None = None, *, write: bool = False) -> sessionmaker:
    eng = get_engine(settings)
    if write:
        eng = eng.execution_options(sqlite_immediate=True)
    return sessionmaker(eng, expire_on_commit=False)


class Listener:
    """``LISTEN channel`` on a dedicated autocommit connection (PostgreSQL only): idle workers
    wait on :meth:`fileno` and :meth:`drain` the notifications; polling stays the fallback."""

    def __init__(self, url: str, channel: str):
        import psycopg

        u = make_url(url).set(drivername="postgresql")
        self.conn = psycopg.connect(u.render_as_string(hide_password=False), autocommit=True)
        self.conn.execute(f"LISTEN {channel}")

    def fileno(self) -> int:
        return self.conn.fileno()

    def drain(self) -> int:
        """Consume the pending notifications; returns how many there were."""
        return sum(1 for _ in self.conn.notifies(timeout=0))

    def close(self) -> None:
        self.conn.close()


def listener_for(settings: Settings, channel: str) -> Listener | None:
    """A :class:`Listener` on PostgreSQL, ``None`` on SQLite (or when it cannot connect)."""
    if make_url(settings.database_url).get_backend_name() != "postgresql":
        return None
    try:
        return Listener(settings.database_url, channel)
    except Exception as exc:  # polling still works
        import logging

        logging.getLogger("rotorphase.db").warning("LISTEN unavailable (%s); polling", exc)
        return None
