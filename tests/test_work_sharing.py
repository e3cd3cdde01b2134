"""Blocks claimed from a shared counter (fieldplan.collision.work_sharing) and the parallel drivers built on them."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from conftest import erd_path
from numba import njit, prange

from fieldplan.collision import batch
from fieldplan.collision import CollisionChecker
from fieldplan.collision.work_sharing import BLOCK, next_block

UNBOUNDED = np.array([[-np.inf] * 3, [np.inf] * 3])


def _blocks(Q, bounds):
    """Every block next_block hands out, in order, with its transposed copy; and the claims at the end."""
    claims = np.zeros(2, dtype=np.int64)
    Qt = np.full((3, BLOCK), np.nan)
    out = []
    s, e = next_block(claims, Q, Qt, bounds)
    while s < e:
        out.append((s, e, Qt[:, : e - s].copy()))
        s, e = next_block(claims, Q, Qt, bounds)
    assert (s, e) == (len(Q), len(Q)) and next_block(claims, Q, Qt, bounds) == (len(Q), len(Q))  # stays exhausted
    return out, claims


@pytest.mark.parametrize("N", [0, 1, BLOCK - 1, BLOCK, BLOCK + 1, 5 * BLOCK + 7])
def test_blocks_cover_every_row_once_transposed(N):
    Q = np.random.default_rng(N).normal(size=(N, 3))
    blocks, claims = _blocks(Q, UNBOUNDED)
    assert [(s, e) for s, e, _ in blocks] == [(s, min(N, s + BLOCK)) for s in range(0, N, BLOCK)]
    for s, e, Qt in blocks:
        np.testing.assert_array_equal(Qt, Q[s:e].T)
    assert claims[1] == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1.5, -1.5])
def test_a_block_with_a_bad_value_is_skipped_and_flagged(bad):
    bounds = np.array([[-1.0, -np.inf, -1.0], [1.0, np.inf, 1.0]])
    Q = np.zeros((3 * BLOCK + 2, 3))
    Q[:, 1] = 1e300  # within (-inf, inf)
    Q[BLOCK + 7, 2 if abs(bad) == 1.5 else 1] = bad
    Q[BLOCK + 8, 0] = 1.0  # on the bound: accepted
    blocks, claims = _blocks(Q, bounds)
    assert [s for s, _, _ in blocks] == [0, 2 * BLOCK, 3 * BLOCK]
    assert claims[1] == 1
    Q[BLOCK + 7] = 0.0
    blocks, claims = _blocks(Q, bounds)
    assert len(blocks) == 4 and claims[1] == 0


@njit(parallel=True)
def _claims(Q, nthreads):
    visits = np.zeros(Q.shape[0], dtype=np.int64)
    claims = np.zeros(2, dtype=np.int64)
    bounds = np.zeros((2, Q.shape[1]))
    for _t in prange(nthreads):
        Qt = np.empty((Q.shape[1], BLOCK))
        s, e = next_block(claims, Q, Qt, bounds)
        while s < e:
            for n in range(s, e):
                visits[n] += 1
            s, e = next_block(claims, Q, Qt, bounds)
    return visits


def test_concurrent_claims_never_share_a_block():
    """Every thread claims as fast as it can: a non-atomic counter would hand out some blocks twice."""
    Q = np.zeros((BLOCK * 20000 + 5, 1))
    for _ in range(3):
        visits = _claims(Q, numba.get_num_threads())
        assert visits.min() == 1 and visits.max() == 1


@pytest.fixture(scope="module")
def panda():
    return CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"), srdf=erd_path("panda_description/srdf/panda.srdf")
    )


@pytest.mark.parametrize("N", [BLOCK + 3, 5 * BLOCK + 1])
def test_parallel_queries_equal_serial_for_any_thread_count(panda, N):
    rng = np.random.default_rng(N)
    Q = rng.uniform(panda.robot.lower_limits, panda.robot.upper_limits, (N, panda.robot.n_dof))
    hit = panda.check_batch(Q, scope="self")
    d = panda.distance_batch(Q, scope="self")
    args = (Q, panda.kinematics.arrays, panda._packed.arrays, panda._plans["self"])
    D, A, _ = batch.all_distances(*args)
    before = numba.get_num_threads()
    try:
        for k in range(1, before + 1):
            numba.set_num_threads(k)
            assert np.array_equal(panda.check_batch(Q, scope="self", parallel=True), hit)
            dp = panda.distance_batch(Q, scope="self", parallel=True)
            assert np.array_equal(dp.distances, d.distances)
            assert np.array_equal(dp.points_a, d.points_a)
            Dp, Ap, _ = batch.all_distances(*args, parallel=True)
            assert np.array_equal(Dp, D) and np.array_equal(Ap, A, equal_nan=True)
    finally:
        numba.set_num_threads(before)


def test_machine_ceiling_loop_claims_every_value_once():
    from fieldplan.app.bench_loops import loop_parallel, loop_serial

    ref = loop_serial(1001)
    for k in range(1, numba.get_num_threads() + 1):
        np.testing.assert_array_equal(loop_parallel(1001, k), ref)


def test_thread_buffers_are_made_once_per_scope(panda):
    """Each thread has its own slot of buffers, static bodies filled in once, reused by later calls."""
    Q = np.tile((panda.robot.lower_limits + panda.robot.upper_limits) / 2, (3 * BLOCK, 1))
    panda.check_batch(Q, scope="self", parallel=True)
    buf = panda._buffers["self"]
    assert batch.slots(buf) == max(1, batch.threads_for(True, len(Q)))
    assert batch.threads_for(True, BLOCK) == 0  # one block: the serial driver
    panda.distance_batch(Q, scope="self", parallel=True)
    panda.check_batch(Q, scope="self")
    assert panda._buffers["self"] is buf


@pytest.mark.parametrize("N", [0, 1])
def test_threaded_drivers_on_fewer_configurations_than_threads(panda, N):
    """The threaded drivers themselves (the wrappers send so few configurations to the serial ones)."""
    Q = np.tile((panda.robot.lower_limits + panda.robot.upper_limits) / 2, (N, 1))
    kin, pk, plan = panda.kinematics.arrays, panda._packed.arrays, panda._plans["self"]
    bounds = np.array([panda.robot.lower_limits, panda.robot.upper_limits])
    buf = batch.buffers(kin, pk, plan, 2)
    hit = batch.any_collision_par_nb(Q, bounds, np.zeros(2, np.int64), kin, pk, plan, 0.0, 2, buf)
    d = batch.min_distance_par_nb(Q, bounds, np.zeros(2, np.int64), kin, pk, plan, 2, buf)[0]
    D = batch.all_distances_par_nb(Q, bounds, np.zeros(2, np.int64), kin, pk, plan, np.full(len(plan.pairs), np.inf),
                                   2, buf)[0]
    assert np.array_equal(hit, panda.check_batch(Q, scope="self"))
    assert np.array_equal(d, panda.distance_batch(Q, scope="self").distances)
    assert np.array_equal(D, panda.pair_distances(Q, scope="self").distances)


@pytest.mark.parametrize("parallel", [False, True])
def test_batch_drivers_refuse_bad_values_without_a_checker(panda, parallel):
    """Called directly, the drivers raise rather than compute on a NaN (bounds None: finiteness only)."""
    from fieldplan.errors import ConfigurationError

    Q = np.tile((panda.robot.lower_limits + panda.robot.upper_limits) / 2, (3 * BLOCK, 1))
    args = (panda.kinematics.arrays, panda._packed.arrays, panda._plans["self"])
    batch.min_distance(Q, *args, parallel=parallel)  # no error
    Q[2 * BLOCK + 1, 3] = np.nan
    for query in (lambda: batch.any_collision(Q, *args, 0.0, parallel=parallel),
                  lambda: batch.min_distance(Q, *args, parallel=parallel),
                  lambda: batch.all_distances(Q, *args, parallel=parallel),
                  lambda: batch.pair_collisions(Q, *args, 0.0),
                  lambda: batch.clearance_radius(Q, *args, np.ones(len(args[2].pairs)), 0.0)):
        with pytest.raises(ConfigurationError, match="not finite or lies outside"):
            query()
