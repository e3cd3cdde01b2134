"""Helpers shared by the benchmark scripts (timing, configurations, the MBM archive)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

#: The MotionBenchMaker archive in ``shared/`` beside the repository.
MBM_ARCHIVE = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "mbm_panda" / "problems.tar.bz2"


def best_of(fn, repeats: int = 3) -> float:
    """Best wall time [s] of ``repeats`` calls of ``fn()``."""
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def random_configurations(checker, n: int, seed: int = 0) -> np.ndarray:
    """(n, n_dof) uniform configurations within the joint limits (continuous joints in [-pi, pi])."""
    lo = np.maximum(checker.robot.lower_limits, -np.pi)
    hi = np.minimum(checker.robot.upper_limits, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (n, checker.robot.n_dof))
