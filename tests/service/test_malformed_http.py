"""Requests the HTTP parser itself refuses (a malformed ``Content-Length``, a header value
holding NUL, a broken request line) answer 400 in the same RFC 9457 problem+json as every
other error (docs/service.md, "Errors"), from a real ``serve`` over a raw socket."""

from __future__ import annotations

import json
import socket

import pytest
from service_support import make_settings, serving

pytestmark = pytest.mark.slow

BAD = [
    b"POST /v1/optimizations HTTP/1.1\r\nHost: x\r\nContent-Length: abc\r\n\r\n{}",
    b"POST /v1/optimizations HTTP/1.1\r\nHost: x\r\nContent-Length: -1\r\n\r\n{}",
    b"GET /v1/jobs HTTP/1.1\r\nHost: x\r\nX-Bad: a\x00b\r\n\r\n",
    b"NOT A REQUEST\r\n\r\n",
]


def _raw(port: int, data: bytes) -> tuple[str, dict, bytes]:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(data)
        buf = b""
        while chunk := s.recv(65536):
            buf += chunk
    head, _, body = buf.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.split(": ", 1) for line in lines[1:] if ": " in line)
    return lines[0], {k.lower(): v for k, v in headers.items()}, body


def test_parser_errors_are_problem_json(tmp_path):
    settings = make_settings(tmp_path)
    with serving(settings, "--workers", "0", "--no-scheduler") as base:
        port = int(base.rsplit(":", 1)[1])
        for data in BAD:
            status, headers, body = _raw(port, data)
            assert status.startswith("HTTP/1.1 400"), (data, status)
            assert headers["content-type"] == "application/problem+json", (data, headers)
            assert headers["x-content-type-options"] == "nosniff"
            p = json.loads(body)
            assert p["status"] == 400 and p["title"] == "Bad Request" and p["detail"], p
