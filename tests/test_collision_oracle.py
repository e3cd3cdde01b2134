"""Self-collision verdicts and distances against pinocchio + coal on the same hulls."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import erd_path, need

from fieldplan.app.peers import CoalPeer
from fieldplan.collision import CollisionChecker

need("coal")
need("pinocchio")

ROBOTS = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf"),
}
N_CONFIGS = 5000
NEAR_CONTACT = 1e-6  # [m] verdicts may differ only this close to contact
DIST_TOL = 1e-6  # [m]


def random_configurations(checker, n, seed):
    lo = np.maximum(checker.robot.lower_limits, -np.pi)
    hi = np.minimum(checker.robot.upper_limits, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (n, checker.robot.n_dof))


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_self_collision_matches_coal(robot):
    urdf, srdf = ROBOTS[robot]
    checker = CollisionChecker(erd_path(urdf), srdf=erd_path(srdf))
    peer = CoalPeer(checker, gjk_tolerance=1e-10, epa_tolerance=1e-7)
    assert len(peer.pairs) > 0
    Q = random_configurations(checker, N_CONFIGS, seed=11)
    Q_pin = [peer.configuration(q) for q in Q]
    coal_hit = np.array([peer.in_collision(q) for q in Q_pin])
    coal_dist = np.array([peer.min_distance(q)[0] for q in Q_pin])

    ours = checker.distance_batch(Q)
    hit = checker.check_batch(Q)
    near = np.abs(coal_dist) < NEAR_CONTACT
    assert not np.any((hit != coal_hit) & ~near)
    assert np.array_equal(hit, ours.in_collision)
    assert np.max(np.abs(ours.distances - coal_dist)) < DIST_TOL
    # both colliding and free configurations were exercised
    assert 0 < coal_hit.sum() < N_CONFIGS


def test_pair_distances_match_coal_per_pair():
    urdf, srdf = ROBOTS["panda"]
    checker = CollisionChecker(erd_path(urdf), srdf=erd_path(srdf))
    peer = CoalPeer(checker, gjk_tolerance=1e-10, epa_tolerance=1e-7)
    Q = random_configurations(checker, 200, seed=5)
    ours = checker.pair_distances(Q)
    theirs = np.array([peer.pair_distances(peer.configuration(q)) for q in Q])
    assert np.max(np.abs(ours.distances - theirs)) < DIST_TOL
    gap = np.linalg.norm(ours.points_a - ours.points_b, axis=-1)
    assert np.allclose(gap, np.abs(ours.distances), atol=1e-7)
