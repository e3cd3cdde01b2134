"""Read-only arrays: what frozen records and results hand out, so that no caller changes them."""

from __future__ import annotations

import numpy as np


def readonly(a) -> np.ndarray:
    """``a`` as an array (itself when it is one), made read-only."""
    a = np.asarray(a)
    a.setflags(write=False)
    return a


def readonly_copy(a) -> np.ndarray:
    """A read-only float64 copy of ``a``."""
    return readonly(np.array(a, dtype=float))
