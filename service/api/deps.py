"""Request dependencies: settings, database sessions, API-key auth."""

from __future__ import annotations

import hmac
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from sqlalchemy.orm import Session

from ..db import get_engine
from ..settings import Settings


async def get_app_settings(request: Request) -> Settings:
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_app_settings)]


def read_session(settings: SettingsDep) -> Iterator[Session]:
    with Session(get_engine(settings), expire_on_commit=False) as s:
        yield s


def write_session(settings: SettingsDep) -> Iterator[Session]:
    """A session whose transaction starts with BEGIN IMMEDIATE, committed after the route."""
    eng = get_engine(settings).execution_options(sqlite_immediate=True)
    with Session(eng, expire_on_commit=False) as s:
        try:
            yield s
            s.commit()
        except BaseException:
            s.rollback()
            raise


ReadSession = Annotated[Session, Depends(read_session, scope="function")]
WriteSession = Annotated[Session, Depends(write_session, scope="function")]


async def require_api_key(request: Request, settings: SettingsDep) -> None:
    """With ``ROTORPHASE_API_KEYS`` set, mutating requests need ``Authorization: Bearer <key>``.

    Every configured key is compared in constant time (no early exit), and the presented key is
    never logged.
    """
    keys = settings.api_key_list
    if not keys:
        return
    header = request.headers.get("authorization", "")
    scheme, _, presented = header.partition(" ")
    ok = False
    given = presented.strip().encode()
    for k in keys:
        ok |= hmac.compare_digest(given, k.encode())
    if scheme.lower() != "bearer" or not ok:
        raise HTTPException(
            status_code=401,
            detail="missing or invalid API key",
            headers={"WWW-Authenticate": "Bearer"},
        )


Auth = Depends(require_api_key)


#: Error responses documented on every route that takes a body.
BODY_ERRORS = {
    400: {"description": "the body is not valid JSON"},
    401: {"description": "missing or invalid API key (when keys are configured)"},
    413: {"description": "the body exceeds ROTORPHASE_MAX_BODY_BYTES"},
}


_QUERY_NAMES: dict[int, frozenset[str]] = {}


def _query_names(dependant) -> set[str]:
    names = {p.alias for p in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


async def reject_unknown_query(request: Request) -> None:
    """Unknown query parameters are a 422 naming them, not silently ignored."""
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return
    names = _QUERY_NAMES.get(id(route))
    if names is None:
        names = _QUERY_NAMES[id(route)] = frozenset(_query_names(dependant))
    unknown = [k for k in request.query_params if k not in names]
    if unknown:
        raise RequestValidationError(
            [
                {
                    "type": "extra_forbidden",
                    "loc": ("query", k),
                    "msg": "unknown query parameter"
                    + (f"; this endpoint takes {', '.join(sorted(names))}" if names else ""),
                    "input": request.query_params[k],
                }
                for k in unknown
            ]
        )


NoUnknownQuery = Depends(reject_unknown_query)
