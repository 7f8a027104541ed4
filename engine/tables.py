"""CSV tables given as text (reading files is the caller's job: the engine does no I/O)."""

from __future__ import annotations

import io
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray


def parse_csv_table(
    text: str,
    what: str,
    required: Iterable[str] = (),
    error: type[Exception] = ValueError,
) -> tuple[NDArray[np.void], tuple[str, ...]]:
    """Parse CSV text with a header row into a 1-D structured float array.

    ``what`` names the table in messages ("blade", "polar", ...); ``required`` columns must be
    present; ``error`` is the exception class raised for bad input. Returns ``(data, names)``.
    """
    try:
        data = np.genfromtxt(
            io.StringIO(text), delimiter=",", names=True, dtype=float, autostrip=True
        )
    except ValueError as exc:  # ragged rows
        raise error(f"{what} CSV could not be parsed: {exc}") from None
    names = data.dtype.names or ()
    missing = set(required) - set(names)
    if missing:
        raise error(f"{what} CSV lacks column(s): {', '.join(sorted(missing))}")
    out: NDArray[np.void] = np.atleast_1d(data)
    return out, tuple(names)
