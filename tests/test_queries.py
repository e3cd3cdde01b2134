"""The checker's native queries (broad phase, obstacle tree, nearest-pair search) against a reference
without them: FK, then one narrow-phase call per pair."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cloud_scene, erd_path

from fieldplan.collision import CONTACT_TOL, CollisionChecker
from fieldplan.errors import ParameterError
from fieldplan.geometry import narrowphase
from fieldplan.geometry.convex import ConvexElement, pack_bodies
from fieldplan.geometry.scene import Box, Cylinder, PointCloud, Scene, Sphere


def q(rng):
    v = rng.normal(size=4)
    return v / np.linalg.norm(v)


def reference_distances(ch, Q, scope):
    """(N, P) signed distances of the pairs of ``scope``: link poses by FK, every pair by the narrow
    phase on bodies packed afresh (obstacles in the world frame), no bounds and no tree."""
    links = list(ch.body_links)
    bodies = [list(ch._geometry[n].elements) for n in links]
    names = list(links)
    for ob in ch.scene or ():
        if isinstance(ob.shape, PointCloud):
            pts = ob.shape.points @ ob.pose[:3, :3].T + ob.pose[:3, 3]
            for i, p in enumerate(pts):
                T = np.eye(4)
                T[:3, 3] = p
                bodies.append([ConvexElement.sphere(ob.shape.radius, T)])
                names.append(f"{ob.name}[{i}]")
        else:
            bodies.append(ob.elements())
            names.append(ob.name)
    packed = pack_bodies(bodies)
    index = {n: i for i, n in enumerate(names)}
    link_of = dict(zip(links, ch.kinematics.link_indices(links)))
    T = ch.kinematics.fk(Q)
    pairs = ch.pairs(scope)
    D = np.empty((len(Q), len(pairs)))
    for n in range(len(Q)):
        for p, (a, b) in enumerate(pairs):
            Tb = T[n, link_of[b]] if b in link_of else np.eye(4)
            D[n, p] = narrowphase.signed_distance(packed, index[a], T[n, link_of[a]], index[b], Tb)[0]
    return D


def uniform(ch, rng, n):
    return np.ascontiguousarray(rng.uniform(ch.robot.lower_limits, ch.robot.upper_limits, (n, ch.robot.n_dof)))


@pytest.fixture(scope="module")
def panda_world():
    ch = CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"),
        srdf=erd_path("panda_description/srdf/panda.srdf"),
    )
    rng = np.random.default_rng(3)
    scene = Scene()
    # boxes and cylinders around the robot plus far-away ones (never near)
    for i in range(12):
        p = rng.uniform(-0.7, 0.7, 3) + np.array([0.0, 0.0, 0.4])
        scene.add(f"box{i}", Box(tuple(rng.uniform(0.05, 0.3, 3))), position=p, quaternion=q(rng))
    for i in range(4):
        p = rng.uniform(-0.6, 0.6, 3) + np.array([0.0, 0.0, 0.4])
        scene.add(f"cyl{i}", Cylinder(rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.5)), position=p, quaternion=q(rng))
    for i in range(30):
        p = rng.uniform(-1, 1, 3) * 5.0 + np.array([8.0, 0.0, 0.0])
        scene.add(f"far{i}", Box((0.2, 0.2, 0.2)), position=p)
    ch.set_scene(scene)
    return ch


def assert_queries_match_reference(ch, Q, scope, D0):
    for margin in (0.0, 0.02):
        ref = D0 <= margin + CONTACT_TOL
        clear = np.abs(D0 - margin) > 1e-7  # the boolean test and the distances may differ only at contact
        ch.padding = margin
        try:
            pairs = ch.pairs(scope)
            hits = np.array([np.isin(np.arange(len(pairs)), [pairs.index(h) for h in ch.colliding_pairs(q, scope=scope)])
                             for q in Q])
            assert np.array_equal(hits[clear], ref[clear])
            rows = clear.all(axis=1)
            for parallel in (False, True):
                anyc = ch.check_batch(Q, scope=scope, parallel=parallel)
                assert np.array_equal(anyc[rows], ref.any(axis=1)[rows])
            assert ref.any() and not ref.all()  # both verdicts exercised
        finally:
            ch.padding = 0.0
    d0 = D0.min(axis=1)
    for parallel in (False, True):
        b = ch.distance_batch(Q, scope=scope, parallel=parallel)
        np.testing.assert_allclose(b.distances, d0, atol=1e-9)
        np.testing.assert_allclose(D0[np.arange(len(Q)), b.pair_index], b.distances, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(b.points_a - b.points_b, axis=1), np.abs(b.distances), atol=1e-7)
        pd = ch.pair_distances(Q, scope=scope, parallel=parallel)
        np.testing.assert_allclose(pd.distances, D0, atol=1e-9)
        gap = np.abs(np.linalg.norm(pd.points_a - pd.points_b, axis=-1) - np.abs(pd.distances))
        assert gap.max() <= 1e-7


@pytest.mark.parametrize("scope", ["self", "world", "all"])
def test_queries_match_the_reference(panda_world, scope):
    ch = panda_world
    Q = uniform(ch, np.random.default_rng(11), 300)
    assert_queries_match_reference(ch, Q, scope, reference_distances(ch, Q, scope))


@pytest.fixture(scope="module")
def panda_cloud():
    ch = CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"),
        srdf=erd_path("panda_description/srdf/panda.srdf"),
    )
    ch.set_scene(cloud_scene(300))
    return ch


@pytest.mark.parametrize("scope", ["world", "all"])
def test_point_cloud_queries_match_the_reference(panda_cloud, scope):
    ch = panda_cloud
    assert len(ch.pairs("world")) == (150 + 1 + 150 + 50) * len(ch.body_links)
    Q = uniform(ch, np.random.default_rng(12), 60)
    D0 = reference_distances(ch, Q, scope)
    assert (D0.min(axis=1) <= 0).mean() > 0.05
    assert_queries_match_reference(ch, Q, scope, D0)


def test_point_cloud_pairs_name_their_points(panda_cloud):
    ch = panda_cloud
    q = np.array([0, 1.6, 0, -0.3, 0, 1.6, 0.785, 0.02])  # reaching down onto the table points
    hits = ch.colliding_pairs(q, scope="world")
    assert any(b.startswith("table_pts[") for _, b in hits)
    assert {b.split("[")[0] for _, b in hits} <= set(ch.scene.names)
    r = ch.distance(q, scope="world")
    assert r.in_collision and r.pair in hits
    scene = ch.scene.copy()
    for link in ch.body_links:
        scene.allow(link, "table_pts")
    ch2 = CollisionChecker(ch.robot, srdf=erd_path("panda_description/srdf/panda.srdf"), scene=scene)
    hits2 = ch2.colliding_pairs(q, scope="world")
    assert hits2 == [h for h in hits if not h[1].startswith("table_pts[")]
    assert not ch2.distance(q, scope="world").pair[1].startswith("table_pts[")


@pytest.mark.parametrize("scope", ["all", "world"])
def test_clearance_radius_is_the_weighted_minimum_with_obstacles(panda_cloud, scope):
    ch = panda_cloud  # a box and point clouds: the tree path of the nearest-pair search
    rng = np.random.default_rng(13)
    Q = uniform(ch, rng, 150)
    d = ch.pair_distances(Q, scope=scope).distances
    for pad in (0.0, 0.02):
        ch.padding = pad
        try:
            rates = rng.uniform(0.05, 3.0, d.shape[1])
            radius, dmin = ch.clearance_radius(Q, rates, scope=scope)
        finally:
            ch.padding = 0.0
        expected = ((d - pad - CONTACT_TOL) / rates).min(axis=1)
        free = expected > 0
        assert free.any() and not free.all()
        np.testing.assert_allclose(radius[free], expected[free], atol=1e-9)
        assert np.all(radius[~free] <= 0)
        assert np.all(dmin >= d.min(axis=1) - 1e-9)


def test_repeated_queries_answer_as_a_fresh_checker(panda_cloud):
    """Per-thread working memory is reused by every query: nothing of one may leak into the next."""
    ch = panda_cloud
    fresh = CollisionChecker(ch.robot, srdf=erd_path("panda_description/srdf/panda.srdf"), scene=ch.scene)
    rng = np.random.default_rng(21)
    for _ in range(3):
        Q = uniform(ch, rng, 40)
        d, d0 = ch.distance_batch(Q), fresh.distance_batch(Q)
        np.testing.assert_array_equal(d.distances, d0.distances)
        np.testing.assert_array_equal(d.pair_index, d0.pair_index)
        np.testing.assert_array_equal(ch.check_batch(Q), fresh.check_batch(Q))
        np.testing.assert_array_equal(ch.pair_distances(Q, cutoff=0.05).distances,
                                      fresh.pair_distances(Q, cutoff=0.05).distances)


def test_scene_change_repacks_obstacles_only():
    """The links' hulls and support tables are packed once; a new scene packs its obstacles and
    gives the same self distances, and the same world distances as a checker built with it."""
    urdf, srdf = erd_path("panda_description/urdf/panda.urdf"), erd_path("panda_description/srdf/panda.srdf")
    ch = CollisionChecker(urdf, srdf=srdf)
    Q = uniform(ch, np.random.default_rng(5), 30)
    self_d = ch.pair_distances(Q, scope="self").distances
    robot = ch._robot_packed
    ch.set_scene(cloud_scene(50))
    world_d = ch.pair_distances(Q).distances
    assert ch._robot_packed is robot
    np.testing.assert_array_equal(ch.pair_distances(Q, scope="self").distances, self_d)
    fresh = CollisionChecker(urdf, srdf=srdf, scene=cloud_scene(50))
    np.testing.assert_array_equal(fresh.pair_distances(Q).distances, world_d)


def test_moving_obstacles_updates_them_in_place():
    """Scene.move changes poses only: the obstacles are not packed again, and every query answers as
    a checker built on the moved scene (the tree refits around the moved bodies)."""
    urdf, srdf = erd_path("panda_description/urdf/panda.urdf"), erd_path("panda_description/srdf/panda.srdf")
    scene = cloud_scene(200)
    scene.add("ball", Box((0.1, 0.1, 0.1)), position=(0.4, 0.0, 0.5))
    ch = CollisionChecker(urdf, srdf=srdf, scene=scene)
    rng = np.random.default_rng(6)
    Q = uniform(ch, rng, 200)
    ch.check_batch(Q)
    cache = dict(ch._obstacle_cache)
    for step in range(4):
        scene.move("ball", position=(0.4 - 0.2 * step, 0.1 * step, 0.5))
        scene.move("wall_pts", position=(0.55 + 0.05 * step, 0.0, 0.0))
        fresh = CollisionChecker(urdf, srdf=srdf, scene=scene.copy())
        np.testing.assert_array_equal(ch.check_batch(Q), fresh.check_batch(Q))
        np.testing.assert_array_equal(ch.distance_batch(Q).distances, fresh.distance_batch(Q).distances)
        np.testing.assert_array_equal(ch.pair_distances(Q[:20]).distances, fresh.pair_distances(Q[:20]).distances)
        assert all(ch._obstacle_cache[s] is p for s, p in cache.items())
    assert ch.check_batch(Q).any()


def test_checkers_sharing_a_scene_follow_its_moves():
    """Two checkers on one scene, queried at different times: each applies every move and
    replacement made since its own last query (an obstacle moved twice, a shape replaced, then
    an obstacle added) and answers as a checker built on the scene."""
    urdf, srdf = erd_path("panda_description/urdf/panda.urdf"), erd_path("panda_description/srdf/panda.srdf")
    scene = cloud_scene(100)
    scene.add("ball", Sphere(0.1), position=(0.4, 0.0, 0.5), max_speed=0.5)
    often, seldom = (CollisionChecker(urdf, srdf=srdf, scene=scene) for _ in range(2))
    Q = uniform(often, np.random.default_rng(12), 100)
    changes = [
        lambda: scene.move("ball", position=(0.3, 0.1, 0.4)),
        lambda: scene.move("wall_pts", position=(0.5, 0.0, 0.0)),
        lambda: scene.move("ball", position=(0.2, -0.1, 0.3)),
        lambda: scene.replace("ball", Box((0.2, 0.1, 0.1))),
        lambda: scene.add("cup", Cylinder(0.05, 0.1), position=(0.5, 0.2, 0.2)),
        lambda: scene.move("cup", position=(0.45, 0.1, 0.3)),
    ]
    for change in changes:
        change()
        often.check_batch(Q)
    fresh = CollisionChecker(urdf, srdf=srdf, scene=scene.copy())
    _same_answers(often, fresh, Q)
    _same_answers(seldom, fresh, Q)


def _same_answers(ch, fresh, Q):
    np.testing.assert_array_equal(ch.check_batch(Q), fresh.check_batch(Q))
    d, d0 = ch.distance_batch(Q), fresh.distance_batch(Q)
    np.testing.assert_array_equal(d.distances, d0.distances)
    np.testing.assert_array_equal(d.pair_index, d0.pair_index)
    np.testing.assert_array_equal(ch.pair_distances(Q[:15]).distances, fresh.pair_distances(Q[:15]).distances)
    assert ch.pairs() == fresh.pairs() and ch.pairs("world") == fresh.pairs("world")


def test_replacing_obstacles_answers_as_a_fresh_checker():
    """Scene.replace gives one obstacle new bodies in place (clouds of any size, empty ones, other
    shapes): pairs, names, allowed pairs and every query are those of a checker built on the scene."""
    urdf, srdf = erd_path("panda_description/urdf/panda.urdf"), erd_path("panda_description/srdf/panda.srdf")
    scene = cloud_scene(200)
    scene.add("ball", Box((0.1, 0.1, 0.1)), position=(0.4, 0.0, 0.5))
    scene.allow("panda_hand", "wall_pts")
    ch = CollisionChecker(urdf, srdf=srdf, scene=scene)
    rng = np.random.default_rng(8)
    Q = uniform(ch, rng, 120)
    ch.check_batch(Q)
    wall = lambda n: PointCloud(np.c_[np.zeros(n), rng.uniform(-0.5, 0.5, n), rng.uniform(0, 0.8, n)], 0.02)  # noqa: E731
    changes = [
        lambda: scene.replace("wall_pts", wall(500)),
        lambda: scene.replace("wall_pts", wall(0)),
        lambda: scene.replace("wall_pts", wall(37)),
        lambda: scene.replace("ball", Cylinder(0.08, 0.3)),
        lambda: (scene.replace("table_pts", PointCloud(np.zeros((1, 3)), 0.05)), scene.move("ball", position=(0.3, 0.2, 0.4))),
    ]
    for change in changes:
        change()
        fresh = CollisionChecker(urdf, srdf=srdf, scene=scene.copy())
        _same_answers(ch, fresh, Q)
        world = ch.pairs("world")
        assert not any(a == "panda_hand" and b.startswith("wall_pts") for a, b in world)
        for k in sorted(set(rng.integers(0, len(ch.pairs()), 30).tolist()) | {0, len(ch.pairs()) - 1}):
            assert ch.pair_name(k) == ch.pairs()[k]
        for k in range(0, len(world), max(1, len(world) // 25)):
            assert ch.pair_name(k, scope="world") == world[k]
    assert_queries_match_reference(ch, Q[:30], "all", reference_distances(ch, Q[:30], "all"))
    with pytest.raises(ParameterError, match="pair index"):
        ch.pair_name(len(ch.pairs()))
    with pytest.raises(ParameterError, match="pair index"):
        ch.pair_name(-1, scope="self")


@pytest.mark.parametrize("points", [
    np.tile([[0.4, 0.1, 0.3]], (64, 1)),  # every point at one place: the tree's box is a point
    np.c_[np.linspace(0.0, 0.8, 50), np.zeros(50), np.full(50, 0.3)],  # on a line: flat in two axes
])
def test_degenerate_clouds_match_the_reference(points):
    ch = CollisionChecker(erd_path("panda_description/urdf/panda.urdf"),
                          srdf=erd_path("panda_description/srdf/panda.srdf"))
    scene = Scene()
    scene.add("pts", PointCloud(points, 0.03))
    ch.set_scene(scene)
    Q = uniform(ch, np.random.default_rng(9), 40)
    D0 = reference_distances(ch, Q, "world")
    assert (D0.min(axis=1) <= 0).any()
    assert_queries_match_reference(ch, Q, "world", D0)


def test_native_obstacles_refuse_bad_input():
    from fieldplan import _core

    ch = CollisionChecker(erd_path("panda_description/urdf/panda.urdf"))
    ball = _core.BodySet.spheres(np.zeros((1, 3)), 0.1)
    with pytest.raises(ValueError, match="checked twice"):
        ch._native.set_obstacles([ball], np.eye(4)[None], np.zeros(1), np.zeros(1), [np.array([0, 0], np.int32)])
    with pytest.raises(ValueError, match="no obstacle"):
        ch._native.replace_obstacle_spheres(0, np.zeros((2, 3)), 0.1)
    ch._native.set_obstacles([ball], np.eye(4)[None], np.zeros(1), np.zeros(1), [np.array([0, 1], np.int32)])
    with pytest.raises(ValueError, match="finite"):
        ch._native.replace_obstacle_spheres(0, np.array([[0.0, np.nan, 0.0]]), 0.1)
    with pytest.raises(ValueError, match="radius"):
        ch._native.replace_obstacle_spheres(0, np.zeros((2, 3)), -0.1)
    with pytest.raises(ValueError, match="radius"):
        _core.BodySet.spheres(np.zeros((2, 3)), np.inf)
    with pytest.raises(ValueError, match="finite"):
        _core.BodySet.spheres(np.array([[0.0, 0.0, np.inf]]), 0.1)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        _core.BodySet.spheres(np.zeros((2, 2)), 0.1)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        ch._native.replace_obstacle_spheres(0, np.zeros((2, 2)), 0.1)
    checked = [np.array([0], np.int32)]
    with pytest.raises(ValueError, match="one speed, one acceleration and one checked list"):
        ch._native.set_obstacles([ball], np.eye(4)[None], np.zeros(2), np.zeros(2), checked)
    with pytest.raises(ValueError, match="one pose per obstacle"):
        ch._native.set_obstacles([ball], np.stack([np.eye(4)] * 2), np.zeros(1), np.zeros(1), checked)
    with pytest.raises(ValueError, match="speed bounds"):
        ch._native.set_obstacles([ball], np.eye(4)[None], np.full(1, -1.0), np.zeros(1), checked)
    with pytest.raises(ValueError, match="acceleration bounds"):
        ch._native.set_obstacles([ball], np.eye(4)[None], np.zeros(1), np.full(1, np.nan), checked)
    with pytest.raises(ValueError, match="does not exist"):
        ch._native.set_obstacles([ball], np.eye(4)[None], np.zeros(1), np.zeros(1),
                                 [np.array([len(ch.body_links)], np.int32)])
    assert ch._native.n_pairs(_core.Scope.WORLD) == 2  # the world refused them all: still the one ball of above


def test_hull_obstacles_after_others_measure_as_alone():
    """The world joins its obstacles' bodies into one set, shifting each hull's vertex, table and
    element indices; hulls of 100 and 40 vertices (two-byte table rows) and of 300 (full rows),
    behind a box, measure as each one packed alone with the ball."""
    from planning_worlds import point_robot

    from fieldplan.geometry.scene import ConvexMesh

    rng = np.random.default_rng(3)
    scene = Scene()
    scene.add("box", Box((0.2, 0.2, 0.2)), position=(0.0, 0.6, 0.0))
    hulls = {}
    for name, n, centre in (("h100", 100, (0.5, 0.0, 0.0)), ("h300", 300, (-0.5, 0.0, 0.0)),
                            ("h40", 40, (0.0, -0.5, 0.2))):
        p = rng.normal(size=(n, 3))
        v = 0.15 * p / np.linalg.norm(p, axis=1)[:, None]
        scene.add(name, ConvexMesh(v), position=centre)
        hulls[name] = (v, centre)
    r = 0.05
    checker = CollisionChecker(point_robot(3, radius=r), scene=scene)
    Q = rng.uniform(-0.9, 0.9, size=(200, 3))
    got = checker.pair_distances(Q, scope="world")
    for k, (_, obstacle) in enumerate(got.pairs):
        if obstacle == "box":
            continue
        v, centre = hulls[obstacle]
        pb = pack_bodies([[ConvexElement.sphere(r)], [ConvexElement.points(v)]])
        assert pb.reports[1].n_hull_vertices == len(v) and not pb.reports[1].brute_force
        T_obstacle = np.eye(4)
        T_obstacle[:3, 3] = centre
        for q, d in zip(Q, got.distances[:, k]):
            T_ball = np.eye(4)
            T_ball[:3, 3] = q
            alone, _, _ = narrowphase.signed_distance(pb, 0, T_ball, 1, T_obstacle)
            assert abs(d - alone) <= 1e-9, (obstacle, q, d, alone)


def test_large_outputs_reuse_freed_buffers_and_answer_as_fresh(panda_world):
    """Outputs of KEPT_OUTPUT_MIN_BYTES and more come from buffers the core keeps once their arrays
    die; an output in a reused buffer holds the new answer, every element written (distances,
    witnesses, cutoff inf and NaNs), exactly as the same rows computed in slices small enough for
    numpy's own fresh arrays."""
    from fieldplan import _core

    rng = np.random.default_rng(11)
    Q1, Q2 = uniform(panda_world, rng, 437), uniform(panda_world, rng, 437)  # a size no other test uses
    P = len(panda_world.pairs("all"))
    rows = max(1, (_core.KEPT_OUTPUT_MIN_BYTES - 1) // (P * 3 * 8))  # a slice's witnesses stay below it
    slices = [panda_world.pair_distances(Q2[i:i + rows], scope="all", cutoff=0.05) for i in range(0, len(Q2), rows)]
    want = [np.concatenate([getattr(r, k) for r in slices]) for k in ("distances", "points_a", "points_b")]
    assert np.isinf(want[0]).any() and np.isnan(want[1]).any()
    held = panda_world.pair_distances(Q1, scope="all")
    used = {a.__array_interface__["data"][0] for a in (held.distances, held.points_a, held.points_b)}
    del held
    kept = _core.kept_output_bytes()
    assert kept >= len(Q1) * P * 8 * 7
    again = panda_world.pair_distances(Q2, scope="all", cutoff=0.05)
    arrays = (again.distances, again.points_a, again.points_b)
    assert {a.__array_interface__["data"][0] for a in arrays} <= used  # written into the freed buffers
    assert _core.kept_output_bytes() < kept
    for got, ref in zip(arrays, want):
        np.testing.assert_array_equal(got, ref)


def test_kept_output_memory_is_bounded(panda_world):
    """The core keeps at most KEPT_OUTPUT_MAX_BYTES (128 MB) of freed outputs, and never one output
    larger than that; outputs of 4 MB or more start on a 2 MB boundary, where the kernel can back
    them with huge pages."""
    from fieldplan import _core

    limit = _core.KEPT_OUTPUT_MAX_BYTES
    assert limit == 128 << 20
    P = len(panda_world.pairs("self"))
    Q = uniform(panda_world, np.random.default_rng(12), 60_000)  # 20 pairs: outputs of 9.6, 28.8, 28.8 MB
    results = [panda_world.pair_distances(Q, scope="self", cutoff=0.0) for _ in range(3)]
    assert all(r.points_a.__array_interface__["data"][0] % (2 << 20) == 0 for r in results)  # huge-page aligned
    del results
    assert 57 * 10**6 < _core.kept_output_bytes() <= limit
    big = uniform(panda_world, np.random.default_rng(13), limit // (P * 24) + 1000)
    result = panda_world.pair_distances(big, scope="self", cutoff=0.0)
    assert result.points_a.nbytes > limit
    del result
    assert _core.kept_output_bytes() <= limit  # the witnesses, each beyond the limit, were freed
