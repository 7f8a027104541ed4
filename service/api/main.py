"""The FastAPI application: ``create_app(settings)``; ``rotorphase serve`` runs it."""

from __future__ import annotations

import math

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError

from engine import __version__ as engine_version

from ..crud import QueueFull
from ..db import StorageFault
from ..settings import Settings, get_settings, set_settings
from .middleware import BodyLimitMiddleware
from .routes import health, jobs, optimizations, presets, schedules, sweeps


def _finite(obj):
    """JSON-safe copy: non-finite floats (e.g. a NaN input echoed in an error) become strings."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


async def _validation_error(request: Request, exc: RequestValidationError):
    errors = []
    for e in exc.errors():
        e = dict(e)
        ctx = e.get("ctx")
        if ctx:  # exception objects in ctx are not JSON
            e["ctx"] = {
                k: (v if isinstance(v, (int, float, str, bool, type(None))) else str(v))
                for k, v in ctx.items()
            }
        e.pop("url", None)
        errors.append(e)
    body = _finite(
        jsonable_encoder(
            {"detail": errors}, custom_encoder={bytes: lambda b: b.decode("utf-8", "replace")}
        )
    )
    return JSONResponse(body, status_code=422)


async def _storage_error(request: Request, exc: Exception):
    """The database cannot take the request (gone, replaced, read-only, locked): 503, so that
    nothing is acknowledged that was not made durable."""
    why = str(exc) if isinstance(exc, StorageFault) else f"database error: {exc.orig}"  # type: ignore[attr-defined]
    settings = request.app.state.settings
    return JSONResponse(
        {"detail": f"the service cannot store the request now ({why}); retry later"},
        status_code=503,
        headers={"Retry-After": str(max(1, settings.retry_after_s))},
    )


async def _queue_full(request: Request, exc: Exception):
    return JSONResponse(
        {"detail": str(exc)},
        status_code=429,
        headers={"Retry-After": str(QueueFull.retry_after_s)},
    )


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the API for ``settings`` (default: the environment's)."""
    settings = settings or get_settings()
    set_settings(settings)
    app = FastAPI(
        title="rotorphase",
        version=engine_version,
        description="Rotor phase synchronisation for directional tonal-noise reduction: "
        "submit a vehicle, a flight condition and a target ground sector; a "
        "worker finds the rotor phase angles that make the sector quieter. "
        "Units are in the field names; angles are degrees.",
    )
    app.state.settings = settings
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StorageFault, _storage_error)
    app.add_exception_handler(QueueFull, _queue_full)
    app.add_exception_handler(OperationalError, _storage_error)
    for r in (
        optimizations.router,
        jobs.router,
        sweeps.router,
        schedules.router,
        presets.router,
        health.router,
    ):
        app.include_router(r)
    if settings.cors_origin_list:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origin_list,
            allow_methods=["GET", "POST", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "Last-Event-ID"],
        )
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    return app


def app_from_env() -> FastAPI:
    """``uvicorn --factory service.api.main:app_from_env``."""
    return create_app()
