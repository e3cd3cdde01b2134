"""Robot-vs-world verdicts and distances against pinocchio + coal on MotionBenchMaker scenes."""

from __future__ import annotations

import numpy as np
from conftest import MBM_ARCHIVE, cloud_scene, need, needs_mbm

from fieldplan.app.peers import CoalPeer
from fieldplan.geometry.scene import PointCloud
from fieldplan.io.moveit import iter_mbm_problems, load_planning_scene

need("coal")
need("pinocchio")

N_CONFIGS = 2000
SCENES_PER_FAMILY = 3  # 7 families -> 21 scenes
NEAR_CONTACT = 1e-6  # [m]
DIST_TOL = 1e-6  # [m]


def assert_world_matches_coal(checker, Q, where=""):
    """Robot-vs-world verdicts and distances of ``checker`` at ``Q`` against coal; returns coal's verdicts."""
    peer = CoalPeer(checker, scope="world", gjk_tolerance=1e-10, epa_tolerance=1e-7)
    Q_pin = [peer.configuration(q) for q in Q]
    coal_hit = np.array([peer.in_collision(q) for q in Q_pin])
    coal_dist = np.array([peer.min_distance(q)[0] for q in Q_pin])
    hit = checker.check_batch(Q, scope="world")
    ours = checker.distance_batch(Q, scope="world")
    near = np.abs(coal_dist) < NEAR_CONTACT
    assert not np.any((hit != coal_hit) & ~near), where
    assert np.array_equal(hit, ours.in_collision), where
    assert np.max(np.abs(ours.distances - coal_dist)) < DIST_TOL, where
    return coal_hit


@needs_mbm
def test_world_collision_matches_coal_on_mbm_scenes(panda):
    rng = np.random.default_rng(7)
    lo, hi = panda.robot.lower_limits, panda.robot.upper_limits
    families = set()
    for problem in iter_mbm_problems(MBM_ARCHIVE, limit=SCENES_PER_FAMILY):
        panda.set_scene(load_planning_scene(problem.scene))
        Q = rng.uniform(lo, hi, (N_CONFIGS, panda.robot.n_dof))
        assert_world_matches_coal(panda, Q, f"{problem.family} scene {problem.index}")
        families.add(problem.family)
    assert len(families) == 7


def test_point_cloud_matches_coal(panda):
    """Sphere points in a bounding-volume tree: the same verdicts and distances as coal's spheres."""
    panda.set_scene(cloud_scene(600, seed=2))
    rng = np.random.default_rng(8)
    Q = rng.uniform(panda.robot.lower_limits, panda.robot.upper_limits, (300, panda.robot.n_dof))
    coal_hit = assert_world_matches_coal(panda, Q, "cloud scene")
    assert 0.05 < coal_hit.mean() < 0.95  # both verdicts exercised


def test_clouds_moved_and_replaced_in_place_match_coal(panda):
    """The in-place paths of a cloud, a move with a new rotation and new points of another
    radius, against coal on the scene that results."""
    scene = cloud_scene(600, seed=3)
    panda.set_scene(scene)
    rng = np.random.default_rng(9)
    Q = rng.uniform(panda.robot.lower_limits, panda.robot.upper_limits, (300, panda.robot.n_dof))
    panda.check_batch(Q)  # the scene is in the core: what follows updates it in place
    scene.move("wall_pts", position=(0.5, 0.1, 0.05), quaternion=(0.0, 0.0, 0.25881905, 0.96592583))
    points = np.c_[rng.uniform(0.2, 0.8, 300), rng.uniform(-0.5, 0.5, 300), rng.uniform(0.0, 0.1, 300)]
    scene.replace("table_pts", PointCloud(points, 0.015))
    coal_hit = assert_world_matches_coal(panda, Q, "clouds moved and replaced in place")
    assert 0.05 < coal_hit.mean() < 0.95
    panda.set_scene(None)


def test_world_pairs_cover_every_link_and_obstacle(panda, tmp_path):
    scene_yaml = tmp_path / "scene.yaml"
    scene_yaml.write_text(
        """world:
  collision_objects:
    - id: table
      primitives: [{type: box, dimensions: [1.0, 1.0, 0.1]}]
      primitive_poses: [{position: [0.5, 0.0, -0.06], orientation: [0, 0, 0, 1]}]
    - id: post
      primitives: [{type: cylinder, dimensions: [0.6, 0.05]}]
      primitive_poses: [{position: [0.4, 0.4, 0.3], orientation: [0, 0, 0, 1]}]
"""
    )
    scene = load_planning_scene(scene_yaml)
    scene.allow("panda_link0", "table")
    panda.set_scene(scene)
    world = panda.pairs("world")
    assert len(world) == 2 * len(panda.body_links) - 1
    assert ("panda_link0", "table") not in world
    q = np.array([0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.02])
    assert not panda.check_collision(q)
    # reaching forward and down drives the fingers into the table
    q_down = np.array([0, 1.6, 0, -0.3, 0, 1.6, 0.785, 0.02])
    pairs = panda.colliding_pairs(q_down, scope="world")
    assert pairs and all(b == "table" for _, b in pairs)
    r = panda.distance(q_down, scope="world")
    assert r.distance < 0 and r.pair[1] == "table"
    assert panda.distance(q, scope="self").pair[1] != "table"
    panda.set_scene(None)
