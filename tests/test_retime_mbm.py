"""Retimed MotionBenchMaker solutions: limits at 1 kHz, durations against toppra on the same path,
and the blended trajectories re-checked densely by pinocchio + coal (1 mm / 1 mrad)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MBM_ARCHIVE, erd_path, need, needs_mbm

from fieldplan import CollisionChecker, plan, retime
from fieldplan.io.moveit import (
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)

PER_FAMILY = 2
ACCELERATION = 10.0  # [rad/s^2]: the velocity limits bind on the longer segments


@pytest.fixture(scope="module")
def solutions():
    """(checker, plan result) of the first PER_FAMILY valid problems of every family."""
    urdf = erd_path("panda_description/urdf/panda.urdf")
    srdf = erd_path("panda_description/srdf/panda.srdf")
    out = []
    for problem in iter_mbm_problems(MBM_ARCHIVE, limit=PER_FAMILY + 1):
        checker = CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(load_allowed_collision_matrix(problem.scene)))
        checker.set_scene(load_planning_scene(problem.scene))
        req = load_motion_request(problem.request, checker.robot, clamp=True)
        if checker.check_collision(req.start) or checker.check_collision(req.goal):
            continue
        result = plan(checker, req.start, req.goal, seed=0)
        if result.success and sum(p[0].family == problem.family for p in out) < PER_FAMILY:
            out.append((problem, checker, result))
    assert len({p.family for p, _, _ in out}) == 7
    return out


@needs_mbm
def test_mbm_trajectories_within_limits_and_near_toppra(solutions):
    need("toppra")
    from test_retime import assert_within_limits

    from fieldplan.app.retime_peers import toppra_duration

    for problem, checker, result in solutions:
        where = f"{problem.family} {problem.index}"
        blended = retime(result, checker, max_acceleration=ACCELERATION)
        stopped = retime(result, checker, max_acceleration=ACCELERATION, max_deviation=0.0)
        assert_within_limits(blended)
        assert_within_limits(stopped)
        assert np.array_equal(stopped.sample(stopped.stop_times).positions, result.path[stopped.stop_waypoints]), where
        ref_stop = toppra_duration(stopped.path, stopped.max_velocity, stopped.max_acceleration)
        assert stopped.duration == pytest.approx(ref_stop, rel=2e-3), where
        ref_blend = toppra_duration(blended.path, blended.max_velocity, blended.max_acceleration)
        assert 0.97 * ref_blend <= blended.duration <= 1.05 * ref_blend, where
        assert blended.duration <= stopped.duration, where


@needs_mbm
def test_mbm_blended_trajectories_pass_the_dense_coal_check(solutions):
    need("coal")
    need("pinocchio")
    from fieldplan.app.peers import CoalPeer
    from fieldplan.app.retime_peers import dense_trajectory_samples

    for problem, checker, result in solutions:
        traj = retime(result, checker)
        # no more than the path's own; a blend that lowers it keeps it above the padding
        assert traj.clearance <= result.min_clearance
        assert traj.clearance == result.min_clearance or traj.clearance > checker.padding
        Q = dense_trajectory_samples(checker, traj)
        assert len(Q) > 1000
        peer = CoalPeer(checker)
        hits = [i for i, q in enumerate(Q) if peer.in_collision(peer.configuration(q))]
        assert not hits, f"{problem.family} {problem.index}: {len(hits)} of {len(Q)} samples collide"
        assert not checker.check_batch(Q).any()
