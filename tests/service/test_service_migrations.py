"""8. Migrations: empty -> head -> base -> head on a real SQLite file and on a real PostgreSQL
database (the same migrations), the ORM metadata and the migrations agree (alembic check), and
the ``db`` command reports the revision."""

from __future__ import annotations

import sqlite3
import subprocess

from service_support import PY, REPO, env_for
from sqlalchemy import inspect

from service import migrate
from service.db import dispose_engines, get_engine
from service.models import Base
from service.settings import Settings, set_settings


def _tables(s: Settings) -> set[str]:
    return set(inspect(get_engine(s)).get_table_names())


def test_upgrade_downgrade_upgrade_and_check(database_url):
    s = Settings(database_url=database_url)
    set_settings(s)
    dispose_engines()
    assert migrate.current_revision(s) is None
    migrate.upgrade(s)
    assert migrate.at_head(s)
    assert set(Base.metadata.tables) <= _tables(s)
    migrate.check(s)  # raises if autogenerate would find a difference
    migrate.downgrade(s, "base")
    assert migrate.current_revision(s) is None
    dispose_engines()
    assert _tables(s) <= {"alembic_version"}
    migrate.upgrade(s)
    assert migrate.at_head(s)
    migrate.check(s)
    cols = {c["name"] for c in inspect(get_engine(s)).get_columns("jobs")}
    assert {"lease_token", "lease_expires_at", "attempts", "max_attempts"} <= cols
    if database_url.startswith("sqlite"):
        with sqlite3.connect(database_url.removeprefix("sqlite:///")) as c:
            assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    else:
        with get_engine(s).connect() as c:  # UNIX seconds need double precision
            kind = c.exec_driver_sql(
                "SELECT data_type FROM information_schema.columns "
                "WHERE table_name = 'jobs' AND column_name = 'lease_expires_at'"
            ).scalar()
        assert kind == "double precision"
    dispose_engines()


def test_db_command_upgrade_current_downgrade(database_url):
    s = Settings(database_url=database_url)
    env = env_for(s)

    def db(*args):
        return subprocess.run(
            [PY, "-m", "cli", "db", *args],
            env=env,
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
        )

    r = db("current")
    assert r.returncode == 0 and "current: base" in r.stdout
    r = db("upgrade")
    assert r.returncode == 0 and "(at head)" in r.stdout
    r = db("downgrade", "base")
    assert r.returncode == 0 and "current: base" in r.stdout
