"""TriangleMesh obstacles against coal's BVHModel, and the solid rule against a winding number.

The rule, fixed before the code: for each oracle mesh (a shelf of three boards as one closed mesh,
an open bin, a torus, an open bowl, an open wavy sheet, a 100,000-triangle torus, a closed crate
large enough to hold links) placed in front
of the Panda, seeded uniform configurations; per (link, mesh) pair coal's signed distance d_c and
its witness on the link. The link is *inside* when the mesh is solid, d_c > 0 and the generalized
winding number of the mesh at coal's link witness (numpy, van Oosterom-Strackee) exceeds 1/2.
Then, outside 1e-6 m of contact: our verdict is d_c <= 0 or inside; separated and outside, our
distance is d_c within 1e-6 m and our witnesses realise it, the mesh witness on the mesh
(point-triangle distances in numpy); inside, ours is -d_c (minus the distance to the surface,
coal's only answer); penetrating, ours is at most d_c (the deepest triangle; coal stops at one).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import boxes, erd_path, gripper_urdf, need

from fieldplan import ConvexMesh, PlanStatus, Scene, TriangleMesh, plan
from fieldplan.collision import CollisionChecker
from fieldplan.errors import MeshNotFoundError, SceneError, ShapeError

need("coal")
need("pinocchio")

from fieldplan.app.peers import CoalPeer  # noqa: E402

NEAR_CONTACT = 1e-6  # [m]
DIST_TOL = 1e-6  # [m]


# ----------------------------------------------------------------- meshes


def shelf() -> trimesh.Trimesh:
    """Two sides, a back and three boards (disjoint boxes, 2 mm apart): 0.6 wide, 0.4 deep, 0.9 high."""
    t = 0.02
    specs = [((0.0, -0.3 + t / 2, 0.45), (0.4, t, 0.9)), ((0.0, 0.3 - t / 2, 0.45), (0.4, t, 0.9)),
             ((0.2 - t / 2 + 0.001 + t, 0.0, 0.45), (t, 0.6, 0.9))]
    for z in (0.02, 0.45, 0.88):
        specs.append(((0.0, 0.0, z), (0.4 - 0.004, 0.6 - 2 * t - 0.004, t)))
    return boxes(*specs)


def open_bin() -> trimesh.Trimesh:
    """Floor and four walls of a 0.4 x 0.4 x 0.25 box without a lid: an open surface."""
    b = trimesh.creation.box((0.4, 0.4, 0.25))
    keep = b.face_normals[:, 2] < 0.5  # drop the top's two triangles
    return trimesh.Trimesh(b.vertices, b.faces[keep], process=False)


def torus(major=60, minor=30) -> trimesh.Trimesh:
    return trimesh.creation.torus(0.25, 0.06, major_sections=major, minor_sections=minor)


def bowl() -> trimesh.Trimesh:
    """The lower half of a sphere of radius 0.25: an open surface, concave upwards."""
    s = trimesh.creation.icosphere(subdivisions=3, radius=0.25)
    keep = s.vertices[s.faces].mean(axis=1)[:, 2] < 0.0
    return trimesh.Trimesh(s.vertices, s.faces[keep])


def sheet() -> trimesh.Trimesh:
    """A wavy open sheet z = 0.05 sin(6x) cos(6y) over 0.8 x 0.8 m."""
    g = np.linspace(-0.4, 0.4, 25)
    x, y = np.meshgrid(g, g)
    v = np.c_[x.ravel(), y.ravel(), 0.05 * np.sin(6 * x.ravel()) * np.cos(6 * y.ravel())]
    i = np.arange(24)
    a = (i[:, None] * 25 + i[None, :]).ravel()
    faces = np.r_[np.c_[a, a + 1, a + 26], np.c_[a, a + 26, a + 25]]
    return trimesh.Trimesh(v, faces, process=False)


# name -> (mesh, position, closed, configurations)
CASES = {
    "shelf": (shelf, (0.55, 0.0, 0.0), True, 300),
    "bin": (open_bin, (0.5, 0.0, 0.12), False, 300),
    "torus": (torus, (0.45, 0.0, 0.45), True, 300),
    "bowl": (bowl, (0.45, 0.0, 0.4), False, 300),
    "sheet": (sheet, (0.3, 0.0, 0.35), False, 300),
    "torus_100k": (lambda: torus(250, 200), (0.45, 0.0, 0.45), True, 60),
    "crate": (lambda: trimesh.creation.box((0.7, 0.8, 0.6)), (0.55, 0.0, 0.3), True, 300),
}


# ----------------------------------------------------------------- oracles


def winding_number(vertices: np.ndarray, faces: np.ndarray, p: np.ndarray) -> float:
    """Generalized winding number of the mesh at point p (3,): sum of signed solid angles / 4 pi."""
    a, b, c = (vertices[faces[:, k]] - p for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la \
        + np.einsum("ij,ij->i", c, a) * lb
    return float(np.sum(2.0 * np.arctan2(num, den)) / (4.0 * np.pi))


def point_mesh_distance(vertices: np.ndarray, faces: np.ndarray, p: np.ndarray) -> float:
    """Least distance [m] from p (3,) to the triangles (numpy, every triangle)."""
    closest = trimesh.triangles.closest_point(vertices[faces], np.repeat(p[None], len(faces), 0))
    return float(np.min(np.linalg.norm(closest - p, axis=1)))


def coal_pairs(checker, Q):
    """coal's per-pair signed distances (K, P) and link witnesses (K, P, 3), world scope."""
    peer = CoalPeer(checker, scope="world", gjk_tolerance=1e-10, epa_tolerance=1e-7)
    d = np.empty((len(Q), len(peer.pairs)))
    w = np.empty((len(Q), len(peer.pairs), 3))
    for k, q in enumerate(Q):
        d[k] = peer.pair_distances(peer.configuration(q))
        w[k] = [r.getNearestPoint1() for r in peer.geom_data.distanceResults]
    assert peer.pairs == checker.pairs("world")
    return d, w


