"""A compute-only loop, serial and on all threads: the machine's own parallel ceiling.

The self-collision benchmark times it beside fieldplan's parallel queries, in
the same rounds, so a thread speed-up can be read against what the machine
gives at that moment (on a shared VM, anywhere from 1.1x to 1.9x on 2 cores).
Its threads claim their work like fieldplan's drivers, so a core slowed by a
neighbour lowers the ceiling only by the work that core loses.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..collision.work_sharing import claim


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
def loop_parallel(n, nthreads):
    """:func:`loop_serial` on ``nthreads`` numba threads, which claim blocks of 8 values from one
    counter as fieldplan's drivers do (:mod:`fieldplan.collision.work_sharing`)."""
    out = np.empty(n)
    counter = np.zeros(1, dtype=np.int64)
    for _t in prange(nthreads):
        s = claim(counter, np.int64(8))
        while s < n:
            for i in range(s, min(n, s + 8)):
                out[i] = _work(i)
            s = claim(counter, np.int64(8))
    return out
