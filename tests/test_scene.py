"""Scene: shapes, poses, quaternion rule, mutations, versions and convex bodies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldplan.errors import MeshLoadError, MeshNotFoundError, SceneError, ShapeError
from fieldplan.geometry.convex import ElementKind
from fieldplan.geometry.scene import (
    QUATERNION_NORM_TOLERANCE,
    ROTATION_TOLERANCE,
    Box,
    Capsule,
    ConvexMesh,
    Cylinder,
    Obstacle,
    PointCloud,
    Scene,
    Sphere,
    matrix_from_quaternion,
    pose_from_position_quaternion,
)

S2 = math.sqrt(0.5)


# ------------------------------------------------------------------ shapes


def test_shapes_store_validated_floats():
    assert Box((1, 2, 3)).size == (1.0, 2.0, 3.0)
    assert Sphere(0.5).radius == 0.5
    c = Cylinder(radius=0.1, height=0.4)
    assert (c.radius, c.height) == (0.1, 0.4)
    cap = Capsule(radius=0.05, length=0.3)
    assert (cap.radius, cap.length) == (0.05, 0.3)


@pytest.mark.parametrize(
    "make, word",
    [
        (lambda: Box((1, 0, 1)), "Box size"),
        (lambda: Box((1, -1, 1)), "Box size"),
        (lambda: Box((1, float("inf"), 1)), "Box size"),
        (lambda: Box((1, 1)), "3 side lengths"),
        (lambda: Sphere(0.0), "Sphere radius"),
        (lambda: Sphere(float("nan")), "Sphere radius"),
        (lambda: Cylinder(0.1, -2), "Cylinder height"),
        (lambda: Cylinder(0, 2), "Cylinder radius"),
        (lambda: Capsule(0.1, 0), "Capsule length"),
        (lambda: PointCloud(np.zeros((2, 3)), 0.0), "PointCloud radius"),
        (lambda: ConvexMesh(np.empty((0, 3))), "at least one point"),
        (lambda: ConvexMesh([[0, 0, float("nan")]]), "NaN"),
        (lambda: Sphere("big"), "Sphere radius"),
    ],
)
def test_invalid_shape_raises_scene_error(make, word):
    with pytest.raises(SceneError, match=word):
        make()


@pytest.mark.parametrize(
    "make", [lambda: ConvexMesh(np.zeros((4, 2))), lambda: PointCloud(np.zeros(3), 0.1)]
)
def test_points_of_wrong_shape_raise_shape_error(make):
    with pytest.raises(ShapeError, match=r"\(n, 3\)"):
        make()


def test_point_arrays_are_copied_and_read_only():
    v = np.zeros((4, 3))
    mesh = ConvexMesh(v)
    v[0, 0] = 5.0
    assert mesh.vertices[0, 0] == 0.0
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 1.0


def test_empty_point_cloud_gives_no_body():
    scene = Scene()
    scene.add("cloud", PointCloud([], 0.01))
    assert scene.to_bodies() == []


def test_convex_mesh_from_file_applies_scale(tmp_path):
    import trimesh

    path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(1.0, 2.0, 3.0)).export(path)
    mesh = ConvexMesh.from_file(path, scale=(2.0, 1.0, 0.5))
    np.testing.assert_allclose(mesh.vertices.max(axis=0), [1.0, 1.0, 0.75])
    np.testing.assert_allclose(ConvexMesh.from_file(path, 3.0).vertices.max(axis=0), [1.5, 3, 4.5])


def test_convex_mesh_from_missing_file_raises(tmp_path):
    with pytest.raises(MeshNotFoundError, match="nope.stl"):
        ConvexMesh.from_file(tmp_path / "nope.stl")


def test_convex_mesh_from_empty_file_raises(tmp_path):
    path = tmp_path / "empty.obj"
    path.write_text("# nothing here\n")
    with pytest.raises(MeshLoadError, match="empty.obj"):
        ConvexMesh.from_file(path)


def test_convex_mesh_from_file_rejects_zero_scale(tmp_path):
    import trimesh

    path = tmp_path / "cube.stl"
    trimesh.creation.box().export(path)
    with pytest.raises(SceneError, match="scale"):
        ConvexMesh.from_file(path, scale=(1.0, 0.0, 1.0))


# ------------------------------------------------------------ quaternions


def test_quaternion_xyzw_order():
    R = matrix_from_quaternion([0.0, 0.0, S2, S2])  # +90 deg about z
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    T = pose_from_position_quaternion([1, 2, 3], [S2, 0, 0, S2])  # +90 deg about x
    np.testing.assert_allclose(T[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4), st.floats(1 - 9e-4, 1 + 9e-4))
def test_near_unit_quaternions_are_normalised(q, norm):
    q = np.array(q)
    if np.linalg.norm(q) < 1e-3:
        q = np.array([0.0, 0.0, 0.0, 1.0])
    q = q / np.linalg.norm(q)
    R = matrix_from_quaternion(q * norm)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R, matrix_from_quaternion(q), atol=1e-12)


@pytest.mark.parametrize(
    "q, word",
    [
        ([0, 0, 0, 0], r"\(0, 0, 0, 0\)"),
        ([0, 0, 0, 1 + 2 * QUATERNION_NORM_TOLERANCE], "norm"),
        ([0, 0, 0, 0.5], "norm"),
        ([0, 0, 1], "4 numbers"),
        ([0, 0, float("nan"), 1], "NaN"),
    ],
)
def test_bad_quaternions_raise(q, word):
    with pytest.raises(SceneError, match=word):
        matrix_from_quaternion(q)


def test_bad_position_raises():
    with pytest.raises(SceneError, match="position"):
        pose_from_position_quaternion([0, 0], [0, 0, 0, 1])
    with pytest.raises(SceneError, match="position"):
        pose_from_position_quaternion([0, 0, float("inf")], [0, 0, 0, 1])


# -------------------------------------------------------------- obstacles


def test_obstacle_rejects_bad_pose_naming_it():
    with pytest.raises(ShapeError, match="'crate'.*\\(4, 4\\)"):
        Obstacle("crate", Box((1, 1, 1)), np.eye(3))
    skew = np.eye(4)
    skew[0, 1] = 0.1
    with pytest.raises(SceneError, match="'crate'.*rotation"):
        Obstacle("crate", Box((1, 1, 1)), skew)
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(SceneError, match="'crate'.*det"):
        Obstacle("crate", Box((1, 1, 1)), mirror)
    bottom = np.eye(4)
    bottom[3, 0] = 1.0
    with pytest.raises(SceneError, match="bottom row"):
        Obstacle("crate", Box((1, 1, 1)), bottom)


def test_pose_check_agrees_with_numpy_on_near_rotations():
    """The scalar orthonormality and determinant test of a pose, against numpy's."""
    rng = np.random.default_rng(4)
    accepted = refused = 0
    for _ in range(400):
        q = rng.normal(size=4)
        R = matrix_from_quaternion(q / np.linalg.norm(q)) @ np.diag([1.0, 1.0, rng.choice([1.0, -1.0], p=[0.9, 0.1])])
        R = R + rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-12, -4)
        T = np.eye(4)
        T[:3, :3] = R
        ok = np.abs(R.T @ R - np.eye(3)).max() <= ROTATION_TOLERANCE and np.linalg.det(R) > 0
        try:
            Obstacle("crate", Box((1, 1, 1)), T)
            accepted += 1
            assert ok, R
        except SceneError:
            refused += 1
            assert not ok, R
    assert accepted > 50 and refused > 50