def assert_mesh_matches_oracle(checker, mesh: TriangleMesh, pose: np.ndarray, Q, where: str):
    """The rule of the module docstring at configurations Q; returns (inside, penetrating) counts."""
    d_c, w_c = coal_pairs(checker, Q)
    ours = checker.pair_distances(Q, scope="world")
    hit = checker.check_batch(Q, scope="world")
    V = mesh.world_vertices(pose)
    F = mesh.faces.astype(np.int64)
    inside = np.zeros_like(d_c, dtype=bool)
    if mesh.solid:
        for k, p in zip(*np.nonzero(d_c > NEAR_CONTACT)):
            inside[k, p] = winding_number(V, F, w_c[k, p]) > 0.5
    expected_hit = (d_c <= 0.0) | inside
    clear = np.abs(d_c) > NEAR_CONTACT
    assert not np.any((ours.in_collision != expected_hit) & clear), where
    assert np.array_equal(hit, ours.in_collision.any(axis=-1)), where
    outside = (d_c > NEAR_CONTACT) & ~inside
    assert np.max(np.abs(ours.distances - d_c)[outside]) < DIST_TOL, where
    if inside.any():
        assert np.max(np.abs(ours.distances + d_c)[inside]) < DIST_TOL, where
    pen = d_c < -NEAR_CONTACT
    assert np.all(ours.distances[pen] <= d_c[pen] + DIST_TOL), where
    # witnesses of separated pairs realise the distance, the mesh's on the mesh
    sep = np.argwhere(outside)
    gap = np.linalg.norm(ours.points_a - ours.points_b, axis=-1)
    assert np.max(np.abs(gap - ours.distances)[outside]) < 1e-9, where
    for k, p in sep[np.random.default_rng(0).permutation(len(sep))[:40]]:
        assert point_mesh_distance(V, F, ours.points_b[k, p]) < 1e-9, where
    return int(inside.sum()), int(pen.sum())


@pytest.mark.parametrize("name", list(CASES))
def test_mesh_matches_coal_bvh(panda, name):
    make, position, closed, n = CASES[name]
    t = make()
    mesh = TriangleMesh(t.vertices, t.faces)
    assert mesh.closed == closed and mesh.solid == closed
    scene = Scene()
    ob = scene.add(name, mesh, position=position)
    panda.set_scene(scene)
    rng = np.random.default_rng(sum(map(ord, name)))
    Q = rng.uniform(panda.robot.lower_limits, panda.robot.upper_limits, (n, panda.robot.n_dof))
    inside, pen = assert_mesh_matches_oracle(panda, mesh, ob.pose, Q, name)
    assert pen > 0  # contact exercised
    if name == "crate":
        assert inside > 0  # links wholly inside: the solid rule exercised
    panda.set_scene(None)


