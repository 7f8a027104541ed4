"""Content hashes of engine inputs: the keys of the in-memory spectra caches."""

from __future__ import annotations

import hashlib
from dataclasses import fields, is_dataclass

import numpy as np

from . import __version__


def content_hash(*objects: object) -> str:
    """SHA-256 over every number and label of the given objects (dataclasses, arrays, tuples,
    dicts and scalars, recursively), plus the engine version."""
    h = hashlib.sha256()

    def feed(obj: object) -> None:
        if isinstance(obj, np.ndarray):
            h.update(str(obj.shape).encode())
            h.update(np.ascontiguousarray(obj, dtype=float).tobytes())
        elif is_dataclass(obj) and not isinstance(obj, type):
            h.update(type(obj).__name__.encode())
            for f in fields(obj):
                h.update(f.name.encode())
                feed(getattr(obj, f.name))
        elif isinstance(obj, dict):
            for k in sorted(obj):
                h.update(str(k).encode())
                feed(obj[k])
        elif isinstance(obj, (tuple, list)):
            h.update(b"(")
            for item in obj:
                feed(item)
            h.update(b")")
        elif hasattr(obj, "__dict__"):  # polar objects
            h.update(type(obj).__name__.encode())
            feed(dict(vars(obj)))
        else:
            h.update(repr(obj).encode())

    for obj in objects:
        feed(obj)
    h.update(__version__.encode())
    return h.hexdigest()
