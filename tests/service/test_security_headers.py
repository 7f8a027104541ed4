"""Security headers on every answer (docs/service.md, "Security"): ``X-Content-Type-Options:
nosniff`` and ``Referrer-Policy: no-referrer`` on JSON, problem+json (from a route and from the
body-cap middleware), files and the dashboard; the dashboard page carries its
``Content-Security-Policy`` (only the service's own scripts, styles and connections)."""

from __future__ import annotations

from service_support import MINIMAL, make_settings
from starlette.testclient import TestClient

from service.api.main import create_app


def test_every_answer_carries_nosniff_and_referrer_policy_and_the_dashboard_its_csp(tmp_path):
    app = create_app(make_settings(tmp_path, max_body_bytes=2000))
    with TestClient(app, raise_server_exceptions=False) as c:
        answers = {
            "json": c.get("/v1/presets"),
            "202": c.post("/v1/optimizations", json=MINIMAL),
            "404": c.get("/v1/jobs/job_none"),
            "422": c.get("/v1/jobs?limit=0"),
            "413": c.post("/v1/optimizations", content=b"{" + b" " * 3000 + b"}"),
            "static": c.get("/static/app.js"),
            "healthz": c.get("/healthz"),
            "head": c.head("/v1/presets"),
            "dashboard": c.get("/"),
        }
        for what, r in answers.items():
            assert r.headers.get("x-content-type-options") == "nosniff", what
            assert r.headers.get("referrer-policy") == "no-referrer", what
        assert answers["413"].status_code == 413
        csp = answers["dashboard"].headers["content-security-policy"]
        directives = dict(d.strip().split(" ", 1) for d in csp.split(";") if d.strip())
        assert directives["default-src"] == "'self'"
        assert directives["script-src"] == "'self'"
        assert directives["style-src"] == "'self'"
        assert directives["object-src"] == "'none'"
        assert directives["frame-ancestors"] == "'none'"
        assert "'unsafe-inline'" not in csp and "'unsafe-eval'" not in csp