def test_moved_mesh_matches_coal(panda):
    """A mesh moved in place (refitted, not rebuilt: the same core bodies) agrees at its new pose."""
    t = torus()
    mesh = TriangleMesh(t.vertices, t.faces)
    scene = Scene()
    scene.add("torus", mesh, position=(0.45, 0.0, 0.45))
    panda.set_scene(scene)
    rng = np.random.default_rng(11)
    Q = rng.uniform(panda.robot.lower_limits, panda.robot.upper_limits, (200, panda.robot.n_dof))
    panda.check_batch(Q)
    ob = scene.move("torus", position=(0.35, 0.2, 0.5), quaternion=(0.0, 0.38268343, 0.0, 0.92387953))
    assert_mesh_matches_oracle(panda, mesh, ob.pose, Q, "moved torus")
    panda.set_scene(None)


def test_body_inside_closed_mesh_collides_where_coal_sees_no_contact():
    """A sphere inside a closed box mesh: coal's BVHModel finds no contact and a positive distance;
    the solid rule reports a collision at minus that distance. As an open surface (solid=False) the
    same mesh agrees with coal."""
    import coal

    from fieldplan import _core
    from fieldplan.app.peers import coal_mesh
    from fieldplan.geometry.convex import ConvexElement, pack_bodies

    b = trimesh.creation.box((1.0, 1.0, 1.0))
    solid = TriangleMesh(b.vertices, b.faces)
    surface = TriangleMesh(b.vertices, b.faces, solid=False)
    sphere = pack_bodies([[ConvexElement.sphere(0.1, np.eye(4))]]).native
    T = np.eye(4)
    T[:3, 3] = (0.1, -0.2, 0.15)
    req = coal.DistanceRequest()
    res = coal.DistanceResult()
    coal.distance(coal.Sphere(0.1), coal.Transform3s(np.eye(3), T[:3, 3]), coal_mesh(solid), coal.Transform3s(), req, res)
    d_coal = res.min_distance
    assert d_coal == pytest.approx(0.2, abs=1e-9)  # to the face at y = -0.5
    assert not coal.collide(coal.Sphere(0.1), coal.Transform3s(np.eye(3), T[:3, 3]), coal_mesh(solid),
                            coal.Transform3s(), coal.CollisionRequest(), coal.CollisionResult())
    for mesh, expected in ((solid, -d_coal), (surface, d_coal)):
        bodies = _core.BodySet.triangle_mesh(mesh.vertices, mesh.faces, mesh.solid)
        d, pa, pb = _core.signed_distance(sphere, 0, T, bodies, 0, np.eye(4))
        assert d == pytest.approx(expected, abs=1e-9)
        assert _core.intersect(sphere, 0, T, bodies, 0, np.eye(4), 0.0) == (expected < 0)
        assert pb[1] == pytest.approx(-0.5, abs=1e-12)


# ----------------------------------------------------------------- planning

SHELF_X = 0.62  # [m]: the ready pose clears even the shelf's hull


def shelf_planning_scene() -> dict:
    """A MoveIt planning scene holding the shelf as one mesh of the object 'shelf'."""
    t = shelf()
    mesh = {"vertices": t.vertices.tolist(), "triangles": [{"vertex_indices": f} for f in t.faces.tolist()]}
    pose = {"position": [SHELF_X, 0.0, 0.0], "orientation": [0, 0, 0, 1]}
    return {"world": {"collision_objects": [{"id": "shelf", "meshes": [mesh], "mesh_poses": [pose]}]}}


