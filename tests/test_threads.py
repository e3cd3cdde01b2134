"""Batch queries on the thread pool: the same answers for every thread count and block layout."""

from __future__ import annotations

import numpy as np
import pytest

from fieldplan import _core
from fieldplan.errors import ConfigurationError

BLOCK = _core.BLOCK


@pytest.fixture
def threads():
    """Set the pool's size for a test; restored afterwards."""
    before = _core.num_threads()
    yield _core.set_num_threads
    _core.set_num_threads(before)


@pytest.mark.parametrize("N", [0, 1, BLOCK - 1, BLOCK, BLOCK + 3, 5 * BLOCK + 1])
def test_parallel_queries_equal_serial_for_any_thread_count(panda, threads, N):
    rng = np.random.default_rng(N)
    Q = rng.uniform(panda.robot.lower_limits, panda.robot.upper_limits, (N, panda.robot.n_dof))
    hit = panda.check_batch(Q, scope="self")
    d = panda.distance_batch(Q, scope="self")
    pd = panda.pair_distances(Q, scope="self")
    T = panda.kinematics.fk(Q, parallel=False)
    for k in (1, 2, 3):
        threads(k)
        assert np.array_equal(panda.check_batch(Q, scope="self", parallel=True), hit)
        dp = panda.distance_batch(Q, scope="self", parallel=True)
        assert np.array_equal(dp.distances, d.distances) and np.array_equal(dp.pair_index, d.pair_index)
        assert np.array_equal(dp.points_a, d.points_a, equal_nan=True)
        pp = panda.pair_distances(Q, scope="self", parallel=True)
        assert np.array_equal(pp.distances, pd.distances) and np.array_equal(pp.points_b, pd.points_b)
        assert np.array_equal(panda.kinematics.fk(Q, parallel=True), T)


@pytest.mark.parametrize("parallel", [False, True])
def test_a_bad_value_in_any_block_is_named(panda, threads, parallel):
    """Every block is checked as it is claimed; the error names the first bad value of the call."""
    threads(2)
    Q = np.tile((panda.robot.lower_limits + panda.robot.upper_limits) / 2, (4 * BLOCK, 1))
    panda.distance_batch(Q, parallel=parallel)  # no error
    Q[3 * BLOCK + 2, 3] = np.nan
    Q[2 * BLOCK + 1, 5] = np.inf
    for query in (lambda: panda.check_batch(Q, parallel=parallel),
                  lambda: panda.distance_batch(Q, parallel=parallel),
                  lambda: panda.pair_distances(Q, parallel=parallel)):
        with pytest.raises(ConfigurationError, match=rf"q\[{2 * BLOCK + 1}, 5\] = inf"):
            query()


def test_the_pool_size_can_be_set_and_must_be_positive(threads):
    threads(3)
    assert _core.num_threads() == 3
    with pytest.raises(ValueError, match=">= 1"):
        _core.set_num_threads(0)
