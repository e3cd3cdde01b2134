"""MoveIt planning-scene / motion-request loaders and the MotionBenchMaker reader."""

from __future__ import annotations

import io
import math
import tarfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from conftest import MBM_ARCHIVE, needs_mbm

from fieldplan.errors import MissingFileError, SceneError
from fieldplan.geometry.scene import Box, ConvexMesh, Cylinder, Sphere, TriangleMesh
from fieldplan.io.moveit import (
    CONE_SEGMENTS,
    MotionRequest,
    cone_vertices,
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)
from fieldplan.robot.model import Joint, JointLimit, JointType, Link, Mimic, Origin, RobotModel

S2 = math.sqrt(0.5)


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


# ---------------------------------------------------------------- robots


def chain_robot(name: str, joints: list[Joint]) -> RobotModel:
    links = {j.parent for j in joints} | {j.child for j in joints}
    root = next(j.parent for j in joints if j.parent not in {k.child for k in joints})
    return RobotModel(name, tuple(Link(n) for n in sorted(links)), tuple(joints), root)


def toy_robot() -> RobotModel:
    """j1 revolute [-1, 1], j2 continuous, j3 prismatic [0, 0.04], j3m mimic of j3, jf fixed."""
    return chain_robot(
        "toy",
        [
            Joint("j1", JointType.REVOLUTE, "base", "l1", axis=(0, 0, 1), limit=JointLimit(-1, 1)),
            Joint("j2", JointType.CONTINUOUS, "l1", "l2", axis=(0, 1, 0)),
            Joint("jf", JointType.FIXED, "l2", "l3"),
            Joint("j3", JointType.PRISMATIC, "l3", "f1", limit=JointLimit(0.0, 0.04)),
            Joint(
                "j3m",
                JointType.PRISMATIC,
                "l3",
                "f2",
                limit=JointLimit(0.0, 0.04),
                mimic=Mimic("j3"),
            ),
        ],
    )


PANDA_LIMITS = [
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
]


def panda_like_robot() -> RobotModel:
    """The Panda's joint names, types and limits (example-robot-data URDF), without geometry."""
    joints = []
    for i, (lo, hi) in enumerate(PANDA_LIMITS, start=1):
        joints.append(
            Joint(
                f"panda_joint{i}",
                JointType.REVOLUTE,
                f"panda_link{i - 1}",
                f"panda_link{i}",
                Origin(),
                (0, 0, 1),
                JointLimit(lo, hi),
            )
        )
    joints += [
        Joint("panda_joint8", JointType.FIXED, "panda_link7", "panda_link8"),
        Joint("panda_hand_joint", JointType.FIXED, "panda_link8", "panda_hand"),
        Joint(
            "panda_finger_joint1",
            JointType.PRISMATIC,
            "panda_hand",
            "panda_leftfinger",
            axis=(0, 1, 0),
            limit=JointLimit(0.0, 0.04),
        ),
        Joint(
            "panda_finger_joint2",
            JointType.PRISMATIC,
            "panda_hand",
            "panda_rightfinger",
            axis=(0, -1, 0),
            limit=JointLimit(0.0, 0.04),
            mimic=Mimic("panda_finger_joint1"),
        ),
    ]
    return chain_robot("panda", joints)


# ------------------------------------------------------- planning scenes

