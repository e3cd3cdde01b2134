"""Certified segment validation: bounds, known answers, thin obstacles, errors."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
from conftest import erd_path
from planning_worlds import WALL, world

from fieldplan.collision import CollisionChecker
from fieldplan.errors import ParameterError, ShapeError
from fieldplan.geometry.scene import Box, Scene
from fieldplan.planning.motion import motion_bounds, path_clearance, path_is_free, segment_is_free


@pytest.fixture(scope="module")
def wall2():
    return world(WALL, dof=2)


@pytest.mark.parametrize("bounds", ["weighted", "min", "pair"])
def test_segment_through_wall_collides_at_first_contact_region(wall2, bounds):
    s = segment_is_free(wall2, [-0.5, 0.0], [0.5, 0.0], bounds=bounds)
    assert not s.free and s.certified
    # contact starts at x = -0.1 (t = 0.4) and ends at x = 0.1 (t = 0.6)
    assert 0.4 <= s.t_collision <= 0.6
    assert s.n_distance_queries > 0
    # the weighted check tries padded boolean checks first; the others use distances alone
    assert (s.n_collision_queries > 0) == (bounds == "weighted")


@pytest.mark.parametrize("bounds", ["weighted", "min", "pair"])
def test_segment_past_wall_is_certified_free(wall2, bounds):
    # passes 1 cm above the wall top (y = 0.5 + r 0.05 + 0.01)
    s = segment_is_free(wall2, [-0.5, 0.56], [0.5, 0.56], bounds=bounds)
    assert s.free and s.certified and s.t_collision is None
    assert s.min_distance == pytest.approx(0.01, abs=1e-9)


def test_grazing_contact_is_collision(wall2):
    # exactly touching at the top: distance 0 <= padding + CONTACT_TOL
    s = segment_is_free(wall2, [-0.5, 0.55], [0.5, 0.55])
    assert not s.free


def test_certified_rejects_thin_obstacle_that_resolution_misses():
    # a 2 mm sheet at x = 0 against a sphere of radius 1 mm: samples 0.1 apart straddle it
    chk = world([("sheet", (0.002, 1.0, 1.0), (0.0, 0.0, 0.0))], dof=2, radius=0.001)
    a, b = [-0.25, 0.0], [0.25, 0.0]
    coarse = segment_is_free(chk, a, b, method="resolution", resolution=0.1)
    assert coarse.free and not coarse.certified  # samples at x = -0.05, 0.05 are clear
    cert = segment_is_free(chk, a, b)
    assert not cert.free and cert.certified
    assert 0.4 < cert.t_collision < 0.6


def test_resolution_method_finds_wide_collisions(wall2):
    s = segment_is_free(wall2, [-0.5, 0.0], [0.5, 0.0], method="resolution", resolution=0.05)
    assert not s.free and s.n_collision_queries > 0 and s.n_distance_queries == 0
    assert s.t_collision == pytest.approx(0.4)  # touching at x = -0.1 counts


def test_zero_length_segment(wall2):
    assert segment_is_free(wall2, [-0.5, 0.0], [-0.5, 0.0]).free
    assert not segment_is_free(wall2, [0.0, 0.0], [0.0, 0.0]).free


def test_cached_motion_bounds_let_their_checker_go():
    """The cache is keyed weakly by the checker: a checker that planned is freed with its last
    reference, without waiting for the garbage collector."""
    chk = world(WALL, dof=2)
    path_is_free(chk, [[-0.5, -0.4], [-0.5, 0.4]])  # fills the cache
    gone = weakref.ref(chk)
    gc.disable()
    try:
        del chk
        assert gone() is None
    finally:
        gc.enable()


def test_prismatic_link_rates_are_one(wall2):
    mb = motion_bounds(wall2)
    l1 = wall2.robot.link_index["l1"]
    np.testing.assert_allclose(mb.link_rates[:, l1], [1.0, 1.0])
    np.testing.assert_allclose(mb.pair_rates, [[1.0, 1.0]])  # the obstacle adds nothing


def test_revolute_bound_covers_true_point_speed(erd_path):
    from fieldplan.collision import CollisionChecker

    chk = CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"),
        srdf=erd_path("panda_description/srdf/panda.srdf"),
    )
    mb = motion_bounds(chk)
    kin = chk.kinematics
    rng = np.random.default_rng(0)
    Q = rng.uniform(chk.robot.lower_limits, chk.robot.upper_limits, (20, chk.robot.n_dof))
    for name, hull in chk.convex_hulls.items():
        link = kin.link_index(name)
        pts = hull.points[hull.vertices]
        J = kin.point_jacobians(Q, [link] * len(pts), pts)  # (N, K, 3, n)
        speed = np.linalg.norm(J, axis=2).max(axis=(0, 1))  # (n,) per joint
        assert np.all(speed <= mb.link_rates[:, link] + 1e-12), name


def test_segment_body_rates_cover_true_point_speeds(panda_boxes):
    # the per-segment bound of each body (FK at both ends, distances to the joint axes) against
    # the speed |J(q(t)) dq| of its hull vertices, densely along random short and long segments
    chk = panda_boxes
    kin = chk.kinematics
    rng = np.random.default_rng(2)
    lo, hi = chk.robot.lower_limits, chk.robot.upper_limits
    t = np.linspace(0.0, 1.0, 201)[:, None]
    for scale in (0.05, 0.5, 3.0):
        for _ in range(4):
            a = rng.uniform(lo, hi)
            b = np.clip(a + rng.normal(0.0, scale, a.shape), lo, hi)
            rates = chk._native.segment_body_rates(a, b)
            Q = a + t * (b - a)
            for m, name in enumerate(chk.body_links):
                hull = chk.convex_hulls[name]
                pts = hull.points[hull.vertices]
                J = kin.point_jacobians(Q, [kin.link_index(name)] * len(pts), pts)  # (N, K, 3, n)
                speed = np.linalg.norm(J @ (b - a), axis=2).max()
                assert speed <= rates[m] * (1 + 1e-9) + 1e-12, (name, scale, speed, rates[m])


def test_bound_certifies_no_false_free_on_random_segments():
    # random short segments among boxes: certified free => dense samples free
    chk = world([("a", (0.3, 0.3, 0.3), (0.2, 0.1, 0.0)), ("b", (0.1, 0.6, 0.2), (-0.4, -0.2, 0.0))], dof=3)
    rng = np.random.default_rng(1)
    n_free = 0
    for _ in range(30):
        a = rng.uniform(-0.9, 0.9, 3)
        b = np.clip(a + rng.normal(0, 0.3, 3), -1, 1)
        s = segment_is_free(chk, a, b)
        dense = segment_is_free(chk, a, b, method="resolution", resolution=1e-3)
        if s.free:
            n_free += 1
            assert dense.free
        if not dense.free:
            assert not s.free
    assert n_free > 5


def test_path_is_free_reports_first_bad_segment(wall2):
    path = [[-0.5, 0.0], [-0.5, 0.7], [0.5, 0.7], [0.5, 0.0], [-0.5, 0.0]]
    r = path_is_free(wall2, path)
    assert not r.free and r.first_bad_segment == 3
    assert len(r.segments) == 4
    ok = path_is_free(wall2, path[:4])
    assert ok.free and ok.first_bad_segment is None
    assert ok.min_distance > 0.1


def test_errors(wall2):
    with pytest.raises(ParameterError):
        segment_is_free(wall2, [0, 0], [1, 0], method="exact")
    with pytest.raises(ParameterError):
        segment_is_free(wall2, [0, 0], [1, 0], method="resolution", resolution=0.0)
    with pytest.raises(ParameterError):
        segment_is_free(wall2, [0, 0], [1, 0], bounds="loose")
    with pytest.raises(ParameterError):
        segment_is_free(wall2, [0, 0], [1, 0], max_samples=1)
    with pytest.raises(ShapeError):
        segment_is_free(wall2, [0, 0], [[1, 0]])
    with pytest.raises(ShapeError):
        path_is_free(wall2, np.zeros((3, 3)))


def test_sample_cap_gives_uncertified_not_free(wall2):
    s = segment_is_free(wall2, [-0.5, 0.5501], [0.5, 0.5501], max_samples=20)
    assert not s.free and not s.certified and s.t_collision is None


# ------------------------------------------------------------------ certified path clearance


def _dense_min(checker, P, samples=4001):
    """Least distance at `samples` evenly spaced points of every segment: at least the true minimum."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    return min(float(checker.distance_batch(a + t * (b - a)).distances.min()) for a, b in zip(P[:-1], P[1:]))


