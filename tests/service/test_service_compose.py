"""The deployment files (Docker cannot run here, so they are parsed): every compose service's
command exists in the CLI (rotorphase or dask) and parses, ports and volumes agree with the
settings, health checks do not depend on each other in a loop, the cluster profile (cluster.env)
points api, worker and scheduler at its postgres and dask-scheduler, and the Dockerfile installs
the package."""

from __future__ import annotations

import importlib
import re

import pytest
from service_support import REPO
from sqlalchemy.engine import make_url

from cli import COMMAND_MODULES, _Parser
from service.settings import Settings

yaml = pytest.importorskip("yaml")


def _parser_for(command: str):
    """A parser holding only the sub-command module that registers ``command``."""
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"cli.{name}")
        except ImportError:
            continue
        p = _Parser(prog="rotorphase")
        sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
        mod.register(sub)
        if command in sub.choices:
            return p
    raise AssertionError(f"no CLI module registers {command!r}")


def _compose():
    return yaml.safe_load((REPO / "docker-compose.yml").read_text())


def _interpolate(value: str, env: dict) -> str:
    """Compose's ``${VAR:-default}`` and ``${VAR}`` substitution."""

    def sub(m):
        name, default = m.group(1), m.group(3)
        got = env.get(name)
        return got if got else (default or "")

    return re.sub(r"\$\{([A-Z_]+)(:-([^}]*))?\}", sub, str(value))


def _env(svc, env: dict | None = None) -> dict:
    raw = svc.get("environment", {})
    if isinstance(raw, list):
        raw = dict(e.split("=", 1) for e in raw)
    return {k: _interpolate(v, env or {}) for k, v in raw.items()}


def _cluster_env() -> dict:
    lines = (REPO / "cluster.env").read_text().splitlines()
    return dict(ln.split("=", 1) for ln in lines if ln.strip() and not ln.startswith("#"))


APP = ("migrate", "api", "worker", "scheduler")
CLUSTER = {"postgres", "dask-scheduler", "dask-worker"}


def _parse_rotorphase(cmd):
    assert cmd[0] == "rotorphase", cmd
    args = _parser_for(cmd[1]).parse_args(cmd[1:])  # raises CliError on a bad option
    assert callable(args.handler)
    return args


def _parse_dask(cmd):
    """The ``dask scheduler|worker`` command line, parsed by distributed's own click CLI."""
    pytest.importorskip("distributed")
    from distributed.cli import dask_scheduler, dask_worker

    assert cmd[0] == "dask", cmd
    main = {"scheduler": dask_scheduler.main, "worker": dask_worker.main}[cmd[1]]
    return main.make_context(f"dask {cmd[1]}", list(cmd[2:])).params


def test_every_service_command_exists_in_the_cli():
    services = _compose()["services"]
    assert set(APP) | CLUSTER == set(services)
    for name in APP:
        _parse_rotorphase(services[name]["command"])
    assert services["worker"]["deploy"]["replicas"] >= 2  # scalable replicas
    assert services["dask-worker"]["deploy"]["replicas"] >= 2
    for name in ("dask-scheduler", "dask-worker"):
        _parse_dask(services[name]["command"])


def test_ports_volumes_and_database_agree_with_the_settings():
    doc = _compose()
    services = doc["services"]
    api = services["api"]
    api_args = _parser_for("serve").parse_args(api["command"][1:])
    host_port, container_port = api["ports"][0].rsplit(":", 2)[-2:]
    assert int(container_port) == api_args.port == Settings().port
    assert api["ports"][0].startswith("127.0.0.1:")  # loopback unless opened on purpose
    mounts = {}
    for name in ("api", "worker", "scheduler"):
        svc = services[name]
        vol, target = svc["volumes"][0].split(":")[:2]
        assert vol in doc["volumes"]
        mounts[name] = (vol, target)
        url = make_url(_env(svc)["ROTORPHASE_DATABASE_URL"])
        assert url.get_backend_name() == "sqlite"
        assert url.database.startswith(target + "/")  # the database is on the shared volume
        Settings(database_url=str(url))  # a valid setting
    assert len(set(mounts.values())) == 1  # one volume shared by all
    assert "8000/readyz" in " ".join(api["healthcheck"]["test"])
    for key in _env(api):
        assert key.removeprefix("ROTORPHASE_").lower() in Settings.model_fields, key
    assert _env(services["worker"])["ROTORPHASE_DASK_ADDRESS"] == ""  # local computations


