"""Array type aliases used in the engine's annotations."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]
BoolArray = NDArray[np.bool_]
ComplexArray = NDArray[np.complex128]

__all__ = ["ArrayLike", "BoolArray", "ComplexArray", "FloatArray", "IntArray"]