def test_path_clearance_of_a_pass_above_the_wall(wall2):
    # 1 cm above the wall top along the first segment, then away from it
    c = path_clearance(wall2, [[-0.5, 0.56], [0.5, 0.56], [0.5, 0.9]], tol=1e-4)
    assert 0.01 - 1e-4 <= c.lower <= 0.01 <= c.upper <= c.lower + 1e-4
    assert c.n_distance_queries > 0


def test_path_clearance_of_a_colliding_path_is_minus_infinity(wall2):
    c = path_clearance(wall2, [[-0.5, 0.0], [0.5, 0.0]])
    assert c.lower == -np.inf and c.upper <= 0.0


@pytest.fixture(scope="module")
def panda_boxes():
    scene = Scene()
    scene.add("table", Box((1.0, 1.0, 0.05)), position=(0.5, 0.0, -0.03))
    scene.add("post", Box((0.08, 0.08, 0.6)), position=(0.45, 0.25, 0.3))
    scene.add("shelf", Box((0.3, 0.5, 0.02)), position=(0.5, -0.2, 0.55))
    return CollisionChecker(erd_path("panda_description/urdf/panda.urdf"),
                            srdf=erd_path("panda_description/srdf/panda.srdf"), scene=scene)


def test_path_clearance_brackets_the_dense_minimum_on_panda_paths(panda_boxes):
    chk = panda_boxes
    rng = np.random.default_rng(5)
    lo, hi = chk.robot.lower_limits, chk.robot.upper_limits
    tol, checked = 1e-4, 0
    while checked < 6:
        q0 = rng.uniform(lo, hi)
        P = np.clip(q0 + np.cumsum(rng.normal(0.0, 0.15, (3, chk.robot.n_dof)), axis=0), lo, hi)
        P = np.vstack([q0, P])
        dense = _dense_min(chk, P)
        c = path_clearance(chk, P, tol=tol)
        if not path_is_free(chk, P).free:
            assert c.lower == -np.inf
            continue
        checked += 1
        # certified: never above the true minimum (hence below every sample), and within tol of a
        # distance that occurs on the path; the dense grid is within 0.5 mm of the true minimum
        assert c.lower <= dense
        assert c.lower <= c.upper <= c.lower + tol
        assert dense - c.lower <= tol + 5e-4