def test_obstacle_rejects_non_shape_and_bad_names():
    with pytest.raises(SceneError, match="shape must be one of"):
        Obstacle("x", "a box")
    for bad in ("", None, "cloud[3]"):
        with pytest.raises(SceneError, match="name"):
            Obstacle(bad, Sphere(1.0))


def test_obstacle_pose_is_read_only_copy():
    T = np.eye(4)
    ob = Obstacle("s", Sphere(1.0), T)
    T[0, 3] = 9.0
    assert ob.pose[0, 3] == 0.0
    with pytest.raises(ValueError):
        ob.pose[0, 3] = 1.0


# ------------------------------------------------------------------ scene


def test_add_get_names_len_iter_contains():
    scene = Scene()
    a = scene.add("a", Sphere(0.1))
    b = scene.add("b", Box((1, 1, 1)), position=[1, 0, 0])
    c = scene.add("c", Cylinder(0.1, 1.0), quaternion=[0, 0, S2, S2])
    assert scene.names == ("a", "b", "c")
    assert len(scene) == 3 and "b" in scene and "z" not in scene
    assert [ob.name for ob in scene] == ["a", "b", "c"]
    assert scene.get("b") is b
    np.testing.assert_array_equal(a.pose, np.eye(4))
    np.testing.assert_array_equal(b.position, [1, 0, 0])
    np.testing.assert_allclose(c.pose[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_add_with_full_pose():
    T = pose_from_position_quaternion([0.1, 0.2, 0.3], [0, 0, S2, S2])
    scene = Scene()
    ob = scene.add("s", Sphere(0.1), T)
    np.testing.assert_array_equal(ob.pose, T)


def test_add_pose_and_position_together_raises():
    with pytest.raises(SceneError, match="'s'.*either pose"):
        Scene().add("s", Sphere(0.1), np.eye(4), position=[0, 0, 0])


def test_add_with_bad_quaternion_names_obstacle():
    with pytest.raises(SceneError, match="'s'.*norm"):
        Scene().add("s", Sphere(0.1), quaternion=[0, 0, 0, 2])


def test_duplicate_add_raises():
    scene = Scene()
    scene.add("a", Sphere(0.1))
    with pytest.raises(SceneError, match="'a' is already"):
        scene.add("a", Sphere(0.2))
    assert scene.get("a").shape.radius == 0.1


@pytest.mark.parametrize("action", ["move", "remove", "get"])
def test_unknown_name_raises_listing_known(action):
    scene = Scene()
    scene.add("table", Box((1, 1, 0.1)))
    scene.add("cup", Sphere(0.05))
    method = getattr(scene, action)
    with pytest.raises(SceneError, match=r"'ghost'.*known: 'table', 'cup'"):
        method("ghost")


def test_move_keeps_shape_and_changes_pose():
    scene = Scene()
    scene.add("cup", Sphere(0.05), position=[0, 0, 0])
    moved = scene.move("cup", position=[1, 2, 3])
    assert moved.shape == Sphere(0.05)
    np.testing.assert_array_equal(scene.get("cup").position, [1, 2, 3])


def test_replace_keeps_pose_speed_and_allowed_pairs():
    scene = Scene()
    scene.add("cloud", PointCloud(np.zeros((3, 3)), 0.01), position=[0.5, 0, 0.1], max_speed=0.3)
    scene.allow("link1", "cloud")
    v = scene.version
    new = scene.replace("cloud", PointCloud(np.ones((7, 3)), 0.02))
    assert scene.version > v and scene.get("cloud") is new
    assert new.shape.points.shape == (7, 3) and new.max_speed == 0.3
    np.testing.assert_array_equal(new.position, [0.5, 0, 0.1])
    assert ("link1", "cloud") in scene.allowed
    v = scene.version
    with pytest.raises(SceneError, match="no_such"):
        scene.replace("no_such", Sphere(0.1))
    with pytest.raises(SceneError, match="'cloud'.*shape must be one of"):
        scene.replace("cloud", "not a shape")
    assert scene.version == v and scene.get("cloud") is new


def test_every_mutation_bumps_version_and_queries_do_not():
    scene = Scene()
    versions = [scene.version]
    scene.add("a", Sphere(0.1))
    versions.append(scene.version)
    scene.add("b", Sphere(0.1))
    versions.append(scene.version)
    scene.move("a", position=[1, 0, 0])
    versions.append(scene.version)
    scene.allow("link1", "b")
    versions.append(scene.version)
    scene.disallow("link1", "b")
    versions.append(scene.version)
    scene.remove("a")
    versions.append(scene.version)
    scene.clear()
    versions.append(scene.version)
    assert versions == sorted(set(versions)) and len(versions) == 8
    v = scene.version
    scene.add("c", Sphere(0.1))
    v = scene.version
    _ = (scene.names, len(scene), list(scene), "c" in scene, scene.get("c"), scene.to_bodies())
    _ = (scene.allowed, scene.allowed_body_pairs(), scene.copy())
    assert scene.version == v


def test_layout_version_and_updated_since():
    """Moves and replacements keep the layout version and are named by updated_since (each obstacle
    once, the latest first); adding, removing and allowing change the layout."""
    scene = Scene()
    for name in "abc":
        scene.add(name, Sphere(0.1))
    v, layout = scene.version, scene.layout_version
    assert scene.updated_since(v) == []
    scene.move("a", position=[1, 0, 0])
    scene.replace("b", Box((0.1, 0.2, 0.3)))
    scene.move("a", position=[2, 0, 0])
    assert scene.layout_version == layout
    assert [ob.name for ob in scene.updated_since(v)] == ["a", "b"]
    assert scene.updated_since(v)[0] is scene.get("a")
    assert [ob.name for ob in scene.updated_since(scene.version - 1)] == ["a"]
    changes = [lambda: scene.remove("c"), lambda: scene.add("d", Sphere(0.2)), lambda: scene.allow("l1", "a"),
               lambda: scene.disallow("l1", "a"), scene.clear]
    for change in changes:
        before = scene.layout_version
        change()
        assert scene.layout_version > before
    scene.add("e", Sphere(0.1))
    copy = scene.copy()
    assert copy.layout_version == scene.layout_version and copy.updated_since(v) == scene.updated_since(v)


def test_move_copies_the_pose_it_is_given():
    scene = Scene()
    scene.add("cup", Sphere(0.05), max_speed=0.4)
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.2, 0.3)
    moved = scene.move("cup", T)
    T[0, 3] = 5.0
    np.testing.assert_array_equal(moved.position, [0.1, 0.2, 0.3])
    assert moved.max_speed == 0.4 and moved.shape == Sphere(0.05) and not moved.pose.flags.writeable


def test_failed_mutation_does_not_bump_version():
    scene = Scene()
    scene.add("a", Sphere(0.1))
    v = scene.version
    with pytest.raises(SceneError):
        scene.add("a", Sphere(0.1))
    with pytest.raises(SceneError):
        scene.move("a", quaternion=[0, 0, 0, 0])
    assert scene.version == v


def test_allowed_pairs_validated_and_dropped_on_remove():
    scene = Scene()
    scene.add("table", Box((1, 1, 0.1)))
    scene.add("cup", Sphere(0.05))
    scene.allow("hand", "cup")
    scene.allow("link0", "table")
    assert scene.allowed == frozenset({("hand", "cup"), ("link0", "table")})
    with pytest.raises(SceneError, match="'ghost'.*known"):
        scene.allow("hand", "ghost")
    with pytest.raises(SceneError, match="link name"):
        scene.allow("", "cup")
    with pytest.raises(SceneError, match="not in the allowed"):
        scene.disallow("hand", "table")
    scene.remove("cup")
    assert scene.allowed == frozenset({("link0", "table")})


def test_copy_is_independent():
    scene = Scene()
    scene.add("a", Sphere(0.1))
    scene.allow("l", "a")
    other = scene.copy()
    other.add("b", Sphere(0.1))
    other.disallow("l", "a")
    assert scene.names == ("a",) and scene.allowed == {("l", "a")}
    assert other.names == ("a", "b")


def test_scene_from_obstacles_and_rejects_duplicates():
    obs = [Obstacle("a", Sphere(0.1)), Obstacle("b", Sphere(0.2))]
    assert Scene(obs).names == ("a", "b")
    with pytest.raises(SceneError, match="already"):
        Scene([obs[0], obs[0]])
    with pytest.raises(SceneError, match="Obstacle records"):
        Scene([Sphere(0.1)])


# ----------------------------------------------------------------- bodies


def test_to_bodies_maps_every_shape_to_its_element():
    T = pose_from_position_quaternion([0.5, 0.0, 0.2], [0, 0, S2, S2])
    scene = Scene()
    scene.add("box", Box((0.2, 0.4, 0.6)), T)
    scene.add("ball", Sphere(0.1), T)
    scene.add("can", Cylinder(radius=0.05, height=0.3), T)
    scene.add("pill", Capsule(radius=0.02, length=0.1), T)
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    scene.add("hull", ConvexMesh(verts), T)
    bodies = dict(scene.to_bodies())
    assert list(bodies) == ["box", "ball", "can", "pill", "hull"]
    expect = {
        "box": (ElementKind.BOX, [0.1, 0.2, 0.3]),
        "ball": (ElementKind.SPHERE, [0.1, 0, 0]),
        "can": (ElementKind.CYLINDER, [0.05, 0.15, 0]),
        "pill": (ElementKind.CAPSULE, [0.02, 0.05, 0]),
        "hull": (ElementKind.POINTS, [0, 0, 0]),
    }
    for name, (kind, params) in expect.items():
        (elem,) = bodies[name]
        assert elem.kind is kind
        np.testing.assert_allclose(elem.params, params)
        np.testing.assert_allclose(elem.T_body_elem, T)
    np.testing.assert_array_equal(bodies["hull"][0].vertices, verts)


def test_point_cloud_gives_one_sphere_body_per_point():
    T = pose_from_position_quaternion([1.0, 0.0, 0.0], [0, 0, S2, S2])
    pts = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.3]])
    scene = Scene()
    scene.add("cloud", PointCloud(pts, 0.01), T)
    scene.add("wall", Box((1, 1, 1)))
    bodies = scene.to_bodies()
    assert [n for n, _ in bodies] == ["cloud[0]", "cloud[1]", "cloud[2]", "wall"]
    centres = np.array([elems[0].T_body_elem[:3, 3] for _, elems in bodies[:3]])
    np.testing.assert_allclose(
        centres, [[1.0, 0.1, 0.0], [0.8, 0.0, 0.0], [1.0, 0.0, 0.3]], atol=1e-15
    )
    assert all(len(e) == 1 and e[0].kind is ElementKind.SPHERE for _, e in bodies[:3])
    assert scene.body_owner("cloud[2]") == "cloud" and scene.body_owner("wall") == "wall"
    with pytest.raises(SceneError, match="unknown"):
        scene.body_owner("ghost[0]")
    scene.allow("hand", "cloud")
    scene.allow("hand", "wall")
    assert scene.allowed_body_pairs() == {
        ("hand", "cloud[0]"),
        ("hand", "cloud[1]"),
        ("hand", "cloud[2]"),
        ("hand", "wall"),
    }
