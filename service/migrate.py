"""Alembic migrations driven from Python (``rotorphase db ...``, ``rotorphase serve``)."""

from __future__ import annotations

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory

from .db import get_engine
from .settings import Settings, get_settings


def alembic_config(settings: Settings | None = None) -> Config:
    """An Alembic config for the settings' database and migrations directory."""
    settings = settings or get_settings()
    cfg = Config()
    cfg.set_main_option("script_location", settings.migrations_dir)
    cfg.set_main_option("sqlalchemy.url", settings.database_url.replace("%", "%%"))
    cfg.attributes["configure_logging"] = False
    return cfg


def upgrade(settings: Settings | None = None, revision: str = "head") -> None:
    command.upgrade(alembic_config(settings), revision)


def downgrade(settings: Settings | None = None, revision: str = "-1") -> None:
    command.downgrade(alembic_config(settings), revision)


def head_revision(settings: Settings | None = None) -> str | None:
    return ScriptDirectory.from_config(alembic_config(settings)).get_current_head()


def current_revision(settings: Settings | None = None) -> str | None:
    """The database's revision (``None`` for an empty database)."""
    with get_engine(settings).connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def at_head(settings: Settings | None = None) -> bool:
    return current_revision(settings) == head_revision(settings)


def check(settings: Settings | None = None) -> None:
    """Alembic's ``check``: raises if the ORM metadata and the migrations disagree."""
    command.check(alembic_config(settings))
