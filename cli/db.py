"""``rotorphase db upgrade|downgrade|current``: Alembic migrations of the service database."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "db",
        help="database migrations (upgrade, downgrade, current)",
        description="Migrate the database at ROTORPHASE_DATABASE_URL.",
    )
    dsub = p.add_subparsers(dest="db_command", required=True)
    up = dsub.add_parser("upgrade", help="upgrade to a revision (default head)")
    up.add_argument("revision", nargs="?", default="head")
    down = dsub.add_parser(
        "downgrade", help="downgrade to a revision (default -1; 'base' empties the database)"
    )
    down.add_argument("revision", nargs="?", default="-1")
    dsub.add_parser("current", help="print the database's revision and the head")
    p.set_defaults(handler=_run)


def _run(args) -> int:
    from service import migrate
    from service.db import sqlite_path
    from service.settings import get_settings

    if args.db_command == "current":
        path = sqlite_path(get_settings().database_url)
        if path is not None and not path.exists():  # reading must not create a database
            print(f"current: base (no database at {path})  head: {migrate.head_revision()}")
            return 0
    if args.db_command == "upgrade":
        migrate.upgrade(revision=args.revision)
    elif args.db_command == "downgrade":
        migrate.downgrade(revision=args.revision)
    cur, head = migrate.current_revision(), migrate.head_revision()
    print(
        f"current: {cur or 'base (empty)'}  head: {head}" + ("  (at head)" if cur == head else "")
    )
    return 0


if __name__ == "__main__":
    import sys

    from ._standalone import run

    sys.exit(run("db", register))
