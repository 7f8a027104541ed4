"""ASGI middleware: the request-body cap (413)."""

from __future__ import annotations

import json


class BodyLimitMiddleware:
    """Rejects request bodies larger than ``max_bytes`` with 413, before the app sees them.

    A declared ``Content-Length`` above the cap is refused at once; otherwise the body is read
    (at most ``max_bytes`` + 1 bytes) and replayed to the app.
    """

    def __init__(self, app, max_bytes: int):
        self.app = app
        self.max_bytes = int(max_bytes)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    if int(value) > self.max_bytes:
                        return await self._reject(send)
                except ValueError:
                    return await self._reject(send, 400, "invalid Content-Length")
        chunks, size, more = [], 0, True
        while more:
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            body = msg.get("body", b"")
            size += len(body)
            if size > self.max_bytes:
                return await self._reject(send)
            chunks.append(body)
            more = msg.get("more_body", False)
        data = b"".join(chunks)
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        return await self.app(scope, replay, send)

    async def _reject(self, send, status: int = 413, detail: str | None = None):
        body = json.dumps(
            {
                "detail": detail
                or f"request body exceeds {self.max_bytes} bytes (ROTORPHASE_MAX_BODY_BYTES)"
            }
        ).encode()
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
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
