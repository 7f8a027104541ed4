"""Job kinds: a registry mapping a kind name to its handler, separate from the queue.

A handler is ``handler(payload: dict, progress: Progress) -> dict | (dict, dict)``: it gets the
job's JSON payload and a progress callback, and returns the result (and optionally the
artifacts, e.g. footprint grids). It must be deterministic in its payload (a rerun after a
crash recomputes the same thing). ``progress(fraction, message)`` raises
:class:`~service.progress.JobCancelled` when the job was cancelled; handlers let it propagate.

The physics kinds live in :mod:`service.kinds.physics` (imported lazily, so the queue and its
tests never import the engine); extra modules come from ``ROTORPHASE_KIND_MODULES``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from ..progress import Progress

Handler = Callable[[dict, Progress], object]

_REGISTRY: dict[str, Handler] = {}

#: Modules imported by :func:`load_kinds` whatever the settings say.
BUILTIN_MODULES = ("service.kinds.physics",)


class UnknownKind(KeyError):
    """No handler is registered for a job's kind."""


def register(kind: str) -> Callable[[Handler], Handler]:
    """Decorator registering ``handler`` for ``kind``."""

    def deco(fn: Handler) -> Handler:
        _REGISTRY[kind] = fn
        return fn

    return deco


def get_handler(kind: str) -> Handler:
    try:
        return _REGISTRY[kind]
    except KeyError:
        raise UnknownKind(f"no handler registered for job kind {kind!r}") from None


def registered() -> list[str]:
    return sorted(_REGISTRY)


def load_kinds(extra_modules=(), builtin: bool = True) -> list[str]:
    """Import the modules that register kinds; returns the registered kind names."""
    for name in (BUILTIN_MODULES if builtin else ()) + tuple(extra_modules):
        importlib.import_module(name)
    return registered()
