"""The PNG render pool (service/api/render_pool.py): its processes stop with the app's
lifespan, and a rendered file is kept under its ETag whatever its media type."""

from __future__ import annotations

import os
import time

from service_support import make_settings
from starlette.testclient import TestClient

from service.api import render_pool
from service.api.caching import cached_render, store_render
from service.api.main import create_app


def test_the_render_pool_processes_stop_with_the_app(tmp_path):
    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)):
        pool = render_pool._executor()
        pid = pool.submit(os.getpid).result(timeout=120)
        assert pid != os.getpid()
        processes = list(pool._processes.values())
    assert render_pool._pool is None
    deadline = time.monotonic() + 30.0
    for p in processes:
        while not _stopped(p) and time.monotonic() < deadline:
            p.join(timeout=0.1)
        assert _stopped(p), f"render process {p.pid} outlived the app"


def _stopped(p) -> bool:
    """Whether a pool process has exited. Not ``is_alive()``: the executor's own thread joins
    its processes too, and when that thread reaps the child first, ``is_alive()`` in this
    thread gets ECHILD from ``waitpid`` and answers True for a process that is gone."""
    if p.exitcode is not None:
        return True
    try:
        os.kill(p.pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_a_render_is_kept_under_its_etag_whatever_its_media_type(tmp_path):
    doc = b'{"bands": []}'
    assert cached_render(str(tmp_path), '"abc"') is None
    store_render(str(tmp_path), '"abc"', doc)
    assert cached_render(str(tmp_path), '"abc"') == doc
    assert [p.name for p in (tmp_path / "renders").iterdir()] == ["abc.render"]