def test_moveit_shelf_plans_into_its_cavity(panda):
    """A MoveIt scene's mesh shelf, loaded as triangles (the default): a goal between two boards is
    free and planned to, the path certified (plan's own check) and free at dense samples. Loaded
    with meshes='hull', the same goal is in collision and the problem refused."""
    from fieldplan.io.moveit import load_planning_scene

    doc = shelf_planning_scene()
    scene = load_planning_scene(doc)
    assert isinstance(scene.get("shelf").shape, TriangleMesh) and scene.get("shelf").shape.solid
    panda.set_scene(scene)
    goal = cavity_goal(panda)
    start = np.clip(np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.0])[:panda.robot.n_dof],
                    panda.robot.lower_limits, panda.robot.upper_limits)
    assert not panda.check_collision(goal) and not panda.check_collision(start)
    result = plan(panda, start, goal, seed=0, time_limit=20.0)
    assert result.status == PlanStatus.SUCCESS
    assert np.allclose(result.path[-1], goal)
    dense = np.concatenate([np.linspace(a, b, 20) for a, b in zip(result.path[:-1], result.path[1:])])
    assert not panda.check_batch(dense).any()
    panda.set_scene(load_planning_scene(doc, meshes="hull"))
    assert isinstance(panda.scene.get("shelf").shape, ConvexMesh)
    assert panda.check_collision(goal) and not panda.check_collision(start)
    assert plan(panda, start, goal, seed=0, time_limit=2.0).status == PlanStatus.GOAL_IN_COLLISION
    panda.set_scene(None)


def cavity_goal(checker) -> np.ndarray:
    """A collision-free configuration with the hand between the shelf's lower two boards, found by
    the checker's own IK-free search: seeded random configurations whose hand lies in the cavity."""
    rng = np.random.default_rng(5)
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    hand = checker.robot.link_index["panda_hand"]
    for _ in range(200):
        Q = rng.uniform(lo, hi, (2000, checker.robot.n_dof))
        p = checker.robot.fk(Q)[:, hand, :3, 3]
        inside = (np.abs(p[:, 0] - SHELF_X) < 0.12) & (np.abs(p[:, 1]) < 0.15) & (p[:, 2] > 0.12) & (p[:, 2] < 0.35)
        for q in Q[inside]:
            if not checker.check_collision(q):
                return q
    raise AssertionError("no free configuration with the hand in the cavity")


# ----------------------------------------------------------------- the shape


def test_closed_and_open_meshes_are_told_apart():
    t = torus(12, 8)
    assert TriangleMesh(t.vertices, t.faces).closed
    assert not TriangleMesh(t.vertices, t.faces[1:]).closed  # a hole
    assert not TriangleMesh(t.vertices, np.r_[t.faces[:1, ::-1], t.faces[1:]]).closed  # a flipped face
    assert not TriangleMesh(t.vertices, t.faces, solid=False).solid


@pytest.mark.parametrize(("vertices", "faces", "error", "words"), [
    (np.zeros((2, 3)), [[0, 1, 1]], SceneError, "at least 3 vertices"),
    (np.zeros((4, 2)), [[0, 1, 2]], ShapeError, "shape (n, 3)"),
    ([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]], [[0, 1, 2]], SceneError, "vertex 2"),
    (np.eye(3), [[0, 1, 2], [0, 1, 3]], SceneError, "face 1 [0, 1, 3]"),
    (np.eye(3), [[0.0, 1.0, 2.0]], ShapeError, "integers"),
    (np.eye(3), np.zeros((0, 3), int), SceneError, "at least one face"),
])
def test_bad_triangle_mesh_raises_naming_the_element(vertices, faces, error, words):
    with pytest.raises(error) as info:
        TriangleMesh(vertices, faces)
    assert words in str(info.value)


def test_solid_open_mesh_raises():
    with pytest.raises(SceneError, match="closed"):
        TriangleMesh(open_bin().vertices, open_bin().faces, solid=True)


def test_from_file_reads_triangles_and_scale(tmp_path):
    path = tmp_path / "torus.stl"
    t = torus(20, 10)
    t.export(path)
    mesh = TriangleMesh.from_file(path, scale=2.0)
    assert len(mesh.faces) == len(t.faces) and mesh.closed
    assert np.isclose(np.abs(mesh.vertices).max(), 2 * np.abs(t.vertices).max())
    mirrored = TriangleMesh.from_file(path, scale=(-1.0, 1.0, 1.0))
    assert mirrored.closed  # faces reversed with the mirror
    with pytest.raises(MeshNotFoundError):
        TriangleMesh.from_file(tmp_path / "missing.stl")


