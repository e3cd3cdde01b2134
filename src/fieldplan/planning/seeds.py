"""The native planners' 64-bit seeds, derived from a caller's seed by numpy's SeedSequence."""

from __future__ import annotations

import functools

import numpy as np
from numpy.random import SeedSequence  # at import: in a first plan it would use that plan's budget


def seed_state(sequence: SeedSequence) -> int:
    """The first 64-bit integer, in [0, 2**64), that ``sequence`` generates."""
    return int(sequence.generate_state(1, np.uint64)[0])


def native_seed(seed: int | np.integer | None) -> int:
    """The core's seed of a run seeded ``seed``: derived from it, or a fresh random one for None."""
    return _derived(seed) if seed is not None else seed_state(SeedSequence())


@functools.lru_cache(maxsize=1024)
def _derived(seed: int | np.integer) -> int:
    return seed_state(SeedSequence(seed))
