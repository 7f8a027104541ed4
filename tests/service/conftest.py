"""The database backends the service's tests run on: ``database_url`` is parametrised over a
SQLite file and a throwaway PostgreSQL database (``pg_support``), so that every queue
guarantee is proven on both with the same test."""

from __future__ import annotations

import pytest
from pg_support import Server

from service.db import dispose_engines


@pytest.fixture(scope="session")
def postgres_server():
    server = Server()
    yield server
    server.close()


@pytest.fixture
def postgres_url(postgres_server):
    """A fresh PostgreSQL database for one test, dropped afterwards."""
    if postgres_server.admin_url is None:
        pytest.skip(postgres_server.skip_reason)
    url = postgres_server.create_database()
    try:
        yield url
    finally:
        dispose_engines()
        postgres_server.drop_database(url)


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path):
    """A SQLite file under ``tmp_path``, or a fresh PostgreSQL database."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'rotorphase.db'}"
    return request.getfixturevalue("postgres_url")
