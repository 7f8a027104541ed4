"""The optional numba accelerator (the ``fast`` extra), shared by the engine's kernels.

``numba`` is the module or None; ``HAVE_NUMBA`` says which; ``njit(**options)`` is
``numba.njit(**options)`` typed as returning the function it compiles.  Every numba kernel has
a numpy twin that runs when numba is absent.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

numba: Any
try:  # optional accelerator
    import numba
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None

HAVE_NUMBA = numba is not None

_F = TypeVar("_F", bound=Callable[..., Any])


def njit(**options: Any) -> Callable[[_F], _F]:
    """``numba.njit(**options)``, typed as returning the function it compiles."""
    return cast(Callable[[_F], _F], numba.njit(**options))
