"""Base model of every request and response schema."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class StrictModel(BaseModel):
    """Unknown fields are errors, NaN and infinities are rejected (finite JSON numbers only)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ResponseModel(BaseModel):
    model_config = ConfigDict(allow_inf_nan=True)


class LimitError(ValueError):
    """A request exceeds a configured limit; the message names the limit."""


def limit_message(what: str, value, limit_name: str, limit) -> str:
    env = "ROTORPHASE_" + limit_name.upper()
    return f"{what} {value} exceeds the limit {limit_name}={limit} (set by {env})"


class Problem(BaseModel):
    """An error response: ``detail`` is a message or FastAPI's list of validation errors."""

    detail: str | list | dict
