"""Seeds of chunks and problems, derived from the job's seed and a position in the job.

Never from a worker's identity or the order in which chunks finish: a chunk
computes the same rows on any worker, in any run, with any number of workers.
"""

from __future__ import annotations

import numpy as np

from ..planning.seeds import seed_state


def derived_sequence(job_seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of item ``index`` (a chunk or a problem) of a job seeded ``job_seed``."""
    return np.random.SeedSequence(entropy=job_seed, spawn_key=(index,))


def derived_seed(job_seed: int, index: int) -> int:
    """A planner seed in [0, 2**63) for item ``index`` of a job seeded ``job_seed``."""
    return seed_state(derived_sequence(job_seed, index)) >> 1
