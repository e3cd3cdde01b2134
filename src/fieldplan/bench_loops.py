"""A compute-only loop, serial and on all threads: the machine's own parallel ceiling.

The self-collision benchmark times it beside fieldplan's parallel queries, in
the same rounds, so a thread speed-up can be read against what the machine
gives at that moment (on a shared VM, anywhere from 1.1x to 1.9x on 2 cores).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True, inline="always")
def _work(i):
    x = 0.0
    for r in range(100):
        x = x * 0.999 + math.sin(i + r)
    return x


@njit(cache=True, nogil=True)
def loop_serial(n):
    """(n,) values of a sin recurrence, one thread (~1 µs each)."""
    out = np.empty(n)
    for i in range(n):
        out[i] = _work(i)
    return out


@njit(cache=True, nogil=True, parallel=True)
def loop_parallel(n):
    """:func:`loop_serial` on all numba threads."""
    out = np.empty(n)
    for i in prange(n):
        out[i] = _work(i)
    return out
