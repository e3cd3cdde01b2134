"""Triangle mesh against triangle mesh (a link checked as triangles against a mesh obstacle, or
against another such link), against coal's BVHModel vs BVHModel.

The rule, fixed before the code: for each pair of oracle meshes (two closed tori, which can link
through each other; a torus and an open bowl; an open bin and a closed box), seeded poses of the
second mesh (a uniform rotation, a translation uniform in a cube around the first) and coal's
distance d_c and verdict of the two BVHModels (coal's distance of overlapping meshes is 0, its
collide the verdict). Where d_c > 1e-6 m we are free, our distance is d_c within 1e-6 m and our
witnesses realise it, each on its own mesh (point-triangle distances in numpy); where coal
collides we collide (or our depth is within 1e-6 m of contact) and our distance is at most 1e-6 m.
Neither mesh fits inside the other there;
the solid rule (a closed mesh wholly inside another closed one collides, at minus the distance
between the surfaces, where coal sees a positive distance) is checked on a made case.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import gripper_urdf, need

from fieldplan import Scene, TriangleMesh, _core
from fieldplan.collision import CollisionChecker

need("coal")

NEAR_CONTACT = 1e-6  # [m]
DIST_TOL = 1e-6  # [m]


def torus(major=0.2, minor=0.05) -> trimesh.Trimesh:
    return trimesh.creation.torus(major, minor, major_sections=40, minor_sections=16)


def bowl() -> trimesh.Trimesh:
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.2)
    keep = s.vertices[s.faces].mean(axis=1)[:, 2] < 0.0
    return trimesh.Trimesh(s.vertices, s.faces[keep])


def open_bin() -> trimesh.Trimesh:
    b = trimesh.creation.box((0.3, 0.3, 0.2))
    return trimesh.Trimesh(b.vertices, b.faces[b.face_normals[:, 2] < 0.5], process=False)


PAIRS = {
    "torus-torus": (torus, lambda: torus(0.15, 0.04)),
    "torus-bowl": (torus, bowl),
    "bin-box": (open_bin, lambda: trimesh.creation.box((0.1, 0.05, 0.12))),
}


def point_mesh_distance(vertices, faces, p) -> float:
    closest = trimesh.triangles.closest_point(vertices[faces], np.repeat(p[None], len(faces), 0))
    return float(np.min(np.linalg.norm(closest - p, axis=1)))


def random_pose(rng, half) -> np.ndarray:
    T = np.eye(4)
    q = rng.normal(size=4)
    T[:3, :3] = trimesh.transformations.quaternion_matrix(q / np.linalg.norm(q))[:3, :3]
    T[:3, 3] = rng.uniform(-half, half, 3)
    return T


def coal_pair(ma, Ta, mb, Tb) -> tuple[float, bool]:
    """coal's distance [m] (0 on overlap) and verdict of two meshes' BVHModels at poses Ta, Tb."""
    import coal

    from fieldplan.app.peers import coal_mesh

    a, b = coal_mesh(ma), coal_mesh(mb)
    pa, pb = coal.Transform3s(Ta[:3, :3], Ta[:3, 3]), coal.Transform3s(Tb[:3, :3], Tb[:3, 3])
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    req.gjk_tolerance = 1e-10
    coal.distance(a, pa, b, pb, req, res)
    hit = coal.collide(a, pa, b, pb, coal.CollisionRequest(), coal.CollisionResult()) > 0
    return res.min_distance, hit


def assert_pair_matches(d_c, coal_hit, d, hit, pa, pb, ma, Ta, mb, Tb) -> str:
    """The rule of the module docstring for one pose; returns 'apart', 'contact' or 'near'."""
    if d_c > NEAR_CONTACT:
        assert not hit and not coal_hit
        assert d == pytest.approx(d_c, abs=DIST_TOL)
        assert np.linalg.norm(pa - pb) == pytest.approx(d, abs=1e-9)
        if ma is not None:
            assert point_mesh_distance(ma.world_vertices(Ta), ma.faces.astype(np.int64), pa) < 1e-9
        if mb is not None:
            assert point_mesh_distance(mb.world_vertices(Tb), mb.faces.astype(np.int64), pb) < 1e-9
        return "apart"
    if coal_hit:
        assert hit or abs(d) <= NEAR_CONTACT, d
        assert d <= DIST_TOL
        return "contact"
    return "near"


@pytest.mark.parametrize("name", list(PAIRS))
def test_mesh_pair_matches_coal_bvh_pair(name):
    make_a, make_b = PAIRS[name]
    ta, tb = make_a(), make_b()
    ma, mb = TriangleMesh(ta.vertices, ta.faces), TriangleMesh(tb.vertices, tb.faces)
    sa = _core.BodySet.triangle_mesh(ma.vertices, ma.faces, ma.solid)
    sb = _core.BodySet.triangle_mesh(mb.vertices, mb.faces, mb.solid)
    rng = np.random.default_rng(sum(map(ord, name)))
    seen = {"apart": 0, "contact": 0, "near": 0}
    for _ in range(200):
        Ta, Tb = random_pose(rng, 0.05), random_pose(rng, 0.3)
        d_c, coal_hit = coal_pair(ma, Ta, mb, Tb)
        d, pa, pb = _core.signed_distance(sa, 0, Ta, sb, 0, Tb)
        hit = _core.intersect(sa, 0, Ta, sb, 0, Tb, 0.0)
        seen[assert_pair_matches(d_c, coal_hit, d, hit, pa, pb, ma, Ta, mb, Tb)] += 1
        d_swap, qa, qb = _core.signed_distance(sb, 0, Tb, sa, 0, Ta)  # either way round
        assert d_swap == pytest.approx(d, abs=1e-12) and _core.intersect(sb, 0, Tb, sa, 0, Ta, 0.0) == hit
    assert seen["apart"] > 20 and seen["contact"] > 20, seen  # both sides exercised


def test_mesh_inside_closed_mesh_collides_where_coal_sees_no_contact():
    """A small closed box mesh inside a closed crate mesh, either way round: coal's BVHModels
    report a positive distance; the solid rule a collision at minus that distance. With the
    crate an open surface they agree with coal."""
    crate_t, small_t = trimesh.creation.box((1.0, 1.0, 1.0)), trimesh.creation.box((0.1, 0.2, 0.1))
    crate, small = TriangleMesh(crate_t.vertices, crate_t.faces), TriangleMesh(small_t.vertices, small_t.faces)
    open_crate = TriangleMesh(crate_t.vertices, crate_t.faces, solid=False)
    T = np.eye(4)
    T[:3, 3] = (0.1, -0.2, 0.15)
    d_c, coal_hit = coal_pair(crate, np.eye(4), small, T)
    assert not coal_hit
    assert d_c == pytest.approx(0.2, abs=1e-9)  # the small box's face at y = -0.3 to the crate's at -0.5
    s_small = _core.BodySet.triangle_mesh(small.vertices, small.faces, small.solid)
    for outer, expected in ((crate, -d_c), (open_crate, d_c)):
        s_outer = _core.BodySet.triangle_mesh(outer.vertices, outer.faces, outer.solid)
        for sa, Ta, sb, Tb in ((s_outer, np.eye(4), s_small, T), (s_small, T, s_outer, np.eye(4))):
            d, pa, pb = _core.signed_distance(sa, 0, Ta, sb, 0, Tb)
            assert d == pytest.approx(expected, abs=1e-9)
            assert _core.intersect(sa, 0, Ta, sb, 0, Tb, 0.0) == (expected < 0)
            assert _core.intersect(sa, 0, Ta, sb, 0, Tb, -0.1) == (expected < -0.1)
            assert np.linalg.norm(pa - pb) == pytest.approx(abs(expected), abs=1e-9)


def link_mesh(checker, name) -> TriangleMesh:
    from fieldplan.geometry.link_meshes import link_triangles

    return TriangleMesh(*link_triangles(checker.robot.link[name]))


def test_triangle_link_against_mesh_obstacle_frees_the_gap_and_matches_coal(tmp_path):
    """A box *mesh* between the fingers is free for the link as triangles (it used to count as the
    link's hull there); over seeded joint angles and obstacle poses near the gripper the checker's
    verdicts, distances and witnesses agree with coal (BVHModel against BVHModel)."""
    with pytest.warns(Warning, match="link_triangles"):
        hull = CollisionChecker(gripper_urdf(tmp_path))
    exact = CollisionChecker(gripper_urdf(tmp_path), link_triangles=True)
    cube_t = trimesh.creation.box((0.03, 0.03, 0.03))
    cube = TriangleMesh(cube_t.vertices, cube_t.faces)
    scene = Scene()
    scene.add("block", cube, position=(0.40, 0.0, 0.0))
    hull.set_scene(scene)
    exact.set_scene(scene)
    assert hull.check_collision([0.0]) and not exact.check_collision([0.0])
    assert exact.distance([0.0]).distance == pytest.approx(0.055 - 0.015, abs=1e-9)
    link = link_mesh(exact, "gripper")
    rng = np.random.default_rng(32)
    seen = {"apart": 0, "contact": 0, "near": 0}
    for _ in range(200):
        q = rng.uniform(-0.5, 0.5, 1)
        pose = random_pose(rng, 0.08)
        pose[:3, 3] += (0.38, 0.0, 0.0)
        ob = scene.move("block", pose)
        T = exact.robot.fk(q)[exact.robot.link_index["gripper"]]
        d_c, coal_hit = coal_pair(link, T, cube, ob.pose)
        ours = exact.pair_distances(q, scope="world")
        seen[assert_pair_matches(d_c, coal_hit, ours.distances[0], exact.check_collision(q), ours.points_a[0],
                                 ours.points_b[0], link, T, cube, ob.pose)] += 1
    assert seen["apart"] > 20 and seen["contact"] > 10, seen


def test_two_triangle_links_self_pair_matches_coal(tmp_path):
    """Two gripper links facing each other, each as triangles: their fingers interleave without
    touching at angles where the hulls overlap, and the self pair's distance is coal's."""
    urdf = gripper_urdf(tmp_path, second=True)
    with pytest.warns(Warning, match="link_triangles"):
        hull = CollisionChecker(urdf)
    exact = CollisionChecker(urdf, link_triangles=True)
    assert exact.triangle_links == ("gripper", "jaw")
    assert ("gripper", "jaw") in [tuple(p) for p in exact.pairs("self")]
    a, b = link_mesh(exact, "gripper"), link_mesh(exact, "jaw")
    rng = np.random.default_rng(33)
    seen = {"apart": 0, "contact": 0, "near": 0}
    freed = 0
    for q in rng.uniform(-0.3, 0.3, (60, 1)):
        fk = exact.robot.fk(q)
        Ta, Tb = fk[exact.robot.link_index["gripper"]], fk[exact.robot.link_index["jaw"]]
        d_c, coal_hit = coal_pair(a, Ta, b, Tb)
        ours = exact.pair_distances(q, scope="self")
        kind = assert_pair_matches(d_c, coal_hit, ours.distances[0], exact.check_collision(q), ours.points_a[0],
                                   ours.points_b[0], a, Ta, b, Tb)
        seen[kind] += 1
        freed += kind == "apart" and bool(hull.check_collision(q))
    assert seen["apart"] > 5 and seen["contact"] > 5, seen
    assert freed > 0  # the hulls collide where the triangles are apart
