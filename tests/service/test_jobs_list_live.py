"""The jobs list another client changes shows up in an open dashboard without a reload.

* API: ``GET /v1/jobs`` (and ``/v1/sweeps``) carry an ``ETag`` of the body; ``If-None-Match``
  with it is a 304 while nothing changed, and a 200 with a new ETag once a job was created
  (RFC 9110 section 13.1.2);
* Chromium (slow): the dashboard's jobs list, open and left alone, shows a job submitted over
  the API within a few seconds; the page runs under its Content-Security-Policy with no
  violation and no console error.
"""

from __future__ import annotations

import os

import httpx
import pytest
from service_support import MINIMAL, make_settings, serving
from starlette.testclient import TestClient

from service.api.main import create_app

CHROMIUM = "/usr/bin/chromium"
LAUNCH_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run"]


def test_list_etag_is_304_while_unchanged_and_changes_with_a_new_job(tmp_path):
    app = create_app(make_settings(tmp_path))
    with TestClient(app) as c:
        for path in ("/v1/jobs", "/v1/sweeps"):
            r = c.get(path)
            etag = r.headers["etag"]
            again = c.get(path, headers={"If-None-Match": etag})
            assert again.status_code == 304 and again.content == b""
            assert again.headers["etag"] == etag
        r = c.get("/v1/jobs")
        etag = r.headers["etag"]
        assert c.post("/v1/optimizations", json=MINIMAL).status_code == 202
        r2 = c.get("/v1/jobs", headers={"If-None-Match": etag})
        assert r2.status_code == 200 and r2.headers["etag"] != etag
        assert len(r2.json()["items"]) == 1


@pytest.mark.slow
@pytest.mark.skipif(not os.path.exists(CHROMIUM), reason="Debian's chromium is not installed")
def test_open_jobs_list_shows_a_job_another_client_created_under_the_csp(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    settings = make_settings(tmp_path, kind_modules="")
    with (
        serving(settings, "--workers", "0", "--no-scheduler", log=tmp_path / "serve.log") as base,
        sync_api.sync_playwright() as p,
    ):
        browser = p.chromium.launch(executable_path=CHROMIUM, args=LAUNCH_ARGS)
        try:
            page = browser.new_page()
            console = []
            page.on("console", lambda m: console.append((m.type, m.text)))
            page.add_init_script(
                "window.__csp = []; document.addEventListener('securitypolicyviolation',"
                " (e) => window.__csp.push(e.violatedDirective + ' ' + e.blockedURI));"
            )
            first = httpx.post(f"{base}/v1/optimizations", json=MINIMAL).json()["id"]
            page.goto(f"{base}/")
            page.wait_for_selector(f'tr[data-job="{first}"]', timeout=30_000)
            new = httpx.post(
                f"{base}/v1/optimizations", json=dict(MINIMAL, name="from another client")
            ).json()["id"]
            page.wait_for_selector(f'tr[data-job="{new}"]', timeout=10_000)  # no reload
            assert page.locator("tr[data-job]").count() == 2
            assert page.inner_text(f'tr[data-job="{new}"]').startswith("from another client")
            assert page.evaluate("window.__csp") == []
            assert [m for m in console if m[0] in ("error", "warning")] == []
        finally:
            browser.close()
