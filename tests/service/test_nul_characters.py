"""A NUL character (U+0000) anywhere in a request is refused the same way on SQLite and on
PostgreSQL (whose text fields cannot hold it): 404 or 422 problem+json, never a 500.

The rule (docs/service.md, "Text in requests"): no path id, query value or string of a JSON
body may contain U+0000; such a request is a 422 whose ``errors[0].loc`` names the field.
"""

from __future__ import annotations

import copy

import pytest
from service_support import MINIMAL, make_settings
from starlette.testclient import TestClient

from service.api.main import create_app

SWEEP = {
    "vehicles": [{"preset": "quadrotor"}],
    "flights": [{"mode": "hover"}],
    "targets": [{"named": "front"}],
    "optimizer": {"budget": 10},
}
SCHEDULE = {"name": "n", "cron": "0 2 * * *", "sweep": SWEEP}

NUL_PATHS = [
    ("GET", "/v1/jobs/%00"),
    ("GET", "/v1/jobs/job_%00x"),
    ("DELETE", "/v1/jobs/%00"),
    ("GET", "/v1/jobs/%00/result"),
    ("GET", "/v1/jobs/%00/footprint.png"),
    ("GET", "/v1/jobs/%00/footprint.json"),
    ("GET", "/v1/jobs/%00/footprint.csv"),
    ("GET", "/v1/jobs/%00/history.csv"),
    ("GET", "/v1/jobs/%00/events"),
    ("POST", "/v1/jobs/%00/cancel"),
    ("POST", "/v1/jobs/%00/verification"),
    ("GET", "/v1/sweeps/%00"),
    ("GET", "/v1/sweeps/%00/table.csv"),
    ("POST", "/v1/sweeps/%00/cancel"),
    ("GET", "/v1/schedules/%00"),
    ("DELETE", "/v1/schedules/%00"),
    ("PATCH", "/v1/schedules/%00"),
    ("POST", "/v1/schedules/%00/run"),
    ("GET", "/v1/presets/%00"),
    ("GET", "/v1/jobs?name=a%00b"),
    ("GET", "/v1/jobs?kind=%00"),
    ("GET", "/v1/jobs?sweep_id=%00"),
    ("GET", "/v1/jobs?cursor=%00"),
    ("GET", "/v1/sweeps?name=%00"),
    ("GET", "/v1/sweeps?schedule_id=%00"),
]


def _with(doc: dict, path: tuple, value) -> dict:
    doc = copy.deepcopy(doc)
    tgt = doc
    for p in path[:-1]:
        tgt = tgt[p]
    tgt[path[-1]] = value
    return doc


NUL_BODIES = [
    ("/v1/optimizations", _with(MINIMAL, ("name",), "a\x00b"), ["body", "name"]),
    ("/v1/sweeps", _with(SWEEP, ("name",), "\x00"), ["body", "name"]),
    ("/v1/schedules", _with(SCHEDULE, ("name",), "n\x00"), ["body", "name"]),
    (
        "/v1/optimizations",
        _with(MINIMAL, ("target", "sector", "name"), "port\x00"),
        ["body", "target", "sector", "name"],
    ),
    ("/v1/optimizations", _with(MINIMAL, ("tags",), ["ok", "x\x00"]), ["body", "tags", 1]),
]


@pytest.fixture
def client(tmp_path, database_url):
    app = create_app(make_settings(tmp_path, database_url=database_url))
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


def _assert_refused(r, allowed=(404, 422)):
    assert r.status_code in allowed, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    return r.json()


def test_nul_in_path_ids_and_query_filters_is_404_or_422(client):
    """Every job, sweep and schedule route and every list filter, NUL given: 4xx, not 500."""
    for method, url in NUL_PATHS:
        body = {} if method in ("POST", "PATCH") else None
        r = client.request(method, url, json=body)
        p = _assert_refused(r)
        if r.status_code == 422:
            assert any("U+0000" in e["msg"] for e in p["errors"]), (url, p)


def test_nul_in_body_strings_is_a_422_naming_the_field(client):
    """A NUL in any string of a body (name, a sector's name, a tag) is a 422 naming its path,
    on both databases, and nothing is stored."""
    for route, body, loc in NUL_BODIES:
        p = _assert_refused(client.post(route, json=body), allowed=(422,))
        assert p["errors"][0]["loc"] == loc, (route, p)
        assert "U+0000" in p["errors"][0]["msg"]
    assert client.get("/v1/jobs").json()["items"] == []
    assert client.get("/v1/sweeps").json()["items"] == []
    assert client.get("/v1/schedules").json() == []
