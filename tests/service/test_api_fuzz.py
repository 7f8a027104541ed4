"""7. Property-based fuzz of the API, with API keys on, on SQLite and on PostgreSQL.

* schemathesis over the OpenAPI schema (every endpoint, the key sent): no 5xx and no response
  that breaks the documented schema;
* a hypothesis property over the request bodies: a valid request with any one value replaced
  by any JSON value (wrong types, lone surrogates, deep nesting, huge numbers) or by bytes that
  are not JSON never answers 5xx, and every 4xx is problem+json that names its cause (a 422
  lists each offending field's path).
"""

from __future__ import annotations

import pytest

schemathesis = pytest.importorskip("schemathesis")
import copy  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from hypothesis import HealthCheck, given  # noqa: E402
from hypothesis import settings as hyp_settings
from hypothesis import strategies as st
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import (
    content_type_conformance,  # noqa: E402
    response_schema_conformance,
    status_code_conformance,
)
from service_support import MINIMAL, make_settings  # noqa: E402
from starlette.testclient import TestClient

from service.api.main import create_app  # noqa: E402
from service.db import dispose_engines  # noqa: E402

KEY = "fuzz-key"
AUTH = {"Authorization": f"Bearer {KEY}"}


class _Dispatch:
    """The ASGI app schemathesis calls: forwards to the app of the running test (SQLite or
    PostgreSQL), so that one loaded schema drives both."""

    def __init__(self):
        self.app = create_app(
            make_settings(Path(tempfile.mkdtemp(prefix="rotorphase-fuzz-")), api_keys=f"x:{KEY}")
        )

    async def __call__(self, scope, receive, send):
        await self.app(scope, receive, send)


dispatch = _Dispatch()
schema = schemathesis.openapi.from_asgi("/openapi.json", dispatch)


@pytest.fixture(
    scope="module", params=["sqlite", pytest.param("postgresql", marks=pytest.mark.slow)]
)
def app(request, tmp_path_factory, postgres_server):
    """The API on a SQLite file or on a PostgreSQL database, one per backend for the module."""
    tmp = tmp_path_factory.mktemp("fuzz")
    url = f"sqlite:///{tmp / 'rotorphase.db'}"
    if request.param == "postgresql":
        if postgres_server.admin_url is None:
            pytest.skip(postgres_server.skip_reason)
        url = postgres_server.create_database()
        request.addfinalizer(lambda: (dispose_engines(), postgres_server.drop_database(url)))
    dispatch.app = create_app(
        make_settings(tmp, database_url=url, max_budget=500, api_keys=f"fuzzer:{KEY}")
    )
    yield dispatch.app


CHECKS = (
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
)


@schema.parametrize()
@hyp_settings(
    max_examples=8, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck)
)
def test_no_server_error_and_responses_match_the_schema(app, case):
    if case.path.endswith("/events"):  # an open stream: covered by the HTTP tests
        return
    if case.path == "/readyz":  # 503 is its documented answer while no worker runs
        case.call_and_validate(checks=CHECKS[1:])
        return
    case.call_and_validate(headers=AUTH, checks=CHECKS)


# -- the property: no input gives a 5xx, every 4xx names its cause -------------------------------
SWEEP = {
    "vehicles": [{"preset": "quadrotor"}],
    "flights": [{"mode": "hover"}],
    "targets": [{"named": "front"}],
    "optimizer": {"budget": 10},
}
SCHEDULE = {"name": "n", "cron": "0 2 * * *", "sweep": SWEEP}
BODIES = {"/v1/optimizations": MINIMAL, "/v1/sweeps": SWEEP, "/v1/schedules": SCHEDULE}

surrogates = st.characters(min_codepoint=0xD800, max_codepoint=0xDFFF)
strings = st.text(st.one_of(st.characters(), surrogates), max_size=8)
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=False, allow_infinity=False),
    strings,
    st.sampled_from(["40", "1e400", "NaN", "", "quadrotor", "hover"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(strings, inner, max_size=3),
    max_leaves=6,
) | st.integers(min_value=30, max_value=1000).map(lambda d: ("[" * d, "]" * d))  # nesting


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


def _encode(doc, path, value) -> bytes:
    marker = "\x00REPLACED\x00"
    doc = copy.deepcopy(doc)
    if path:
        tgt = doc
        for p in path[:-1]:
            tgt = tgt[p]
        tgt[path[-1]] = marker
    else:
        doc = marker
    text = json.dumps(doc)
    rep = value[0] + value[1] if isinstance(value, tuple) else json.dumps(value)
    return text.replace(json.dumps(marker), rep).encode()


@st.composite
def mutated_requests(draw):
    route = draw(st.sampled_from(sorted(BODIES)))
    if draw(st.integers(0, 9)) == 0:  # bytes that are (mostly) not JSON
        return route, draw(st.binary(max_size=40))
    base = BODIES[route]
    path = draw(st.sampled_from(list(_paths(base))))
    return route, _encode(base, path, draw(values))


@pytest.fixture(scope="module")
def client(app):
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


@given(req=mutated_requests())
@hyp_settings(
    max_examples=150, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck)
)
def test_no_input_gives_5xx_and_every_4xx_names_its_cause(client, req):
    route, body = req
    r = client.post(route, content=body, headers=dict(AUTH, **{"Content-Type": "application/json"}))
    assert r.status_code < 500, (route, body, r.text)
    if r.status_code >= 400:
        assert r.headers["content-type"].startswith("application/problem+json"), r.text
        p = r.json()
        assert p["status"] == r.status_code and p["detail"].strip()
        if r.status_code == 422:
            assert p["errors"] and all(e["loc"] and e["msg"] for e in p["errors"])
            assert p["errors"][0]["loc"][0] == "body"
