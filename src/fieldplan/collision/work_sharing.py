"""Dynamic work sharing for the parallel batch drivers.

Every thread claims the next block of configurations from one shared
counter (an atomic fetch-and-add) until none are left, so a thread that
starts late (an idle core wakes slowly on a VM) or runs on a busier core
simply takes fewer blocks. A static split makes every call wait for its
slowest thread instead: on the 2-core Panda check, each parallel call
after a serial one, 1.51-1.74x against 1.87-1.91x for claimed blocks in
the same rounds.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["BLOCK", "claim", "next_block"]

#: Configurations per claimed block: a multiple of the drivers' trig chunk.
#: Smaller blocks share more cache lines of the output between threads (32
#: booleans are half a line) and cost more claims; larger ones leave more
#: work to the last thread. On the Panda check, 2 threads against 1 in the
#: same rounds: 1.69-1.81x at 32, 1.68-1.82x at 64, 1.76-1.89x at 128,
#: 1.74-1.84x at 256.
BLOCK = 128


@intrinsic
def claim(typingctx, arr, inc):
    """Atomically add ``inc`` to ``arr[0]`` (int64 array) and return its previous value (jitted code only)."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64 and inc == types.int64):
        return None

    def codegen(context, builder, signature, args):
        data = context.make_array(signature.args[0])(context, builder, args[0]).data
        return builder.atomic_rmw("add", data, args[1], "monotonic")  # on arr[0]

    return types.int64(arr, inc), codegen


@njit(cache=True, nogil=True, _nrt=False)  # allocates nothing: no reference counting
def next_block(claims, Q, Qt, bounds):
    """Claim the next block of rows of ``Q`` (N, n_dof): (start, stop), stop == start when none is left.

    ``claims`` (2,) int64, shared by the threads of one call and zero at its
    start: the first unclaimed row, and a flag set when a block was refused.
    The block's configurations are copied as columns 0 .. stop - start of
    ``Qt`` (n_dof, >= BLOCK), the layout the drivers' vectorised trig reads,
    and checked on the way: a block holding a value that is not finite or
    lies outside ``bounds`` (2, n_dof) = (lowest, highest) is skipped and
    flagged in ``claims[1]``, so the caller can raise instead of computing
    on it.
    """
    N = Q.shape[0]
    lo = bounds[0]
    hi = bounds[1]
    while True:
        s = claim(claims, np.int64(BLOCK))
        if s >= N:
            return N, N
        e = min(N, s + BLOCK)
        ok = True
        for n in range(s, e):
            for j in range(Q.shape[1]):
                x = Q[n, j]
                ok &= (x >= lo[j]) & (x <= hi[j]) & (x - x == 0.0)  # x - x: NaN for inf and NaN
                Qt[j, n - s] = x
        if ok:
            return s, e
        claims[1] = 1