FULL_SCENE = """\
name: test
allowed_collision_matrix:
  entry_names: [a, b, c]
  entry_values:
    - [false, true, false]
    - {enabled: [true, false, true]}
    - [false, true, true]
world:
  collision_objects:
    - id: table
      primitives:
        - type: box
          dimensions: [1.0, 2.0, 0.05]
      primitive_poses:
        - position: [0.5, 0.0, 0.3]
          orientation: [0, 0, 0, 1]
    - id: shelf
      pose:
        position: {x: 1.0, y: 0.0, z: 0.0}
        orientation: {x: 0, y: 0, z: S2, w: S2}
      primitives:
        - type: cylinder
          dimensions: [0.4, 0.05]
        - type: 2
          dimensions: [0.1]
        - type: cone
          dimensions: [0.2, 0.1]
      primitive_poses:
        - position: [0.1, 0.0, 0.0]
        - position: {x: 0, y: 0.2, z: 0}
          orientation: {x: 0, y: 0, z: 0, w: 1.0000004}
        - orientation: [0, 0, 0, 1]
      meshes:
        - vertices:
            - {x: 0, y: 0, z: 0}
            - [0.1, 0, 0]
            - {x: 0, y: 0.1, z: 0}
            - [0, 0, 0.1]
          triangles:
            - vertex_indices: [0, 1, 2]
            - [0, 1, 3]
      mesh_poses:
        - position: [0, 0, 1]
          orientation: [0, 0, 0, 1]
      operation: 0
""".replace("S2", repr(S2))