# ----------------------------------------------------------------- datasets and the viewer


def test_dask_labels_of_a_mesh_scene_match_the_checker(panda, tmp_path):
    """A label job over a MoveIt scene file holding the shelf mesh: the rows' verdicts and
    distances are the checker's with the scene's TriangleMesh (the serial run of the job)."""
    need("pyarrow")
    need("dask")
    import yaml

    from fieldplan.distributed import (
        LabelJob,
        RobotSpec,
        SceneFiles,
        read_dataset,
        resolve_job,
        run_job,
    )
    from fieldplan.io.moveit import load_planning_scene

    path = tmp_path / "shelf.yaml"
    path.write_text(yaml.safe_dump(shelf_planning_scene()))
    robot = RobotSpec(erd_path("panda_description/urdf/panda.urdf"), srdf=erd_path("panda_description/srdf/panda.srdf"))
    run_job(resolve_job(LabelJob(robot, SceneFiles((str(path),)), n=200, chunk_size=100, seed=3)), tmp_path / "labels")
    table = read_dataset(tmp_path / "labels")
    Q = np.array(table.column("q").to_pylist())
    panda.set_scene(load_planning_scene(path))
    assert isinstance(panda.scene.get("shelf").shape, TriangleMesh)
    np.testing.assert_array_equal(table.column("in_collision").to_numpy(), panda.check_batch(Q))
    np.testing.assert_allclose(table.column("distance").to_numpy(), panda.distance_batch(Q).distances, atol=1e-12)
    assert 0 < table.column("in_collision").to_numpy().sum() < len(Q)
    panda.set_scene(None)


def test_viewer_draws_the_triangles():
    from fieldplan.app.demo import obstacle_meshes

    t = torus(12, 8)
    scene = Scene()
    scene.add("torus", TriangleMesh(t.vertices, t.faces), position=(0.4, 0.0, 0.3))
    (drawn,) = obstacle_meshes(scene)
    np.testing.assert_array_equal(drawn.faces, t.faces)
    np.testing.assert_allclose(drawn.vertices, t.vertices + (0.4, 0.0, 0.3), atol=5.1e-5)  # the viewer rounds to 1e-4 m


# ----------------------------------------------------------------- the reactive controller


def test_reactive_controller_passes_through_a_ring_and_follows_it_moving():
    """A point robot (3 prismatic joints, a 5 cm sphere) drives along x through the hole of a
    ring (a torus in the yz plane): every tick's configuration is free and the goal beyond the
    hole is reached, which the ring's hull blocks. The ring then moves in place (refitted, not
    rebuilt): the controller's nearest distance is the checker's at the new pose."""
    from planning_worlds import point_robot

    from fieldplan.planning.reactive import ReactiveController

    t = torus(48, 24)
    ring = TriangleMesh(t.vertices @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]]).T, t.faces)
    scene = Scene()
    scene.add("ring", ring, position=(0.45, 0.0, 0.0), max_speed=0.1)
    checker = CollisionChecker(point_robot(3, limit=1.0), scene=scene)
    goal = [0.9, 0.0, 0.0]
    ctrl = ReactiveController(checker, goal)
    q = np.zeros(3)
    for _ in range(3000):
        s = ctrl.step(q, 0.005)
        q = s.q
        assert not checker.check_collision(q)
        if np.linalg.norm(q - goal) < 1e-3:
            break
    assert np.linalg.norm(q - goal) < 1e-3
    hull = Scene()
    hull.add("ring", ConvexMesh(ring.vertices), position=(0.45, 0.0, 0.0))
    assert checker.check_batch(np.c_[np.linspace(0, 0.9, 50), np.zeros((50, 2))]).sum() == 0
    blocked = CollisionChecker(point_robot(3, limit=1.0), scene=hull)
    assert blocked.check_batch(np.c_[np.linspace(0, 0.9, 50), np.zeros((50, 2))]).any()
    scene.move("ring", position=(0.8, 0.1, 0.0))
    s = ctrl.step(q, 0.005)
    assert s.nearest_pair == ("l2", "ring")
    assert s.distance == pytest.approx(checker.distance(q).distance, abs=1e-9)


