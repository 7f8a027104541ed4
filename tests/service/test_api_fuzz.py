"""7. Property-based fuzz of the OpenAPI schema (schemathesis over the ASGI app): no 5xx and no
response that breaks the documented schema."""

from __future__ import annotations

import pytest

schemathesis = pytest.importorskip("schemathesis")
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

from hypothesis import HealthCheck  # noqa: E402
from hypothesis import settings as hyp_settings
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import (
    content_type_conformance,  # noqa: E402
    response_schema_conformance,
    status_code_conformance,
)
from service_support import make_settings  # noqa: E402

from service.api.main import create_app  # noqa: E402

_tmp = Path(tempfile.mkdtemp(prefix="rotorphase-fuzz-"))
app = create_app(make_settings(_tmp, max_budget=500))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)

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
def test_no_server_error_and_responses_match_the_schema(case):
    if case.path.endswith("/events"):  # an open stream: covered by the HTTP tests
        return
    if case.path == "/readyz":  # 503 is its documented answer while no worker runs
        case.call_and_validate(checks=CHECKS[1:])
        return
    case.call_and_validate(checks=CHECKS)
