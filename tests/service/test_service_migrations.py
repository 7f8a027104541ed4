"""8. Migrations: empty -> head -> base -> head on a real SQLite file, the ORM metadata and
the migrations agree (alembic check), and the ``db`` command reports the revision."""

from __future__ import annotations

import sqlite3
import subprocess

from service_support import PY, REPO, env_for
from sqlalchemy import inspect

from service import migrate
from service.db import dispose_engines, get_engine
from service.models import Base
from service.settings import Settings, set_settings


def _tables(path) -> set[str]:
    with sqlite3.connect(path) as c:
        return {r[0] for r in c.execute("SELECT name FROM sqlite_master WHERE type='table'")}


def test_upgrade_downgrade_upgrade_and_check(tmp_path):
    db = tmp_path / "m.db"
    s = Settings(database_url=f"sqlite:///{db}")
    set_settings(s)
    dispose_engines()
    assert migrate.current_revision(s) is None
    migrate.upgrade(s)
    assert migrate.at_head(s)
    assert set(Base.metadata.tables) <= _tables(db)
    migrate.check(s)  # raises if autogenerate would find a difference
    migrate.downgrade(s, "base")
    assert migrate.current_revision(s) is None
    assert _tables(db) <= {"alembic_version"}
    migrate.upgrade(s)
    assert migrate.at_head(s)
    migrate.check(s)
    cols = {c["name"] for c in inspect(get_engine(s)).get_columns("jobs")}
    assert {"lease_token", "lease_expires_at", "attempts", "max_attempts"} <= cols
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    dispose_engines()


def test_db_command_upgrade_current_downgrade(tmp_path):
    s = Settings(database_url=f"sqlite:///{tmp_path / 'cli.db'}")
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