def test_full_scene_every_field(tmp_path):
    scene = load_planning_scene(write(tmp_path, FULL_SCENE))
    assert scene.names == ("table", "shelf/0", "shelf/1", "shelf/2", "shelf/3")

    table = scene.get("table")
    assert table.shape == Box((1.0, 2.0, 0.05))
    np.testing.assert_allclose(table.position, [0.5, 0.0, 0.3])

    # The object pose (rotated +90 deg about z, at x = 1) is composed with each shape pose.
    can = scene.get("shelf/0")
    assert can.shape == Cylinder(radius=0.05, height=0.4)
    np.testing.assert_allclose(can.position, [1.0, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(can.pose[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)

    ball = scene.get("shelf/1")
    assert ball.shape == Sphere(0.1)  # numeric primitive type 2
    np.testing.assert_allclose(ball.position, [0.8, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(ball.pose[:3, :3].T @ ball.pose[:3, :3], np.eye(3), atol=1e-12)

    cone = scene.get("shelf/2")
    assert isinstance(cone.shape, ConvexMesh)
    assert cone.shape.vertices.shape == (CONE_SEGMENTS + 1, 3)
    np.testing.assert_allclose(cone.position, [1.0, 0.0, 0.0], atol=1e-12)

    mesh = scene.get("shelf/3")
    assert isinstance(mesh.shape, TriangleMesh)  # as MoveIt checks meshes: their triangles
    np.testing.assert_array_equal(mesh.shape.faces, [[0, 1, 2], [0, 1, 3]])
    assert not mesh.shape.solid  # two triangles: an open surface
    np.testing.assert_allclose(mesh.shape.vertices[1], [0.1, 0, 0])
    np.testing.assert_allclose(mesh.position, [1.0, 0.0, 1.0], atol=1e-12)
    hull = load_planning_scene(write(tmp_path, FULL_SCENE), meshes="hull").get("shelf/3")
    assert isinstance(hull.shape, ConvexMesh)
    np.testing.assert_allclose(hull.shape.vertices, mesh.shape.vertices)

    acm = load_allowed_collision_matrix(write(tmp_path, FULL_SCENE))
    assert acm == frozenset({("a", "b"), ("b", "c")})


def test_scene_from_mapping_and_empty_world():
    assert len(load_planning_scene({"world": {}})) == 0
    assert len(load_planning_scene({"world": {"collision_objects": []}})) == 0
    assert len(load_planning_scene({"world": None})) == 0
    scene = load_planning_scene(
        {
            "world": {
                "collision_objects": [
                    {
                        "id": "ball",
                        "primitives": [{"type": "SPHERE", "dimensions": [0.2]}],
                        "primitive_poses": [{}],
                    }
                ]
            }
        }
    )
    np.testing.assert_array_equal(scene.get("ball").pose, np.eye(4))


def test_cone_hull_contains_the_cone():
    v = cone_vertices(height=0.2, radius=0.1)
    assert v[:, 2].min() == pytest.approx(-0.1) and v[:, 2].max() == pytest.approx(0.1)
    base = v[:-1, :2]
    # distance from centre to each polygon edge midpoint equals the radius: circumscribed
    mids = 0.5 * (base + np.roll(base, -1, axis=0))
    np.testing.assert_allclose(np.linalg.norm(mids, axis=1), 0.1)


def _one_object(**fields):
    obj = {"id": "thing"}
    obj.update(fields)
    return {"world": {"collision_objects": [obj]}}


BOX = {"type": "box", "dimensions": [1, 1, 1]}
ID_POSE = {"position": [0, 0, 0], "orientation": [0, 0, 0, 1]}


@pytest.mark.parametrize(
    "doc, pattern",
    [
        ({}, "missing key 'world'"),
        ({"world": []}, "'world' must be a mapping"),
        ({"world": {"collision_objects": [{"primitives": []}]}}, r"collision_objects\[0\].*'id'"),
        ({"world": {"collision_objects": [{"id": 7}]}}, "id must be a non-empty string"),
        (
            _one_object(primitives=[{"dimensions": [1]}], primitive_poses=[ID_POSE]),
            r"'thing'.*primitives\[0\].*missing key 'type'",
        ),
        (
            _one_object(primitives=[{"type": "box"}], primitive_poses=[ID_POSE]),
            r"'thing'.*primitives\[0\].*missing key 'dimensions'",
        ),
        (
            _one_object(
                primitives=[{"type": "torus", "dimensions": [1]}], primitive_poses=[ID_POSE]
            ),
            r"'thing'.*primitives\[0\].*unknown primitive type 'torus'.*box, sphere, cylinder",
        ),
        (
            _one_object(primitives=[{"type": 9, "dimensions": [1]}], primitive_poses=[ID_POSE]),
            "unknown primitive type 9",
        ),
        (
            _one_object(
                primitives=[BOX, {"type": "box", "dimensions": [1, 1]}],
                primitive_poses=[ID_POSE, ID_POSE],
            ),
            r"'thing'.*primitives\[1\].*box needs 3 dimension\(s\), got 2",
        ),
        (
            _one_object(
                primitives=[{"type": "sphere", "dimensions": [1, 2]}], primitive_poses=[ID_POSE]
            ),
            r"sphere needs 1 dimension",
        ),
        (
            _one_object(
                primitives=[{"type": "cylinder", "dimensions": [1]}], primitive_poses=[ID_POSE]
            ),
            r"cylinder needs 2 dimension",
        ),
        (
            _one_object(
                primitives=[{"type": "box", "dimensions": [1, -1, 1]}], primitive_poses=[ID_POSE]
            ),
            r"'thing'.*primitives\[0\].*Box size",
        ),
        (
            _one_object(
                primitives=[{"type": "box", "dimensions": [1, "x", 1]}], primitive_poses=[ID_POSE]
            ),
            r"primitives\[0\].*numbers",
        ),
        (
            _one_object(
                primitives=[{"type": "cone", "dimensions": [0, 1]}], primitive_poses=[ID_POSE]
            ),
            "cone height and radius must be positive",
        ),
        (
            _one_object(primitives=[BOX, BOX], primitive_poses=[ID_POSE]),
            "'thing'.*2 primitives but 1 primitive_poses",
        ),
        (_one_object(primitives=[BOX]), "'thing'.*1 primitives but 0 primitive_poses"),
        (_one_object(meshes=[{"vertices": [[0, 0, 0]]}]), "1 meshes but 0 mesh_poses"),
        (_one_object(), "'thing'.*has no primitives or meshes"),
        (
            _one_object(primitives=[BOX], primitive_poses=[{"position": [0, 0]}]),
            r"primitive_poses\[0\]\.position.*3 numbers",
        ),
        (
            _one_object(primitives=[BOX], primitive_poses=[{"position": {"x": 0, "y": 0}}]),
            r"primitive_poses\[0\]\.position.*missing key.*'z'",
        ),
        (
            _one_object(primitives=[BOX], primitive_poses=[{"orientation": [0, 0, 0, 2]}]),
            r"'thing'.*primitive_poses\[0\].*norm 2",
        ),
        (
            _one_object(primitives=[BOX], primitive_poses=[{"orientation": [0, 0, 0, 0]}]),
            r"'thing'.*primitive_poses\[0\].*not a rotation",
        ),
        (
            _one_object(
                primitives=[BOX], primitive_poses=[ID_POSE], pose={"orientation": [1, 1, 0, 0]}
            ),
            r"'thing'.*\.pose.*norm",
        ),
        (_one_object(primitives=[BOX], primitive_poses=["up"]), "a pose must be a mapping"),
        (
            _one_object(primitives=[BOX], primitive_poses=[{"position": [0, 0, float("nan")]}]),
            "NaN",
        ),
        (_one_object(meshes=[{"vertices": []}], mesh_poses=[ID_POSE]), r"meshes\[0\].*no vertices"),
        (_one_object(meshes=[{"vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}], mesh_poses=[ID_POSE]),
         r"meshes\[0\].*no triangles.*meshes='hull'"),
        (_one_object(meshes=[{}], mesh_poses=[ID_POSE]), r"meshes\[0\].*missing key 'vertices'"),
        (
            _one_object(
                meshes=[{"vertices": [[0, 0, 0], [1, 0, 0]], "triangles": [[0, 1, 5]]}],
                mesh_poses=[ID_POSE],
            ),
            r"triangles\[0\].*out of range",
        ),
        (
            _one_object(meshes=[{"vertices": [[0, 0]]}], mesh_poses=[ID_POSE]),
            r"vertices\[0\].*3 numbers",
        ),
        (_one_object(planes=[{"coef": [0, 0, 1, 0]}]), "planes are not supported"),
        (
            _one_object(primitives=[BOX], primitive_poses=[ID_POSE], operation=1),
            "only the ADD operation",
        ),
        (_one_object(primitives=BOX, primitive_poses=[ID_POSE]), "expected a list"),
    ],
)
def test_scene_loader_errors(doc, pattern):
    with pytest.raises(SceneError, match=pattern):
        load_planning_scene(doc)


def test_duplicate_object_names_raise():
    obj = {"id": "a", "primitives": [BOX], "primitive_poses": [ID_POSE]}
    with pytest.raises(SceneError, match="'a'.*already"):
        load_planning_scene({"world": {"collision_objects": [obj, obj]}})


def test_near_unit_quaternion_in_file_is_normalised(tmp_path):
    text = """\
    world:
      collision_objects:
        - id: box
          primitives: [{type: box, dimensions: [1, 1, 1]}]
          primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0.7072, 0.7072]}]
    """
    R = load_planning_scene(write(tmp_path, text)).get("box").pose[:3, :3]
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_file_errors(tmp_path):
    with pytest.raises(MissingFileError, match="not found.*missing.yaml"):
        load_planning_scene(tmp_path / "missing.yaml")
    with pytest.raises(SceneError, match="not valid YAML"):
        load_planning_scene(write(tmp_path, "world: [unclosed\n"))
    with pytest.raises(SceneError, match="mapping at top level"):
        load_planning_scene(write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(SceneError, match="path or a mapping"):
        load_planning_scene(42)
    with pytest.raises(SceneError, match="missing key 'world'"):
        load_planning_scene(write(tmp_path, ""))


def test_yaml_is_read_safely(tmp_path):
    text = "world: !!python/object/apply:os.system ['echo unsafe']\n"
    with pytest.raises(SceneError, match="not valid YAML"):
        load_planning_scene(write(tmp_path, text))


# ------------------------------------------------------------------- ACM


def test_acm_absent_is_empty():
    assert load_allowed_collision_matrix({"world": {}}) == frozenset()


@pytest.mark.parametrize(
    "acm, pattern",
    [
        ({"entry_values": []}, "missing key 'entry_names'"),
        ({"entry_names": ["a"]}, "missing key 'entry_values'"),
        ({"entry_names": ["a", "b"], "entry_values": [[False, True]]}, "2 entry_names but 1"),
        (
            {"entry_names": ["a", "b"], "entry_values": [[False, True], [True]]},
            r"entry_values\[1\] \('b'\): expected 2 booleans",
        ),
        ({"entry_names": ["a", "b"], "entry_values": [[False, 1], [1, False]]}, "booleans"),
        (
            {"entry_names": ["a", "b"], "entry_values": [[False, True], [False, False]]},
            r"not symmetric for \('a', 'b'\)",
        ),
        ({"entry_names": ["a", "a"], "entry_values": [[False, False], [False, False]]}, "distinct"),
        (
            {
                "entry_names": [],
                "entry_values": [],
                "default_entry_names": ["a"],
                "default_entry_values": [True],
            },
            "default_entry_values",
        ),
    ],
)
def test_acm_errors(acm, pattern):
    with pytest.raises(SceneError, match=pattern):
        load_allowed_collision_matrix({"allowed_collision_matrix": acm})


# -------------------------------------------------------- motion requests


def _request(start_names, start_pos, goals):
    return {
        "group_name": "arm",
        "start_state": {"joint_state": {"name": start_names, "position": start_pos}},
        "goal_constraints": [
            {"joint_constraints": [{"joint_name": n, "position": p} for n, p in goals]}
        ],
    }


def test_motion_request_maps_names_onto_robot_order(tmp_path):
    text = """\
    group_name: arm
    start_state:
      joint_state:
        name: [j3, j3m, j2, j1]
        position: [0.01, 0.01, 5.0, 0.5]
    goal_constraints:
      - joint_constraints:
          - {joint_name: j2, position: -4.0, tolerance_above: 0.01}
          - {joint_name: j1, position: -0.5}
    """
    req = load_motion_request(write(tmp_path, text, "req.yaml"), toy_robot())
    assert isinstance(req, MotionRequest)
    assert req.joint_names == ("j1", "j2", "j3")
    np.testing.assert_array_equal(req.start, [0.5, 5.0, 0.01])
    np.testing.assert_array_equal(req.goal, [-0.5, -4.0, 0.01])  # j3 keeps its start value
    assert req.goal_from_start == ("j3",)
    assert req.ignored == ("j3m",)
    assert req.start_out_of_limits == () and req.goal_out_of_limits == () and req.clamped == ()
    assert req.group_name == "arm"
    with pytest.raises(ValueError):
        req.start[0] = 1.0


def test_out_of_limits_reported_and_clamped():
    doc = _request(["j1", "j2", "j3"], [1.5, 0.0, 0.065], [("j1", -2.0), ("j3", 0.02)])
    robot = toy_robot()
    plain = load_motion_request(doc, robot)
    assert plain.start_out_of_limits == ("j1", "j3")
    assert plain.goal_out_of_limits == ("j1",)
    assert plain.clamped == ()
    np.testing.assert_array_equal(plain.start, [1.5, 0.0, 0.065])
    clamped = load_motion_request(doc, robot, clamp=True)
    assert clamped.clamped == ("j1", "j3")
    assert clamped.start_out_of_limits == ("j1", "j3")  # what was requested
    np.testing.assert_array_equal(clamped.start, [1.0, 0.0, 0.04])
    np.testing.assert_array_equal(clamped.goal, [-1.0, 0.0, 0.02])


@pytest.mark.parametrize(
    "doc, pattern",
    [
        ({}, "missing key 'start_state'"),
        ({"start_state": {}}, "missing key 'joint_state'"),
        ({"start_state": {"joint_state": {"name": ["j1"]}}}, "missing key 'position'"),
        (_request(["j1", "j2"], [0, 0, 0], [("j1", 0)]), "2 names but 3 positions"),
        (
            _request(["j1", "j2", "j3", "elbow", "wrist"], [0] * 5, [("j1", 0)]),
            r"not in robot 'toy': \['elbow', 'wrist'\].*\['j1', 'j2', 'j3'\]",
        ),
        (_request(["j1"], [0], [("j1", 0)]), r"missing from the start state: \['j2', 'j3'\]"),
        (_request(["j1", "j1", "j2", "j3"], [0] * 4, [("j1", 0)]), r"more than once: \['j1'\]"),
        (_request(["j1", "j2", "j3"], [0, "x", 0], [("j1", 0)]), "'j2' position 'x'"),
        (_request(["j1", "j2", "j3"], [0, float("nan"), 0], [("j1", 0)]), "'j2' position is nan"),
        (_request(["j1", "j2", "j3"], [0] * 3, [("hip", 0)]), r"not in robot 'toy': \['hip'\]"),
        (
            {**_request(["j1", "j2", "j3"], [0] * 3, []), "goal_constraints": []},
            "goal_constraints is empty",
        ),
        (_request(["j1", "j2", "j3"], [0] * 3, []), "no joint_constraints"),
        (
            {**_request(["j1", "j2", "j3"], [0] * 3, []), "goal_constraints": [{}]},
            "missing key 'joint_constraints'",
        ),
        (
            {
                **_request(["j1", "j2", "j3"], [0] * 3, []),
                "goal_constraints": [{"joint_constraints": [{"joint_name": "j1"}]}],
            },
            r"joint_constraints\[0\]: missing key 'position'",
        ),
    ],
)
def test_motion_request_errors(doc, pattern):
    with pytest.raises(SceneError, match=pattern):
        load_motion_request(doc, toy_robot())


# ------------------------------------------------- MotionBenchMaker reader


def _tar_with(tmp_path, files: dict[str, str]) -> Path:
    path = tmp_path / "problems.tar.bz2"
    with tarfile.open(path, "w:bz2") as tar:
        for name, text in files.items():
            data = text.encode()
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return path


def test_iter_mbm_problems_on_a_small_archive(tmp_path):
    scene = "world: {collision_objects: []}\n"
    request = "start_state: {joint_state: {name: [], position: []}}\n"
    path = _tar_with(
        tmp_path,
        {
            "problems/cage_panda/scene0002.yaml": scene,
            "problems/cage_panda/request0002.yaml": request,
            "problems/cage_panda/scene0001.yaml": scene,
            "problems/cage_panda/request0001.yaml": request,
            "problems/box_panda/scene0001.yaml": scene,
            "problems/box_panda/request0001.yaml": request,
            "problems/README.txt": "not a problem",
        },
    )
    got = [(p.family, p.index) for p in iter_mbm_problems(path)]
    assert got == [("box", 1), ("cage", 1), ("cage", 2)]
    first = next(iter_mbm_problems(path))
    _family, _index, scene_doc, request_doc = first  # plain tuple unpacking works
    assert scene_doc == {"world": {"collision_objects": []}} and "start_state" in request_doc
    assert [(p.family, p.index) for p in iter_mbm_problems(path, families=["cage"], limit=1)] == [
        ("cage", 1)
    ]
    assert [p.index for p in iter_mbm_problems(path, families="cage")] == [1, 2]
    with pytest.raises(SceneError, match=r"\['shelf'\].*\['box', 'cage'\]"):
        list(iter_mbm_problems(path, families=["shelf"]))
    with pytest.raises(SceneError, match="not found"):
        list(iter_mbm_problems(tmp_path / "none.tar.bz2"))
    with pytest.raises(SceneError, match="limit"):
        list(iter_mbm_problems(path, limit=-1))


def test_iter_mbm_problems_missing_request_raises(tmp_path):
    path = _tar_with(tmp_path, {"problems/box_panda/scene0003.yaml": "world: {}\n"})
    with pytest.raises(SceneError, match="box problem 0003 has no request"):
        list(iter_mbm_problems(path))


# ------------------------------------------------ real MBM Panda problems


# Obstacles per scene in each family (one primitive per collision object).
MBM_OBJECTS = {
    "bookshelf_small": 7,
    "bookshelf_tall": 15,
    "bookshelf_thin": 21,
    "box": 7,
    "cage": 8,
    "table_pick": 12,
    "table_under_pick": 12,
}
PANDA_ACM_LINKS = {f"panda_link{i}" for i in range(8)} | {
    "panda_hand",
    "panda_leftfinger",
    "panda_rightfinger",
}


@pytest.fixture(scope="module")
def mbm_sample():
    return list(iter_mbm_problems(MBM_ARCHIVE, limit=3))


@needs_mbm
def test_mbm_every_family_loads_with_sane_obstacles(mbm_sample):
    assert sorted({p.family for p in mbm_sample}) == sorted(MBM_OBJECTS)
    assert len(mbm_sample) == 3 * len(MBM_OBJECTS)
    for p in mbm_sample:
        scene = load_planning_scene(p.scene)
        assert len(scene) == MBM_OBJECTS[p.family], (p.family, p.index)
        for ob in scene:
            assert isinstance(ob.shape, (Box, Cylinder)), ob.name
            dims = (
                ob.shape.size if isinstance(ob.shape, Box) else (ob.shape.radius, ob.shape.height)
            )
            assert all(0.01 <= d <= 2.5 for d in dims), (p.family, ob.name, dims)
            assert np.linalg.norm(ob.position) < 2.5, (p.family, ob.name)
        bodies = scene.to_bodies()
        assert len(bodies) == len(scene)
        acm = load_allowed_collision_matrix(p.scene)
        assert acm and {n for pair in acm for n in pair} <= PANDA_ACM_LINKS


@needs_mbm
def test_mbm_requests_clamp_the_fingers(mbm_sample):
    robot = panda_like_robot()
    for p in mbm_sample:
        req = load_motion_request(p.request, robot, clamp=True)
        assert req.joint_names == robot.actuated_joint_names
        assert req.start.shape == req.goal.shape == (8,)
        assert "panda_finger_joint1" in req.start_out_of_limits  # 0.065 > 0.04
        assert "panda_finger_joint1" in req.clamped
        assert req.start[7] == 0.04 and req.goal[7] == 0.04
        assert req.ignored == ("panda_finger_joint2",)  # the mimic follower
        assert req.goal_from_start == ("panda_finger_joint1",)
        assert np.all(req.start >= robot.lower_limits) and np.all(req.start <= robot.upper_limits)


@needs_mbm
def test_mbm_whole_archive_is_readable():
    counts: dict[str, int] = {}
    for p in iter_mbm_problems(MBM_ARCHIVE):
        assert len(load_planning_scene(p.scene)) == MBM_OBJECTS[p.family]
        counts[p.family] = counts.get(p.family, 0) + 1
    assert counts == {family: 100 for family in MBM_OBJECTS}


@needs_mbm
def test_mbm_requests_on_the_parsed_panda_urdf(erd_path, mbm_sample):
    from fieldplan.robot import urdf
    robot = urdf.load_robot(erd_path("panda_description/urdf/panda.urdf"), resolve_meshes=False)
    reference = panda_like_robot()
    assert robot.actuated_joint_names == reference.actuated_joint_names
    for p in mbm_sample[::3]:
        req = load_motion_request(p.request, robot, clamp=True)
        ref = load_motion_request(p.request, reference, clamp=True)
        np.testing.assert_array_equal(req.start, ref.start)
        np.testing.assert_array_equal(req.goal, ref.goal)
        assert req.clamped == ("panda_finger_joint1",)


# ---------------------------------------------------------------- unknown keys


@pytest.mark.parametrize(
    "doc, key, message",
    [
        ({"world": {"colision_objects": [{"id": "t", "primitives": [BOX], "primitive_poses": [ID_POSE]}]}},
         "colision_objects", "PlanningSceneWorld"),
        ({"wrld": {}}, "wrld", "PlanningScene"),
        (_one_object(primitives=[BOX], primitive_poses=[ID_POSE], primitve_poses=[]),
         "primitve_poses", "CollisionObject"),
        (_one_object(primitives=[{**BOX, "dimension": [1]}], primitive_poses=[ID_POSE]),
         "dimension", "SolidPrimitive"),
        (_one_object(primitives=[BOX], primitive_poses=[{"position": [0, 0, 0], "orientaton": [0, 0, 0, 1]}]),
         "orientaton", "Pose"),
        (_one_object(primitives=[BOX], primitive_poses=[{"position": {"x": 0, "y": 0, "zz": 0}}]),
         "zz", "Point"),
        (_one_object(meshes=[{"vertices": [[0, 0, 0]], "triangle": []}], mesh_poses=[ID_POSE]),
         "triangle", "Mesh"),
    ],
)
def test_unknown_scene_key_raises_scene_error_naming_it_and_the_valid_ones(doc, key, message):
    with pytest.raises(SceneError, match=rf"unknown key '{key}' \(a {message} has: .*\)"):
        load_planning_scene(doc)


def test_mistyped_collision_objects_in_a_file_is_an_error_not_an_empty_scene(tmp_path):
    path = write(tmp_path, """
        world:
          colision_objects:
            - id: box
              primitives: [{type: box, dimensions: [1, 1, 1]}]
              primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]
        """)
    with pytest.raises(SceneError, match="'colision_objects'.*collision_objects, octomap"):
        load_planning_scene(path)


def test_unknown_acm_key_raises_scene_error():
    with pytest.raises(SceneError, match="unknown key 'entry_value'.*entry_names"):
        load_allowed_collision_matrix({"allowed_collision_matrix": {"entry_names": [], "entry_value": []}})


def test_unknown_motion_request_keys_raise_scene_error():
    robot = toy_robot()
    good = _request(["j1", "j2", "j3"], [0, 0, 0], [("j1", 0.5)])
    load_motion_request(good, robot)
    for bad, key in (
        ({**good, "goal_constraint": []}, "goal_constraint"),
        ({**good, "start_state": {"joint_states": {}}}, "joint_states"),
        ({**good, "goal_constraints": [{"joint_constraints": [{"joint_name": "j1", "postion": 1}]}]}, "postion"),
    ):
        with pytest.raises(SceneError, match=f"unknown key '{key}'"):
            load_motion_request(bad, robot)


def test_octomap_is_refused_and_extra_goal_sets_are_ignored_with_a_warning():
    from fieldplan.errors import FieldplanWarning

    with pytest.raises(SceneError, match="octomap is not supported.*collision_objects"):
        load_planning_scene({"world": {"octomap": {"octomap": {"data": [1]}}}})
    request = _request(["j1", "j2", "j3"], [0, 0, 0], [("j1", 0.5)])
    request["goal_constraints"] = request["goal_constraints"] * 2
    with pytest.warns(FieldplanWarning, match="2 goal constraint sets; only the first"):
        load_motion_request(request, toy_robot())


def test_missing_scene_file_is_a_fieldplan_file_not_found_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.yaml"):
        load_planning_scene(tmp_path / "missing.yaml")


def test_mesh_mode_switch():
    """meshes='hull' reads a mesh without triangles as the hull of its vertices; an unknown mode
    is named."""
    doc = _one_object(meshes=[{"vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]]}], mesh_poses=[ID_POSE])
    assert isinstance(load_planning_scene(doc, meshes="hull").get("thing").shape, ConvexMesh)
    with pytest.raises(SceneError, match="meshes must be one of 'triangles', 'hull', got 'hulls'"):
        load_planning_scene(doc, meshes="hulls")
