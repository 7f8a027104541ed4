"""The deployment files (Docker cannot run here, so they are parsed): every compose service's
command exists in the CLI and parses, ports and volumes agree with the settings, health checks
hit /readyz, and the Dockerfile installs the package."""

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


def _env(svc) -> dict:
    env = svc.get("environment", {})
    if isinstance(env, list):
        env = dict(e.split("=", 1) for e in env)
    return env


def test_every_service_command_exists_in_the_cli():
    services = _compose()["services"]
    assert {"api", "worker", "scheduler"} <= set(services)
    for name, svc in services.items():
        cmd = svc["command"]
        assert cmd[0] == "rotorphase", name
        args = _parser_for(cmd[1]).parse_args(cmd[1:])  # raises CliError on a bad option
        assert callable(args.handler)
    assert services["worker"]["deploy"]["replicas"] >= 2  # scalable replicas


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
    for name in ("api", "worker", "scheduler"):
        assert "/readyz" in " ".join(services[name]["healthcheck"]["test"])
    assert "8000/readyz" in " ".join(api["healthcheck"]["test"])
    for key in _env(api):
        assert key.removeprefix("ROTORPHASE_").lower() in Settings.model_fields, key


def test_dockerfile_installs_the_package_and_ships_the_migrations():
    text = (REPO / "Dockerfile").read_text()
    assert re.search(r"^RUN pip install [^\n]*\.(\s|$)", text, re.M)
    for path in ("engine", "optimizer", "studies", "cli", "service", "pyproject.toml"):
        assert re.search(rf"^COPY [^\n]*\b{path}\b", text, re.M), path
    # the migrations are package data of service/ (installed with the wheel)
    assert (REPO / "service" / "migrations" / "env.py").is_file()
    env = dict(re.findall(r"(ROTORPHASE_[A-Z_]+)=(\S+)", text))
    assert make_url(env["ROTORPHASE_DATABASE_URL"]).database.startswith("/data/")
    assert "ROTORPHASE_MIGRATIONS_DIR" not in env
    assert 'VOLUME ["/data"]' in text and "EXPOSE 8000" in text
    assert int(env["ROTORPHASE_PORT"]) == Settings().port