def test_health_checks_have_no_cycle():
    """/readyz needs a worker heartbeat, so only the API's own check may ask for it: the
    worker checks its heartbeat in the database, the scheduler the database."""
    services = _compose()["services"]
    for name, svc in services.items():
        test = svc.get("healthcheck", {}).get("test")
        if name == "migrate":
            continue
        assert test and test[0] == "CMD", name
        if name != "api":
            assert "readyz" not in " ".join(test) and "api:" not in " ".join(test), name
    assert _parse_rotorphase(services["worker"]["healthcheck"]["test"][1:]).check is True
    assert _parse_rotorphase(services["scheduler"]["healthcheck"]["test"][1:]).db_command == (
        "current"
    )
    # the Dask checks probe each process's own /health on its own dashboard port
    for name in ("dask-scheduler", "dask-worker"):
        params = _parse_dask(services[name]["command"])
        port = params["dashboard_address"].rsplit(":", 1)[-1]
        assert f"127.0.0.1:{port}/health" in " ".join(services[name]["healthcheck"]["test"])


def test_the_cluster_profile_points_the_app_at_postgres_and_dask():
    doc = _compose()
    services = doc["services"]
    env = _cluster_env()
    assert env["COMPOSE_PROFILES"] == "cluster"
    assert {n for n, s in services.items() if "cluster" in s.get("profiles", [])} == CLUSTER
    assert all(not services[n].get("profiles") for n in APP)  # the default stays as it was
    pg = services["postgres"]
    pg_env = _env(pg, env)
    sched = _parse_dask(services["dask-scheduler"]["command"])
    worker_args = _parse_dask(services["dask-worker"]["command"])
    for name in APP:
        app_env = _env(services[name], env)
        url = make_url(app_env["ROTORPHASE_DATABASE_URL"])
        assert url.drivername == "postgresql+psycopg"
        assert url.host == "postgres" and (url.port or 5432) == 5432
        assert url.username == pg_env["POSTGRES_USER"] and url.database == pg_env["POSTGRES_DB"]
        assert url.password == pg_env["POSTGRES_PASSWORD"]
        dask = app_env["ROTORPHASE_DASK_ADDRESS"]
        assert dask == f"tcp://dask-scheduler:{sched['port']}"
        Settings(database_url=str(url), dask_address=dask)  # valid settings
    assert worker_args["scheduler"] == f"tcp://dask-scheduler:{sched['port']}"
    assert worker_args["nthreads"] == 1  # one task per process: BLAS stays single-threaded
    assert "ports" not in services["dask-worker"]  # scalable: no fixed host port
    # migrate waits for postgres when the profile is on, and does not need it otherwise
    dep = services["migrate"]["depends_on"]["postgres"]
    assert dep["condition"] == "service_healthy" and dep["required"] is False
    for name in ("api", "worker", "scheduler"):
        cond = services[name]["depends_on"]["migrate"]["condition"]
        assert cond == "service_completed_successfully"
    assert "postgres-data" in doc["volumes"]


def test_dockerfile_installs_the_package_and_ships_the_migrations():
    text = (REPO / "Dockerfile").read_text()
    assert re.search(r"^RUN pip install [^\n]*'\.(\[[a-z,]+\])?'(\s|$)", text, re.M)
    for path in ("engine", "optimizer", "studies", "cli", "service", "pyproject.toml", "setup.py"):
        assert re.search(rf"^COPY [^\n]*\b{path}\b", text, re.M), path
    # the migrations live in the top-level migrations/ (the wheel installs them in service/)
    assert (REPO / "migrations" / "env.py").is_file()
    assert re.search(r"^COPY [^\n]*\bmigrations\b", text, re.M)
    extras = re.search(r"^RUN pip install [^\n]*\.\[([a-z,]+)\]", text, re.M).group(1).split(",")
    assert {"dask", "postgres"} <= set(extras)  # the cluster profile runs the same image
    env = dict(re.findall(r"(ROTORPHASE_[A-Z_]+)=(\S+)", text))
    assert make_url(env["ROTORPHASE_DATABASE_URL"]).database.startswith("/data/")
    assert "ROTORPHASE_MIGRATIONS_DIR" not in env
    assert 'VOLUME ["/data"]' in text and "EXPOSE 8000" in text
    assert int(env["ROTORPHASE_PORT"]) == Settings().port
