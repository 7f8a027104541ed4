"""ASGI middleware: the request-body cap (413), the body-read timeout (408) and the JSON check
(400 for a body that is not JSON, 422 for one nested too deep or holding a lone surrogate)."""

from __future__ import annotations

import asyncio
import hashlib
import time

from .errors import PROBLEM_JSON, json_body_problem, problem_bytes


class BodyLimitMiddleware:
    """Reads a request body before the app sees it and rejects it when it

    * declares or sends more than ``max_bytes`` (413),
    * takes longer than ``body_timeout_s`` to arrive, in total or between two chunks (408,
      connection closed: a slow client cannot hold a connection open),
    * is not JSON (400), nests deeper than the limit or holds a lone surrogate (422 naming the
      path).

    The body is then replayed to the app.
    """

    def __init__(self, app, max_bytes: int, body_timeout_s: float = 30.0):
        self.app = app
        self.max_bytes = int(max_bytes)
        self.body_timeout_s = float(body_timeout_s)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    if int(value) > self.max_bytes:
                        return await self._reject(send, 413, self._too_big())
                except ValueError:
                    return await self._reject(send, 400, "invalid Content-Length")
        chunks, size, more = [], 0, True
        deadline = time.monotonic() + self.body_timeout_s
        while more:
            left = deadline - time.monotonic()
            try:
                if left <= 0:
                    raise TimeoutError
                msg = await asyncio.wait_for(receive(), left)
            except TimeoutError:
                return await self._reject(
                    send,
                    408,
                    f"the request body did not arrive within {self.body_timeout_s:g} s "
                    "(ROTORPHASE_BODY_TIMEOUT_S)",
                )
            if msg["type"] == "http.disconnect":
                return
            body = msg.get("body", b"")
            size += len(body)
            if size > self.max_bytes:
                return await self._reject(send, 413, self._too_big())
            chunks.append(body)
            more = msg.get("more_body", False)
        data = b"".join(chunks)
        bad = json_body_problem(data)
        if bad is not None:
            status, detail, errors = bad
            extra = {"errors": errors} if errors else {}
            return await self._reject(send, status, detail, close=False, **extra)
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        return await self.app(scope, replay, send)

    def _too_big(self) -> str:
        return f"request body exceeds {self.max_bytes} bytes (ROTORPHASE_MAX_BODY_BYTES)"

    async def _reject(self, send, status: int, detail: str, close: bool = True, **extra):
        body = problem_bytes(status, detail, **extra)
        headers = [
            (b"content-type", PROBLEM_JSON.encode()),
            (b"content-length", str(len(body)).encode()),
        ]
        if close:
            headers.append((b"connection", b"close"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})


class HeadMiddleware:
    """HEAD works wherever GET does: the request runs as GET and the client receives the
    status and headers (``Content-Length`` of the GET body included) without the body.

    Once the headers are out the app sees a disconnect, so a stream (SSE) stops at once.
    """

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] != "HEAD":
            return await self.app(scope, receive, send)
        started = False

        async def head_receive():
            if started:
                return {"type": "http.disconnect"}
            return await receive()

        async def head_send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                await send(message)
                await send({"type": "http.response.body", "body": b"", "more_body": False})
            # the body (and anything after it) is dropped

        await self.app(dict(scope, method="GET"), head_receive, head_send)


#: The dashboard's Content-Security-Policy: its page loads only the service's own script,
#: style and API (no inline code), images also from ``blob:`` (the plots fetched with the key)
#: and ``data:`` (the empty favicon); it cannot be framed.
DASHBOARD_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
    "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
    "frame-ancestors 'none'"
)


class SecurityHeadersMiddleware:
    """``X-Content-Type-Options: nosniff`` and ``Referrer-Policy: no-referrer`` on every
    answer (the middleware's own rejections included); the dashboard's page sets its CSP."""

    HEADERS = ((b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer"))

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def secured(message):
            if message["type"] == "http.response.start":
                have = {k.lower() for k, _ in message.get("headers", ())}
                extra = [h for h in self.HEADERS if h[0] not in have]
                message = dict(message, headers=[*message.get("headers", ()), *extra])
            await send(message)

        await self.app(scope, receive, secured)


class ListETagMiddleware:
    """``ETag`` on the lists ``GET /v1/jobs`` and ``GET /v1/sweeps`` (a hash of the body), and
    304 for a matching ``If-None-Match``: a dashboard polls the list for nothing while it is
    unchanged."""

    PATHS = frozenset({"/v1/jobs", "/v1/sweeps"})

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] != "GET" or scope["path"] not in self.PATHS:
            return await self.app(scope, receive, send)
        start: dict | None = None
        chunks: list[bytes] = []

        async def buffered(message):
            nonlocal start
            if message["type"] == "http.response.start":
                start = message
                return
            chunks.append(message.get("body", b""))
            if message.get("more_body", False):
                return
            assert start is not None
            body = b"".join(chunks)
            headers = [
                (k, v) for k, v in start.get("headers", ()) if k.lower() != b"content-length"
            ]
            status = start["status"]
            if status == 200:
                etag = b'W/"' + hashlib.sha256(body).hexdigest()[:32].encode() + b'"'
                headers += [(b"etag", etag), (b"cache-control", b"private, no-cache")]
                inm = dict((k.lower(), v) for k, v in scope.get("headers", ())).get(
                    b"if-none-match", b""
                )
                tags = {t.strip().removeprefix(b"W/") for t in inm.split(b",")}
                if etag.removeprefix(b"W/") in tags:
                    status, body = 304, b""
                    headers = [(k, v) for k, v in headers if k.lower() != b"content-type"]
            headers.append((b"content-length", str(len(body)).encode()))
            await send(dict(start, status=status, headers=headers))
            await send({"type": "http.response.body", "body": body})

        await self.app(scope, receive, buffered)
