"""Non-convex links as CoACD convex pieces: coverage, the gripper's gap, coal with the same pieces,
the cache, and the errors.

The rule, fixed before the code: on a gripper link (one STL of a palm and two fingers, three
closed boxes) decomposed with fast CoACD parameters, (1) every mesh vertex lies in or on the union
of the pieces within 1e-6 m (CoACD with preprocessing off cuts the mesh by planes, so the pieces
hold the mesh's own vertices; it promises nothing closer for the surface between them); (2) a
block between the fingers is free under the pieces and under triangles and collides under the
hull; (3) over seeded joint angles and block positions, with coal given the same pieces as
``coal.Convex`` hulls: outside 1e-6 m of contact our verdict is coal's (any piece colliding),
separated our distance is coal's least piece distance within 1e-6 m and our link witness lies on
a piece; (4) a second load reads the cache and does not run CoACD (monkeypatched to fail), a
corrupt entry is recomputed, other parameters are another entry.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import gripper_urdf, need

from fieldplan import Box, Scene
from fieldplan.collision import CollisionChecker
from fieldplan.errors import OptionalDependencyError, ParameterError
from fieldplan.geometry import decomposition
from fieldplan.geometry.decomposition import CoacdParameters

need("coacd")

FAST = CoacdParameters(preprocess="off", resolution=500, mcts_nodes=10, mcts_iterations=20)
NEAR_CONTACT = 1e-6  # [m]


@pytest.fixture(autouse=True)
def cache_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("FIELDPLAN_CACHE_DIR", str(tmp_path / "cache"))


def decomposed(urdf, **kw) -> CollisionChecker:
    return CollisionChecker(urdf, link_decomposition=["gripper"], decomposition=FAST, **kw)


def hull_gap(piece: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Signed distance bound max_k (n_k . p + b_k) of points p (N, 3) to a piece's hull (<= 0 inside)."""
    from scipy.spatial import ConvexHull

    eq = ConvexHull(piece).equations
    return np.max(p @ eq[:, :3].T + eq[:, 3], axis=1)


def test_pieces_cover_the_mesh_and_free_the_gap(tmp_path):
    from fieldplan.geometry.link_meshes import link_triangles

    urdf = gripper_urdf(tmp_path)
    checker = decomposed(urdf)
    assert checker.decomposed_links == ("gripper",)
    pieces = checker.link_pieces["gripper"]
    assert len(pieces) >= 3  # at least the palm and the fingers apart
    assert "convex pieces" in checker.report().links[-1].checked_as[0]
    v, _ = link_triangles(checker.robot.link["gripper"])
    inside = np.min([hull_gap(p, v) for p in pieces], axis=0)
    assert np.max(inside) <= 1e-6
    scene = Scene()
    scene.add("block", Box((0.03, 0.03, 0.03)), position=(0.40, 0.0, 0.0))
    with pytest.warns(Warning, match="link_decomposition"):
        hull = CollisionChecker(urdf)
    triangles = CollisionChecker(urdf, link_triangles=True)
    for c in (hull, triangles, checker):
        c.set_scene(scene)
    assert hull.check_collision([0.0])
    assert not triangles.check_collision([0.0]) and not checker.check_collision([0.0])
    d = checker.distance([0.0])
    assert d.pair == ("gripper", "block")  # the link is named, not a piece
    # the pieces hold the mesh, so they are no farther than its triangles; CoACD's hulls may stand
    # a little proud of the surface (here by well under a millimetre)
    assert 0.04 - 1e-3 < d.distance <= triangles.distance([0.0]).distance + 1e-6


def coal_hulls(pieces):
    """coal.Convex hulls of convex pieces, each (V, 3) [m]."""
    import coal

    shapes = []
    for piece in pieces:
        v = coal.StdVec_Vec3s()
        for x in piece:
            v.append(np.ascontiguousarray(x))
        shapes.append(coal.Convex.convexHull(v, False, ""))
    return shapes


