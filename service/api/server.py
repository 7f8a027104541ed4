"""uvicorn's HTTP protocol with a request-header deadline (slow-client protection).

uvicorn closes idle keep-alive connections (``timeout_keep_alive``), but a client that opens a
connection and trickles its request headers holds it forever. :func:`http_protocol` returns
the httptools protocol with a timer: a request's headers must be complete within
``header_timeout_s`` of the connection opening or of the request's first byte, else the
connection is closed. The body's deadline is the body-cap middleware's (408).

A request the parser itself refuses (a malformed ``Content-Length``, an invalid header, a
broken request line) never reaches the app; its 400 is written here as the same problem+json
as every other error, instead of uvicorn's ``text/plain`` "Invalid HTTP request received.".
"""

from __future__ import annotations

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from .errors import PROBLEM_JSON, problem_bytes

#: Sent for a request the HTTP parser refuses (the connection is then closed).
_PARSER_400 = problem_bytes(
    400, "invalid HTTP request (malformed request line, header or Content-Length)"
)


def http_protocol(header_timeout_s: float) -> type[HttpToolsProtocol]:
    class HeaderTimeoutProtocol(HttpToolsProtocol):
        _header_timer = None

        def _arm(self) -> None:
            if self._header_timer is None:
                self._header_timer = self.loop.call_later(header_timeout_s, self._expire)

        def _disarm(self) -> None:
            if self._header_timer is not None:
                self._header_timer.cancel()
                self._header_timer = None

        def _expire(self) -> None:
            self._header_timer = None
            if not self.transport.is_closing():
                self.transport.close()

        def connection_made(self, transport) -> None:
            super().connection_made(transport)
            self._arm()

        def connection_lost(self, exc) -> None:
            self._disarm()
            super().connection_lost(exc)

        def on_message_begin(self) -> None:
            super().on_message_begin()
            self._arm()

        def on_headers_complete(self) -> None:
            self._disarm()
            super().on_headers_complete()

        def send_400_response(self, msg: str) -> None:
            head = [b"HTTP/1.1 400 Bad Request\r\n"]
            for name, value in self.server_state.default_headers:
                head += [name, b": ", value, b"\r\n"]
            head += [
                b"content-type: " + PROBLEM_JSON.encode() + b"\r\n",
                b"content-length: " + str(len(_PARSER_400)).encode() + b"\r\n",
                b"x-content-type-options: nosniff\r\n",
                b"referrer-policy: no-referrer\r\n",
                b"connection: close\r\n\r\n",
                _PARSER_400,
            ]
            self.transport.write(b"".join(head))
            self.transport.close()

    return HeaderTimeoutProtocol
