"""Error bodies: RFC 9457 problem details (``application/problem+json``) for every error.

Every error answer is ``{"type", "title", "status", "detail", "instance"}``; a 422 adds
``errors``, FastAPI's validation list with each entry's ``loc`` (the path of the offending
field, e.g. ``["body", "optimizer", "budget"]``), ``msg`` and ``type``. The offending input is
echoed only when it is a scalar, cut to 200 characters and made encodable, so that no input
(a lone surrogate, a deeply nested document) can break the error answer itself.
"""

from __future__ import annotations

import json
import logging
import math
from http import HTTPStatus
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

log = logging.getLogger("rotorphase.api")

PROBLEM_JSON = "application/problem+json"
#: Deepest JSON nesting a request body may have (the deepest valid request is about 6).
MAX_JSON_DEPTH = 32
_ECHO_CHARS = 200
#: The message of every refusal of U+0000 (path ids, query values, body strings).
NUL_MSG = "NUL character (U+0000) is not allowed in text"


def safe_text(s: str, limit: int | None = _ECHO_CHARS) -> str:
    """``s`` made encodable as UTF-8 (lone surrogates escaped) and cut to ``limit``."""
    if limit is not None and len(s) > limit:
        s = s[:limit] + "..."
    return s.encode("utf-8", "backslashreplace").decode("utf-8")


def _scalar(v):
    if isinstance(v, bool) or v is None or isinstance(v, int):
        return v
    if isinstance(v, float):
        return v if math.isfinite(v) else str(v)
    if isinstance(v, str):
        return safe_text(v)
    if isinstance(v, bytes):
        return safe_text(v.decode("utf-8", "replace"))
    return safe_text(str(v))


def problem(
    status: int,
    detail: str,
    *,
    instance: str | None = None,
    headers: dict | None = None,
    **extra,
) -> JSONResponse:
    try:
        title = HTTPStatus(status).phrase
    except ValueError:
        title = "Error"
    body = {
        "type": "about:blank",
        "title": title,
        "status": status,
        "detail": safe_text(str(detail), None),
    }
    if instance is not None:
        body["instance"] = safe_text(instance)
    body.update(extra)
    return JSONResponse(body, status_code=status, headers=headers, media_type=PROBLEM_JSON)


def problem_bytes(status: int, detail: str, **extra) -> bytes:
    """The body of :func:`problem` for the raw-ASGI middleware."""
    body = {
        "type": "about:blank",
        "title": HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
        **extra,
    }
    return json.dumps(body).encode()


def clean_errors(errors) -> list[dict]:
    """Validation errors reduced to JSON-safe ``loc``, ``msg``, ``type``, scalar ``input`` and
    scalar ``ctx`` values (no recursion into the input: it may be nested 1000 deep)."""
    out = []
    for e in errors:
        item: dict[str, Any] = {
            "loc": [_scalar(p) for p in e.get("loc", ())],
            "msg": safe_text(str(e.get("msg", "")), 1000),
            "type": safe_text(str(e.get("type", "value_error"))),
        }
        if "input" in e and isinstance(e["input"], (str, int, float, bool, bytes, type(None))):
            item["input"] = _scalar(e["input"])
        ctx = e.get("ctx")
        if ctx:
            item["ctx"] = {safe_text(str(k)): _scalar(v) for k, v in ctx.items()}
        out.append(item)
    return out


def _summary(errors: list[dict]) -> str:
    parts = []
    for e in errors[:5]:
        path = ".".join(str(p) for p in e["loc"])
        parts.append(f"{path}: {e['msg']}" if path else e["msg"])
    more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
    return "; ".join(parts) + more


async def validation_error(request: Request, exc: RequestValidationError):
    errors = clean_errors(exc.errors())
    if any(e["type"] == "json_invalid" for e in errors):  # FastAPI's own JSON parse
        return problem(400, "the body is not valid JSON", instance=request.url.path)
    return problem(422, _summary(errors), instance=request.url.path, errors=errors)


async def http_error(request: Request, exc: StarletteHTTPException):
    detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail, default=str)
    return problem(
        exc.status_code,
        detail,
        instance=request.url.path,
        headers=getattr(exc, "headers", None),
    )


async def server_error(request: Request, exc: Exception):
    log.exception("unhandled error on %s %s", request.method, request.url.path)
    return problem(500, "internal error", instance=request.url.path)


def install(app) -> None:
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(StarletteHTTPException, http_error)
    app.add_exception_handler(Exception, server_error)