def gripper_and_block(seed: int, n: int):
    """n seeded (joint angle (1,) [rad], block position (3,) [m]) pairs, the block drawn around the
    gripper's fingers."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform(-0.5, 0.5, 1)
        yield q, np.array((rng.uniform(0.25, 0.5), rng.uniform(-0.1, 0.1), rng.uniform(-0.03, 0.03)))


def test_pieces_match_coal_with_the_same_pieces(tmp_path):
    import coal

    checker = decomposed(gripper_urdf(tmp_path))
    pieces = checker.link_pieces["gripper"]
    shapes = coal_hulls(pieces)
    scene = Scene()
    scene.add("block", Box((0.03, 0.03, 0.03)), position=(0.40, 0.0, 0.0))
    checker.set_scene(scene)
    box = coal.Box(0.03, 0.03, 0.03)
    apart = contact = 0
    for q, p in gripper_and_block(seed=320, n=200):
        scene.move("block", position=p)
        T = checker.robot.fk(q)[checker.robot.link_index["gripper"]]
        d_c = []
        for s in shapes:
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            req.gjk_tolerance = 1e-10
            coal.distance(s, coal.Transform3s(T[:3, :3], T[:3, 3]), box, coal.Transform3s(np.eye(3), p), req, res)
            d_c.append(res.min_distance)
        d_min = min(d_c)
        ours = checker.pair_distances(q, scope="world")
        if abs(d_min) > NEAR_CONTACT:
            assert checker.check_collision(q) == (d_min < 0)
        if d_min > NEAR_CONTACT:
            apart += 1
            assert ours.distances[0] == pytest.approx(d_min, abs=1e-6)
            local = (ours.points_a[0] - T[:3, 3]) @ T[:3, :3]
            assert min(hull_gap(pc, local[None])[0] for pc in pieces) < 1e-9
        elif d_min < -NEAR_CONTACT:
            contact += 1
            assert ours.distances[0] < 0
    assert apart > 20 and contact > 20, (apart, contact)


def test_second_load_reads_the_cache_and_a_corrupt_entry_is_recomputed(tmp_path, monkeypatch):
    urdf = gripper_urdf(tmp_path)
    calls = []
    run = decomposition._run_coacd

    def counted(*a):
        calls.append(1)
        return run(*a)

    monkeypatch.setattr(decomposition, "_run_coacd", counted)
    first = decomposed(urdf)
    assert len(calls) == 1
    entries = list((tmp_path / "cache" / "coacd").glob("*.npz"))
    assert len(entries) == 1 and not list((tmp_path / "cache" / "coacd").glob("*.tmp"))

    def fail(*a):
        raise AssertionError("CoACD ran although the decomposition was cached")

    monkeypatch.setattr(decomposition, "_run_coacd", fail)
    second = decomposed(urdf)
    for a, b in zip(first.link_pieces["gripper"], second.link_pieces["gripper"], strict=True):
        assert np.array_equal(a, b)
    entries[0].write_bytes(entries[0].read_bytes()[:100])  # truncated: the reader fails
    monkeypatch.setattr(decomposition, "_run_coacd", counted)
    third = decomposed(urdf)
    assert len(calls) == 2 and third.link_pieces["gripper"]  # (CoACD 1.0.0 may cut another way)
    monkeypatch.setattr(decomposition, "_run_coacd", fail)
    decomposed(urdf)  # rewritten after the recompute
    monkeypatch.setattr(decomposition, "_run_coacd", counted)
    CollisionChecker(urdf, link_decomposition=True, decomposition=CoacdParameters(
        preprocess="off", resolution=400, mcts_nodes=10, mcts_iterations=20))
    assert len(calls) == 3  # other parameters: another entry


def test_a_tampered_entry_is_recomputed(tmp_path, monkeypatch):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    pieces = decomposition.decompose(v, f, FAST)
    (entry,) = (tmp_path / "cache" / "coacd").glob("*.npz")
    with np.load(entry) as z:
        data = dict(z)
    data["vertices"] = data["vertices"] + 1.0  # the digest no longer matches
    np.savez(entry, **data)
    calls = []
    monkeypatch.setattr(decomposition, "_run_coacd", lambda *a: calls.append(1) or pieces)
    again = decomposition.decompose(v, f, FAST)
    assert calls == [1] and np.array_equal(again[0], pieces[0])


def test_unwritable_cache_is_skipped(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("FIELDPLAN_CACHE_DIR", str(blocker))  # a file, not a directory
    checker = decomposed(gripper_urdf(tmp_path))
    assert checker.link_pieces["gripper"]


def test_decomposition_errors_are_typed(tmp_path, monkeypatch):
    urdf = gripper_urdf(tmp_path)
    with pytest.raises(ParameterError, match=r"\['gripper'\] are named in both"):
        CollisionChecker(urdf, link_triangles=True, link_decomposition=["gripper"])
    with pytest.raises(ParameterError, match=r"link_decomposition names \['palm'\]"):
        CollisionChecker(urdf, link_decomposition=["palm"])
    with pytest.raises(ParameterError, match="threshold"):
        CoacdParameters(threshold=0.0)
    monkeypatch.setitem(__import__("sys").modules, "coacd", None)  # as if not installed
    with pytest.raises(OptionalDependencyError, match=r"fieldplan\[decompose\]"):
        CollisionChecker(urdf, link_decomposition=True)


def test_link_keyed_queries_take_the_pieces(tmp_path):
    """The block between the fingers while the gripper turns a little either way: under the pieces
    the checker's pairs name the link, the segment is certified free (under the hull it is not),
    parallel and serial batches agree, the planner solves it with a certified path and the
    reactive controller drives through it, every tick free."""
    from fieldplan import PlanStatus, plan
    from fieldplan.planning.motion import path_is_free, segment_is_free
    from fieldplan.planning.reactive import ReactiveController

    urdf = gripper_urdf(tmp_path)
    scene = Scene()
    scene.add("block", Box((0.03, 0.03, 0.03)), position=(0.40, 0.0, 0.0))
    checker = decomposed(urdf, scene=scene)
    with pytest.warns(Warning, match="link_decomposition"):
        hull = CollisionChecker(urdf, scene=scene)
    assert checker.pairs("world") == (("gripper", "block"),)
    a, b = [-0.05], [0.05]
    seg = segment_is_free(checker, a, b)
    assert seg.free and seg.certified
    assert not segment_is_free(hull, a, b).free
    Q = np.linspace(-0.2, 0.2, 101)[:, None]
    assert np.array_equal(checker.check_batch(Q), checker.check_batch(Q, parallel=True))
    assert not checker.check_batch(Q).all() and checker.check_batch(Q).any()
    result = plan(checker, a, b, seed=1)
    assert result.status == PlanStatus.SUCCESS
    assert path_is_free(checker, result.path).free
    ctrl = ReactiveController(checker, b)
    q = np.array(a, float)
    for _ in range(2000):
        q = ctrl.step(q, 0.005).q
        assert not checker.check_collision(q)
        if abs(q[0] - b[0]) < 1e-4:
            break
    assert abs(q[0] - b[0]) < 1e-4


def test_pieces_against_a_triangle_mesh_obstacle_match_coal(tmp_path):
    """Each piece against a TriangleMesh block is a convex body against a mesh: over seeded joint
    angles and block positions the least piece distance is coal's least over the pieces'
    ``coal.Convex`` against the block's BVHModel, outside 1e-6 m of contact (coal's distance of a
    colliding pair is 0, its collide the verdict)."""
    import coal

    from fieldplan import TriangleMesh
    from fieldplan.app.peers import coal_mesh

    checker = decomposed(gripper_urdf(tmp_path))
    shapes = coal_hulls(checker.link_pieces["gripper"])
    cube_t = trimesh.creation.box((0.03, 0.03, 0.03))
    cube = TriangleMesh(cube_t.vertices, cube_t.faces)
    scene = Scene()
    scene.add("block", cube, position=(0.40, 0.0, 0.0))
    checker.set_scene(scene)
    assert not checker.check_collision([0.0])
    block = coal_mesh(cube)
    apart = contact = 0
    for q, p in gripper_and_block(seed=321, n=150):
        scene.move("block", position=p)
        T = checker.robot.fk(q)[checker.robot.link_index["gripper"]]
        d_c, hit_c = np.inf, False
        for s in shapes:
            tf_a, tf_b = coal.Transform3s(T[:3, :3], T[:3, 3]), coal.Transform3s(np.eye(3), p)
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            req.gjk_tolerance = 1e-10
            coal.distance(s, tf_a, block, tf_b, req, res)
            d_c = min(d_c, res.min_distance)
            hit_c |= coal.collide(s, tf_a, block, tf_b, coal.CollisionRequest(), coal.CollisionResult()) > 0
        d = checker.pair_distances(q, scope="world").distances[0]
        if d_c > NEAR_CONTACT:
            apart += 1
            assert not hit_c and not checker.check_collision(q)
            assert d == pytest.approx(d_c, abs=1e-6)
        elif hit_c:
            contact += 1
            assert checker.check_collision(q) or abs(d) <= NEAR_CONTACT
    assert apart > 20 and contact > 10, (apart, contact)


def test_coacd_giving_no_piece_is_a_parameter_error_and_nothing_is_cached(tmp_path, monkeypatch):
    monkeypatch.setattr(decomposition, "_run_coacd", lambda *a: [])
    box = trimesh.creation.box()
    with pytest.raises(ParameterError, match="made no convex piece of a mesh of 12 triangles"):
        decomposition.decompose(box.vertices, box.faces)
    assert not list((tmp_path / "cache").rglob("*.npz"))