# ----------------------------------------------------------------- non-convex links


def test_link_as_triangles_matches_coal_and_frees_the_gap(tmp_path):
    """A box between the fingers: in collision with the link's hull, free against its triangles.
    Over seeded joint angles and box positions near the gripper, the triangle link's verdicts
    and distances agree with coal (BVHModel of the link's triangles against a coal.Box), the
    rule of the module docstring (the link mesh is closed: a box wholly inside a finger collides;
    none is drawn that small)."""
    import coal

    from fieldplan import Box
    from fieldplan.app.peers import coal_mesh

    urdf = gripper_urdf(tmp_path)
    with pytest.warns(Warning, match=r"'gripper' \(\d+\.\dx\).*link_triangles"):
        hull = CollisionChecker(urdf)
    exact = CollisionChecker(urdf, link_triangles=True)
    assert exact.triangle_links == ("gripper",)
    assert "triangles" in exact.report().links[-1].checked_as[0]
    scene = Scene()
    scene.add("block", Box((0.03, 0.03, 0.03)), position=(0.40, 0.0, 0.0))
    hull.set_scene(scene)
    exact.set_scene(scene)
    assert hull.check_collision([0.0]) and not exact.check_collision([0.0])
    assert exact.distance([0.0]).distance == pytest.approx(0.055 - 0.015, abs=1e-9)  # finger to block
    link = TriangleMesh(*exact_link_triangles(exact))
    rng = np.random.default_rng(21)
    d_coal, d_ours = [], []
    for _ in range(300):
        q = rng.uniform(-0.5, 0.5, 1)
        p = (rng.uniform(0.25, 0.5), rng.uniform(-0.1, 0.1), rng.uniform(-0.03, 0.03))
        scene.move("block", position=p)
        T = exact.robot.fk(q)[exact.robot.link_index["gripper"]]
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        req.gjk_tolerance = 1e-10
        coal.distance(coal_mesh(link), coal.Transform3s(T[:3, :3], T[:3, 3]), coal.Box(0.03, 0.03, 0.03),
                      coal.Transform3s(np.eye(3), np.array(p)), req, res)
        d_coal.append(res.min_distance)
        ours = exact.pair_distances(q, scope="world")
        d_ours.append(ours.distances[0])
        if d_coal[-1] > NEAR_CONTACT:  # the link's witness on its triangles, realising the distance
            assert np.linalg.norm(ours.points_a[0] - ours.points_b[0]) == pytest.approx(d_ours[-1], abs=1e-9)
            assert point_mesh_distance(link.world_vertices(T), link.faces.astype(np.int64), ours.points_a[0]) < 1e-9
        if abs(d_coal[-1]) > NEAR_CONTACT:
            assert exact.check_collision(q) == (d_coal[-1] < 0)
    d_coal, d_ours = np.array(d_coal), np.array(d_ours)
    apart = d_coal > NEAR_CONTACT
    assert np.max(np.abs(d_ours - d_coal)[apart]) < DIST_TOL
    assert np.all(d_ours[d_coal < -NEAR_CONTACT] <= d_coal[d_coal < -NEAR_CONTACT] + DIST_TOL)
    assert 10 < apart.sum() < 290  # both sides exercised


def exact_link_triangles(checker):
    from fieldplan.geometry.link_meshes import link_triangles

    return link_triangles(checker.robot.link["gripper"])


def test_link_triangles_raise_naming_the_link(tmp_path):
    from fieldplan.errors import ParameterError

    urdf = gripper_urdf(tmp_path)
    with pytest.raises(ParameterError, match="link_triangles names \\['palm'\\]"):
        CollisionChecker(urdf, link_triangles=["palm"])
    sphere = tmp_path / "sphere.urdf"
    sphere.write_text('<robot name="s"><link name="ball"><collision><geometry><sphere radius="0.1"/>'
                      '</geometry></collision></link></robot>')
    with pytest.raises(ParameterError, match="link 'ball' cannot be checked as triangles: collision\\[0\\] is a sphere"):
        CollisionChecker(sphere, link_triangles=["ball"])