def json_body_problem(data: bytes) -> tuple[int, str, list | None] | None:
    """Check a request body before the app parses it: ``None`` if it is valid JSON within
    :data:`MAX_JSON_DEPTH` whose strings are all valid Unicode, else ``(status, detail,
    errors)``: 400 for bytes that are not JSON, 422 naming the path of a string with a lone
    surrogate or of the level past the depth limit."""
    if not data.strip():
        return None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return 400, "the body is not valid JSON (not UTF-8)", None
    deep: list | None
    path: list | None
    bad = ""
    try:
        doc = json.loads(text)
    except ValueError:
        return 400, "the body is not valid JSON", None
    except RecursionError:  # nested past the interpreter's limit
        deep, path = [], None
    else:
        deep, path, bad = _scan(doc)
    if deep is not None:
        return (
            422,
            f"the body nests deeper than {MAX_JSON_DEPTH} levels",
            [
                {
                    "loc": ["body", *deep],
                    "msg": f"JSON nested deeper than {MAX_JSON_DEPTH} levels",
                    "type": "json_depth",
                }
            ],
        )
    if path is not None:
        if "\x00" in bad:
            detail, msg, kind = "a string holds a NUL character (U+0000)", NUL_MSG, "string_nul"
        else:
            detail = "a string holds a lone surrogate (not valid Unicode)"
            msg = "string holds a lone UTF-16 surrogate, which is not valid Unicode"
            kind = "string_unicode"
        return 422, detail, [{"loc": ["body", *path], "msg": msg, "type": kind}]
    return None


def _bad(s: str) -> bool:
    """``s`` holds a NUL (which PostgreSQL's text cannot store, so no database here takes it)
    or a lone surrogate (not valid Unicode)."""
    if "\x00" in s:
        return True
    try:
        s.encode("utf-8")
        return False
    except UnicodeEncodeError:
        return True


def _scan(doc) -> tuple[list | None, list | None, str]:
    """``(path past the depth limit, path of a string with a NUL or a lone surrogate, that
    string)``, the paths None when there is none; an explicit stack, so any depth that
    ``json.loads`` returns is safe."""
    stack: list[tuple[Any, list]] = [(doc, [])]
    while stack:
        v, path = stack.pop()
        if len(path) > MAX_JSON_DEPTH:
            return path[:MAX_JSON_DEPTH], None, ""
        if isinstance(v, str):
            if _bad(v):
                return None, path, v
        elif isinstance(v, dict):
            for k, x in v.items():
                if _bad(k):
                    return None, [*path, safe_text(k)], k
                stack.append((x, [*path, k]))
        elif isinstance(v, list):
            stack.extend((x, [*path, i]) for i, x in enumerate(v))
    return None, None, ""


PROBLEM_SCHEMA = {
    "title": "Problem",
    "description": "RFC 9457 problem details; a 422 lists the offending fields in `errors`",
    "type": "object",
    "required": ["type", "title", "status", "detail"],
    "properties": {
        "type": {"type": "string"},
        "title": {"type": "string"},
        "status": {"type": "integer"},
        "detail": {"type": "string"},
        "instance": {"type": "string"},
        "errors": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["loc", "msg", "type"],
                "properties": {
                    "loc": {"type": "array", "items": {}},
                    "msg": {"type": "string"},
                    "type": {"type": "string"},
                    "input": {},
                    "ctx": {"type": "object"},
                },
            },
        },
    },
}


def document_problems(spec: dict) -> dict:
    """Every operation's error answers are problem+json: explicit 4xx/5xx responses get the
    Problem schema, and a ``4XX`` range covers the rest (400 non-JSON body, 401, 404, 408,
    413, 422)."""
    spec.setdefault("components", {}).setdefault("schemas", {})["Problem"] = PROBLEM_SCHEMA
    for schemas in ("HTTPValidationError", "ValidationError"):
        spec["components"]["schemas"].pop(schemas, None)
    ref = {"$ref": "#/components/schemas/Problem"}
    for ops in spec.get("paths", {}).values():
        for op in ops.values():
            if not isinstance(op, dict) or "responses" not in op:
                continue
            responses = op["responses"]
            for code, r in list(responses.items()):
                if code[0] == "4":
                    r["content"] = {PROBLEM_JSON: {"schema": ref}}
                    if code == "422":
                        r["description"] = "invalid input: `errors` names each field (`loc`)"
            responses.setdefault(
                "4XX",
                {
                    "description": "a client error (problem details)",
                    "content": {PROBLEM_JSON: {"schema": ref}},
                },
            )
    return spec
