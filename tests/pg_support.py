"""A real PostgreSQL server for the tests, and one throwaway database per test.

The server, in this order: ``ROTORPHASE_TEST_POSTGRES_URL`` when set (CI sets it); the server
on 127.0.0.1:5432 (trust auth, database ``test``, user ``postgres``) when it answers; a
throwaway cluster made with ``initdb``/``pg_ctl`` under a temporary directory (stopped at the
end of the run); otherwise the PostgreSQL tests skip, saying why.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import uuid
from pathlib import Path

from sqlalchemy.engine import make_url

DEFAULT_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/test"


def _connect(url: str):
    import psycopg

    u = make_url(url).set(drivername="postgresql")
    return psycopg.connect(
        u.render_as_string(hide_password=False), autocommit=True, connect_timeout=3
    )


def _answers(url: str) -> str | None:
    """None when ``url`` accepts a connection, else the error."""
    try:
        _connect(url).close()
        return None
    except Exception as exc:
        return f"{type(exc).__name__}: {str(exc).strip()[:200]}"


def _pg_bin(name: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    for d in sorted(Path("/usr/lib/postgresql").glob("*/bin"), reverse=True):
        if (d / name).exists():
            return str(d / name)
    return None


class Server:
    """The server the tests use: ``admin_url`` (a database to connect to for CREATE DATABASE),
    or ``skip_reason``."""

    def __init__(self):
        self.admin_url: str | None = None
        self.skip_reason = ""
        self._cluster: Path | None = None
        self._pg_ctl: str | None = None
        try:
            import psycopg  # noqa: F401
        except ImportError:
            self.skip_reason = "psycopg is not installed (pip install -e '.[postgres]')"
            return
        env_url = os.environ.get("ROTORPHASE_TEST_POSTGRES_URL")
        if env_url:
            err = _answers(env_url)
            if err:  # set but unreachable: fail loudly rather than skip (CI must run these)
                raise RuntimeError(f"ROTORPHASE_TEST_POSTGRES_URL={env_url} does not answer: {err}")
            self.admin_url = env_url
            return
        err = _answers(DEFAULT_URL)
        if err is None:
            self.admin_url = DEFAULT_URL
            return
        self._start_cluster(err)

    def _start_cluster(self, why_not_default: str) -> None:
        initdb, pg_ctl = _pg_bin("initdb"), _pg_bin("pg_ctl")
        if not (initdb and pg_ctl):
            self.skip_reason = (
                f"no PostgreSQL: 127.0.0.1:5432 does not answer ({why_not_default}) and "
                "initdb/pg_ctl are not installed"
            )
            return
        root = Path(tempfile.mkdtemp(prefix="rotorphase-pg-"))
        data = root / "data"
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        run_as = []
        if os.geteuid() == 0:  # initdb refuses to run as root
            run_as = ["runuser", "-u", "postgres", "--"] if shutil.which("runuser") else []
            shutil.chown(root, "postgres")
        try:
            subprocess.run(
                [*run_as, initdb, "-D", str(data), "-U", "postgres", "--auth=trust", "-E", "UTF8"],
                check=True,
                capture_output=True,
            )
            subprocess.run(
                [
                    *run_as,
                    pg_ctl,
                    "-D",
                    str(data),
                    "-l",
                    str(root / "log"),
                    "-o",
                    f"-h 127.0.0.1 -p {port} -k {root}",
                    "-w",
                    "start",
                ],
                check=True,
                capture_output=True,
            )
        except (subprocess.CalledProcessError, OSError, KeyError, LookupError) as exc:
            self.skip_reason = f"could not start a throwaway PostgreSQL cluster: {exc}"
            return
        self._cluster, self._pg_ctl, self._run_as = data, pg_ctl, run_as
        self.admin_url = f"postgresql+psycopg://postgres@127.0.0.1:{port}/postgres"

    def create_database(self) -> str:
        """A new empty database; returns its URL."""
        name = f"rotorphase_test_{uuid.uuid4().hex[:12]}"
        with _connect(self.admin_url) as c:
            c.execute(f'CREATE DATABASE "{name}"')
        return make_url(self.admin_url).set(database=name).render_as_string(hide_password=False)

    def drop_database(self, url: str) -> None:
        name = make_url(url).database
        with _connect(self.admin_url) as c:
            c.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')

    def close(self) -> None:
        if self._cluster is not None:
            subprocess.run(
                [*self._run_as, self._pg_ctl, "-D", str(self._cluster), "-m", "immediate", "stop"],
                capture_output=True,
            )
            shutil.rmtree(self._cluster.parent, ignore_errors=True)
            self._cluster = None
