import numpy as np
import pytest

from engine.atmosphere import isa


@pytest.fixture
def air():
    """ISA + 8 K at 25 m (paper Table 3)."""
    return isa(25.0, 8.0)


def db_error(a, b):
    return 20.0 * np.log10(np.abs(a) / np.abs(b))
