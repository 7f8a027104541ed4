"""Base model of every request and response schema."""

from __future__ import annotations

import math
from contextlib import contextmanager
from contextvars import ContextVar
from typing import TypeVar

from pydantic import BaseModel, ConfigDict

_T = TypeVar("_T")
_M = TypeVar("_M", bound=BaseModel)


def filled(value: _T | None) -> _T:
    """A value known to be set at this point (a field that validation or the engine's
    ``__post_init__`` filled in, a relation that exists): narrows ``X | None`` to ``X``."""
    assert value is not None, "filled in by validation"
    return value


class StrictModel(BaseModel):
    """Unknown fields are errors, NaN and infinities are rejected (finite JSON numbers only),
    and types are strict: ``true`` or ``"40"`` is no number (an integer is a valid float)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class ResponseModel(BaseModel):
    model_config = ConfigDict(allow_inf_nan=True)


_limits_on: ContextVar[bool] = ContextVar("rotorphase_limits_on", default=True)


def check_to_engine(model: _M) -> _M:
    """``model`` once ``model.to_engine()`` builds: the engine's own checks (``GeometryError``,
    ``RangeError``, ...) become the validation error, with their message."""
    try:
        model.to_engine()  # type: ignore[attr-defined]
    except ValueError as exc:
        raise ValueError(str(exc)) from None
    return model


def limit(name: str) -> float:
    """The configured limit ``name`` (e.g. ``max_budget``); infinite inside
    :func:`stored_payload`, where an already accepted request is read back."""
    from ..settings import get_settings

    return getattr(get_settings(), name) if _limits_on.get() else math.inf


@contextmanager
def stored_payload():
    """Validate a stored request without the admission limits (they may have changed since
    the job was accepted)."""
    token = _limits_on.set(False)
    try:
        yield
    finally:
        _limits_on.reset(token)


class LimitError(ValueError):
    """A request exceeds a configured limit; the message names the limit."""


def limit_message(what: str, value, limit_name: str, limit) -> str:
    env = "ROTORPHASE_" + limit_name.upper()
    return f"{what} {value} exceeds the limit {limit_name}={limit} (set by {env})"


def check_limit(what: str, value: float, limit_name: str) -> None:
    """Raise :class:`LimitError` naming the limit if ``value`` exceeds ``limit_name``."""
    cap = limit(limit_name)
    if value > cap:
        raise LimitError(limit_message(what, value, limit_name, cap))


class Problem(BaseModel):
    """An error response: ``detail`` is a message or FastAPI's list of validation errors."""

    detail: str | list | dict
