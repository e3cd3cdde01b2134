"""MoveIt planning-scene and motion-request files (YAML) -> :class:`~fieldplan.geometry.scene.Scene`.

Readers:

* :func:`load_planning_scene` -- ``world.collision_objects`` of a
  ``moveit_msgs/PlanningScene`` as a :class:`Scene`; its meshes as
  :class:`~fieldplan.TriangleMesh` (or, with ``meshes="hull"``, their hulls).
* :func:`load_allowed_collision_matrix` -- its ``allowed_collision_matrix`` as a
  set of name pairs.
* :func:`load_motion_request` -- start state and joint goal of a
  ``moveit_msgs/MotionPlanRequest``, mapped onto a robot's joint order.
* :func:`iter_mbm_problems` -- MotionBenchMaker problems straight from their
  ``.tar.bz2`` archive.

Every function accepts a path or an already-parsed mapping. Documents are
read with ``yaml.safe_load`` (no object construction) and files above
:data:`MAX_FILE_BYTES` are refused. Every error is a
:class:`~fieldplan.errors.SceneError` naming the object and the index. A key
the MoveIt message does not define (``colision_objects``, say) is an error
naming the key and the valid ones (:data:`MESSAGE_KEYS`), in every mapping
these readers interpret.
"""

from __future__ import annotations

import math
import os
import re
import tarfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import MissingFileError, SceneError, ShapeError, warn
from ..geometry.scene import (
    Box,
    ConvexMesh,
    Cylinder,
    Scene,
    Shape,
    Sphere,
    TriangleMesh,
    pose_from_position_quaternion,
)
from ..robot.model import RobotModel

__all__ = [
    "CONE_SEGMENTS",
    "MAX_FILE_BYTES",
    "MESSAGE_KEYS",
    "MBMProblem",
    "MotionRequest",
    "cone_vertices",
    "iter_mbm_problems",
    "load_allowed_collision_matrix",
    "load_motion_request",
    "load_planning_scene",
    "load_scene_with_acm",
    "split_allowed_collisions",
]

#: Largest YAML file read [bytes].
MAX_FILE_BYTES = 64 * 1024 * 1024

#: Sides of the polygon standing for a MoveIt cone (circumscribed: it contains the cone).
CONE_SEGMENTS = 64

#: What the readers take: a YAML file path, or the document already parsed.
Source = str | os.PathLike | Mapping

_PRIMITIVE_NAMES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}

#: The fields of the MoveIt messages these readers interpret (ROS 1 and ROS 2 spellings).
MESSAGE_KEYS: Mapping[str, frozenset[str]] = {
    "PlanningScene": frozenset({
        "name", "robot_state", "robot_model_name", "fixed_frame_transforms",
        "allowed_collision_matrix", "link_padding", "link_scale", "object_colors", "world",
        "is_diff",
    }),
    "PlanningSceneWorld": frozenset({"collision_objects", "octomap"}),
    "CollisionObject": frozenset({
        "header", "pose", "id", "type", "primitives", "primitive_poses", "meshes", "mesh_poses",
        "planes", "plane_poses", "subframe_names", "subframe_poses", "operation",
    }),
    "SolidPrimitive": frozenset({"type", "dimensions"}),
    "Mesh": frozenset({"triangles", "vertices"}),
    "MeshTriangle": frozenset({"vertex_indices"}),
    "Pose": frozenset({"position", "orientation"}),
    "Point": frozenset({"x", "y", "z"}),
    "Quaternion": frozenset({"x", "y", "z", "w"}),
    "AllowedCollisionMatrix": frozenset({
        "entry_names", "entry_values", "default_entry_names", "default_entry_values",
    }),
    "AllowedCollisionEntry": frozenset({"enabled"}),
    "MotionPlanRequest": frozenset({
        "workspace_parameters", "start_state", "goal_constraints", "path_constraints",
        "trajectory_constraints", "reference_trajectories", "pipeline_id", "planner_id",
        "group_name", "num_planning_attempts", "allowed_planning_time",
        "max_velocity_scaling_factor", "max_acceleration_scaling_factor",
        "cartesian_speed_end_effector_link", "cartesian_speed_limited_link",
        "max_cartesian_speed",
    }),
    "RobotState": frozenset({
        "joint_state", "multi_dof_joint_state", "attached_collision_objects", "is_diff",
    }),
    "JointState": frozenset({"header", "name", "position", "velocity", "effort"}),
    "Constraints": frozenset({
        "name", "joint_constraints", "position_constraints", "orientation_constraints",
        "visibility_constraints",
    }),
    "JointConstraint": frozenset({
        "joint_name", "position", "tolerance_above", "tolerance_below", "weight",
    }),
}


def _check_keys(mapping, message: str, where: str) -> None:
    """Raise :class:`SceneError` naming the first key of ``mapping`` that ``message`` does not define."""
    if not isinstance(mapping, Mapping):
        return  # the caller reports a wrong type
    valid = MESSAGE_KEYS[message]
    for key in mapping:
        if key not in valid:
            raise SceneError(
                f"{where}: unknown key {key!r} (a {message} has: {', '.join(sorted(valid))})"
            )
_DIMENSION_COUNT = {"box": 3, "sphere": 1, "cylinder": 2, "cone": 2}


# ------------------------------------------------------------------ reading


def _load_yaml_text(text: str, origin: str):
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        return yaml.load(text, Loader=loader)
    except yaml.YAMLError as exc:
        raise SceneError(f"{origin}: not valid YAML: {exc}") from exc


def _read_document(source: Source, kind: str) -> Mapping:
    if isinstance(source, Mapping):
        return source
    if not isinstance(source, (str, os.PathLike)):
        raise SceneError(f"{kind} must be a path or a mapping, got {type(source).__name__}")
    path = Path(source)
    if not path.is_file():
        raise MissingFileError(f"{kind} file not found: {path}")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise SceneError(f"{kind} file {path} is {size} bytes, above the {MAX_FILE_BYTES} limit")
    doc = _load_yaml_text(path.read_text(encoding="utf-8"), str(path))
    if doc is None:
        doc = {}
    if not isinstance(doc, Mapping):
        raise SceneError(f"{kind} file {path} does not hold a mapping at top level")
    return doc


def _require(mapping, key: str, where: str):
    if not isinstance(mapping, Mapping):
        raise SceneError(f"{where}: expected a mapping, got {type(mapping).__name__}")
    if key not in mapping:
        raise SceneError(f"{where}: missing key {key!r}")
    return mapping[key]


def _as_list(value, where: str) -> list:
    if value is None:
        return []
    if not isinstance(value, (list, tuple)):
        raise SceneError(f"{where}: expected a list, got {type(value).__name__}")
    return list(value)


def _numbers(value, n: int, keys: Sequence[str], where: str) -> list[float]:
    """``n`` numbers from a list ``[a, b, ...]`` or a mapping ``{x: a, y: b, ...}``."""
    if isinstance(value, Mapping):
        missing = [k for k in keys if k not in value]
        if missing:
            raise SceneError(f"{where}: missing key(s) {missing}")
        value = [value[k] for k in keys]
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SceneError(f"{where}: expected {n} numbers {list(keys)}, got {value!r}")
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError) as exc:
        raise SceneError(f"{where}: expected numbers, got {value!r}") from exc
    if not all(math.isfinite(v) for v in out):
        raise SceneError(f"{where}: NaN or inf in {out}")
    return out


def _pose(value, where: str) -> np.ndarray:
    """A ``geometry_msgs/Pose`` (position + xyzw orientation) as a 4x4 matrix.

    A missing ``position`` means the origin, a missing ``orientation`` the
    identity rotation; an explicit zero quaternion is an error.
    """
    if value is None:
        return np.eye(4)
    if not isinstance(value, Mapping):
        raise SceneError(f"{where}: a pose must be a mapping with position/orientation")
    _check_keys(value, "Pose", where)
    _check_keys(value.get("position"), "Point", f"{where}.position")
    _check_keys(value.get("orientation"), "Quaternion", f"{where}.orientation")
    p = _numbers(value.get("position", [0, 0, 0]), 3, "xyz", f"{where}.position")
    q = _numbers(value.get("orientation", [0, 0, 0, 1]), 4, "xyzw", f"{where}.orientation")
    try:
        return pose_from_position_quaternion(p, q)
    except SceneError as exc:
        raise SceneError(f"{where}: {exc}") from exc


# ----------------------------------------------------------- planning scene


def cone_vertices(height: float, radius: float, segments: int = CONE_SEGMENTS) -> np.ndarray:
    """Hull points (segments + 1, 3) of a MoveIt cone: apex at z = +height/2, base at -height/2.

    The base polygon is circumscribed about the base circle (its vertices sit at
    ``radius / cos(pi / segments)``), so the polytope contains the true cone.
    """
    r = radius / math.cos(math.pi / segments)
    a = np.arange(segments) * (2 * math.pi / segments)
    base = np.column_stack([r * np.cos(a), r * np.sin(a), np.full(segments, -0.5 * height)])
    return np.vstack([base, [0.0, 0.0, 0.5 * height]])


def _primitive_shape(prim, where: str):
    kind = _require(prim, "type", where)
    _check_keys(prim, "SolidPrimitive", where)
    if isinstance(kind, int) and not isinstance(kind, bool):
        kind = _PRIMITIVE_NAMES.get(kind, kind)
    if isinstance(kind, str):
        kind = kind.strip().lower()
    if kind not in _DIMENSION_COUNT:
        raise SceneError(
            f"{where}: unknown primitive type {prim.get('type')!r}; "
            f"supported: {', '.join(_DIMENSION_COUNT)} (or 1-4)"
        )
    dims = _require(prim, "dimensions", where)
    n = _DIMENSION_COUNT[kind]
    if not isinstance(dims, (list, tuple)) or len(dims) != n:
        count = len(dims) if isinstance(dims, (list, tuple)) else type(dims).__name__
        raise SceneError(f"{where}: a {kind} needs {n} dimension(s), got {count}")
    d = _numbers(dims, n, [str(i) for i in range(n)], f"{where}.dimensions")
    if kind == "box":
        return Box((d[0], d[1], d[2]))
    if kind == "sphere":
        return Sphere(d[0])
    if kind == "cylinder":  # MoveIt order: [height, radius]
        return Cylinder(radius=d[1], height=d[0])
    height, radius = d  # cone, same order as the cylinder
    if not (height > 0 and radius > 0):
        raise SceneError(f"{where}: cone height and radius must be positive, got {d}")
    return ConvexMesh(cone_vertices(height, radius))


#: How a scene's meshes are checked: as their triangles (MoveIt's way), or as their convex hulls.
MESH_MODES = ("triangles", "hull")


def _check_mesh_mode(meshes) -> None:
    if meshes not in MESH_MODES:
        raise SceneError(f"meshes must be one of {', '.join(map(repr, MESH_MODES))}, got {meshes!r}")


def _mesh_shape(mesh, where: str, meshes: str = "triangles") -> TriangleMesh | ConvexMesh:
    raw = _as_list(_require(mesh, "vertices", where), f"{where}.vertices")
    _check_keys(mesh, "Mesh", where)
    if not raw:
        raise SceneError(f"{where}: mesh has no vertices")
    verts = np.array([_numbers(v, 3, "xyz", f"{where}.vertices[{i}]") for i, v in enumerate(raw)])
    faces = []
    for t, tri in enumerate(_as_list(mesh.get("triangles"), f"{where}.triangles")):
        _check_keys(tri, "MeshTriangle", f"{where}.triangles[{t}]")
        idx = tri.get("vertex_indices") if isinstance(tri, Mapping) else tri
        if not isinstance(idx, (list, tuple)) or len(idx) != 3:
            raise SceneError(f"{where}.triangles[{t}]: expected 3 vertex indices, got {idx!r}")
        if not all(isinstance(i, int) and 0 <= i < len(verts) for i in idx):
            raise SceneError(
                f"{where}.triangles[{t}]: indices {list(idx)} out of range 0..{len(verts) - 1}"
            )
        faces.append(idx)
    if meshes == "hull":
        return ConvexMesh(verts)
    if not faces:
        raise SceneError(f"{where}: mesh has no triangles; give them, or load the scene with "
                         "meshes='hull' to check its vertices' convex hull")
    return TriangleMesh(verts, np.array(faces, dtype=np.int32))


_ADD_OPERATIONS = (None, 0, "add", "ADD", b"\x00")


def _object_shapes(obj, i: int, meshes: str = "triangles") -> tuple[str, list[tuple[Shape, np.ndarray]]]:
    where = f"collision_objects[{i}]"
    oid = _require(obj, "id", where)
    if not isinstance(oid, str) or not oid:
        raise SceneError(f"{where}: id must be a non-empty string, got {oid!r}")
    where = f"collision object {oid!r} (collision_objects[{i}])"
    _check_keys(obj, "CollisionObject", where)
    if obj.get("operation") not in _ADD_OPERATIONS:
        raise SceneError(f"{where}: only the ADD operation is supported, got {obj['operation']!r}")
    if _as_list(obj.get("planes"), f"{where}.planes"):
        raise SceneError(f"{where}: planes are not supported (unbounded)")
    T_world_object = _pose(obj.get("pose"), f"{where}.pose")
    out: list[tuple[Shape, np.ndarray]] = []
    for list_key, pose_key, builder in (
        ("primitives", "primitive_poses", _primitive_shape),
        ("meshes", "mesh_poses", lambda item, where: _mesh_shape(item, where, meshes)),
    ):
        items = _as_list(obj.get(list_key), f"{where}.{list_key}")
        poses = _as_list(obj.get(pose_key), f"{where}.{pose_key}")
        if len(items) != len(poses):
            raise SceneError(
                f"{where}: {len(items)} {list_key} but {len(poses)} {pose_key} (must be equal)"
            )
        for k, (item, pose) in enumerate(zip(items, poses)):
            item_where = f"{where} {list_key}[{k}]"
            try:
                shape = builder(item, item_where)
            except ShapeError as exc:
                raise SceneError(f"{item_where}: {exc}") from exc
            except SceneError as exc:
                if item_where in str(exc):
                    raise
                raise SceneError(f"{item_where}: {exc}") from exc
            T = T_world_object @ _pose(pose, f"{where} {pose_key}[{k}]")
            out.append((shape, T))
    if not out:
        raise SceneError(f"{where}: has no primitives or meshes")
    return oid, out


def load_planning_scene(source: Source, *, meshes: str = "triangles") -> Scene:
    """Obstacles of a MoveIt planning scene.

    ``source``: path of a YAML ``PlanningScene`` or the parsed mapping. Each
    shape of ``world.collision_objects[i]`` becomes one obstacle, named by the
    object ``id`` when the object has one shape and ``f"{id}/{k}"`` otherwise
    (``k`` counts primitives first, then meshes). An object ``pose``, when
    present, is composed with the per-shape poses (``T_world_shape =
    T_world_object @ T_object_shape``); without it the shape poses are in the
    planning frame. ``header.frame_id`` is not interpreted. A non-empty
    ``world.octomap`` is refused.

    ``meshes``: ``"triangles"`` (the default, as MoveIt checks them) makes each mesh a
    :class:`~fieldplan.TriangleMesh`, a solid when it is closed; ``"hull"`` a
    :class:`~fieldplan.ConvexMesh` of its vertices (faster; concavities filled).
    """
    _check_mesh_mode(meshes)
    doc = _read_document(source, "planning scene")
    _check_keys(doc, "PlanningScene", "planning scene")
    _refuse_unmodelled(doc)
    world = _require(doc, "world", "planning scene")
    if world is None:
        world = {}
    if not isinstance(world, Mapping):
        raise SceneError("planning scene: 'world' must be a mapping")
    _check_keys(world, "PlanningSceneWorld", "planning scene world")
    if world.get("octomap"):
        raise SceneError("planning scene: world.octomap is not supported (its occupied cells would be "
                         "obstacles); give them as collision_objects, or as a PointCloud in Python")
    scene = Scene()
    for i, obj in enumerate(_as_list(world.get("collision_objects"), "world.collision_objects")):
        oid, shapes = _object_shapes(obj, i, meshes)
        for k, (shape, T) in enumerate(shapes):
            name = oid if len(shapes) == 1 else f"{oid}/{k}"
            try:
                scene.add(name, shape, T)
            except (SceneError, ShapeError) as exc:
                raise SceneError(
                    f"collision object {oid!r} (collision_objects[{i}]): {exc}"
                ) from exc
    return scene


def _refuse_unmodelled(doc: Mapping) -> None:
    """:class:`SceneError` naming a PlanningScene field whose content would change what collides
    but that fieldplan does not model (rather than a check that quietly differs from MoveIt's).

    Refused: ``link_padding`` other than 0 and ``link_scale`` other than 1 (per-link inflation),
    ``robot_state.attached_collision_objects`` (objects carried by the robot), a non-identity
    ``fixed_frame_transforms`` entry (object poses are read in the planning frame) and
    ``is_diff: true`` (a diff onto a scene fieldplan does not have). Accepted without effect on
    collisions: ``name``, ``robot_model_name``, ``object_colors`` (display only) and
    ``robot_state``'s joint values (the configuration comes from the query or the request).
    """
    paddings = [_link_value(entry, "padding", f"link_padding[{k}]")
                for k, entry in enumerate(_as_list(doc.get("link_padding"), "link_padding"))]
    padded = [(k, link, value) for k, (link, value) in enumerate(paddings) if value != 0.0]
    if padded:
        k, link, value = padded[0]
        largest = max(abs(v) for _, _, v in padded)
        raise SceneError(
            f"planning scene: link_padding[{k}] pads link {link!r} by {value:g} m; per-link padding "
            "is not supported (fieldplan pads every pair alike). Remove link_padding and pass a "
            f"uniform padding of {2 * largest:g} m or more (twice the largest link padding: "
            "--padding, CollisionChecker(..., padding=...)) for a check at least as strict"
        )
    for k, entry in enumerate(_as_list(doc.get("link_scale"), "link_scale")):
        link, value = _link_value(entry, "scale", f"link_scale[{k}]")
        if value != 1.0:
            raise SceneError(
                f"planning scene: link_scale[{k}] scales link {link!r} by {value:g}; per-link scaling is "
                "not supported. Remove link_scale (or set it to 1) and scale the link's geometry in the URDF"
            )
    state = doc.get("robot_state")
    if isinstance(state, Mapping) and _as_list(state.get("attached_collision_objects"),
                                               "robot_state.attached_collision_objects"):
        raise SceneError(
            "planning scene: robot_state.attached_collision_objects is not supported (objects carried by "
            "the robot); add the object to the URDF as a link fixed to the one carrying it"
        )
    for k, entry in enumerate(_as_list(doc.get("fixed_frame_transforms"), "fixed_frame_transforms")):
        where = f"fixed_frame_transforms[{k}]"
        transform = _require(entry, "transform", where)
        t = _numbers(transform.get("translation", [0, 0, 0]), 3, "xyz", f"{where}.transform.translation")
        r = _numbers(transform.get("rotation", [0, 0, 0, 1]), 4, "xyzw", f"{where}.transform.rotation")
        if any(t) or r[:3] != [0.0, 0.0, 0.0]:
            raise SceneError(
                f"planning scene: {where} ({entry.get('child_frame_id')!r}) is not the identity; fixed "
                "frames are not supported (object poses are read in the planning frame): express the "
                "objects in the planning frame"
            )
    if doc.get("is_diff") is True:
        raise SceneError("planning scene: is_diff is true (a diff onto another scene); give a complete "
                         "scene (is_diff: false)")


def _link_value(entry, key: str, where: str) -> tuple[str, float]:
    """(link_name, value) of a LinkPadding / LinkScale entry."""
    link = _require(entry, "link_name", where)
    return link, _numbers([_require(entry, key, where)], 1, [key], f"{where}.{key}")[0]


def load_scene_with_acm(
    source: Source, link_names: Iterable[str], *, meshes: str = "triangles"
) -> tuple[Scene, tuple[tuple[str, str], ...]]:
    """The obstacles of a planning scene with its allowed-collision matrix applied.

    Link-obstacle entries of the matrix are allowed contacts of the returned :class:`Scene`;
    the link-link entries are returned, for ``CollisionChecker(..., ignore_pairs=...)``
    (see :func:`split_allowed_collisions`). ``link_names``: the robot's links; ``meshes`` as
    :func:`load_planning_scene`'s.
    """
    doc = _read_document(source, "planning scene")
    scene = load_planning_scene(doc, meshes=meshes)
    ignore, allowed = split_allowed_collisions(load_allowed_collision_matrix(doc), scene, link_names)
    for link, obstacle in allowed:
        scene.allow(link, obstacle)
    return scene, ignore


def split_allowed_collisions(
    acm: Iterable[tuple[str, str]], scene: Scene, link_names: Iterable[str]
) -> tuple[tuple[tuple[str, str], ...], tuple[tuple[str, str], ...]]:
    """``(link-link pairs, (link, obstacle) pairs)`` of an allowed-collision matrix (the pairs of
    :func:`load_allowed_collision_matrix`) for ``scene`` (:func:`load_planning_scene`).

    An entry naming an object allows every shape of it (``id/k`` of a multi-shape object);
    object-object entries do not matter. A name that is neither a link nor an object raises
    :class:`SceneError`.
    """
    links = set(link_names)
    shapes: dict[str, set[str]] = {}  # object id or shape name -> shape names
    for ob in scene:
        shapes.setdefault(ob.name, set()).add(ob.name)
        head, sep, tail = ob.name.rpartition("/")
        if sep and tail.isdigit():  # shape k of a multi-shape object (load_planning_scene's naming)
            shapes.setdefault(head, set()).add(ob.name)
    ignore: list[tuple[str, str]] = []
    allowed: set[tuple[str, str]] = set()
    for a, b in sorted(acm):
        if a in links and b in links:
            ignore.append((a, b))
            continue
        unknown = [n for n in (a, b) if n not in links and n not in shapes]
        if unknown:
            raise SceneError(
                f"allowed-collision entry ({a!r}, {b!r}) names {unknown[0]!r}, "
                f"neither a robot link nor an obstacle of the scene"
            )
        if a in links or b in links:
            link, other = (a, b) if a in links else (b, a)
            allowed.update((link, name) for name in shapes[other])
    return tuple(ignore), tuple(sorted(allowed))


def load_allowed_collision_matrix(source: Source) -> frozenset[tuple[str, str]]:
    """Pairs ``(a, b)`` (``a < b``) that a planning scene's ACM allows to collide.

    Rows of ``entry_values`` may be plain lists of booleans or
    ``{enabled: [...]}`` mappings (the message form). The matrix must be
    square over ``entry_names`` and symmetric; the diagonal is ignored. A
    scene without ``allowed_collision_matrix`` gives the empty set. Entries of
    ``default_entry_names`` set to true are not supported and raise.
    """
    doc = _read_document(source, "planning scene")
    _check_keys(doc, "PlanningScene", "planning scene")
    acm = doc.get("allowed_collision_matrix")
    if acm is None:
        return frozenset()
    where = "allowed_collision_matrix"
    _check_keys(acm, "AllowedCollisionMatrix", where)
    names = _as_list(_require(acm, "entry_names", where), f"{where}.entry_names")
    rows = _as_list(_require(acm, "entry_values", where), f"{where}.entry_values")
    if not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        raise SceneError(f"{where}: entry_names must be distinct non-empty strings, got {names}")
    if len(rows) != len(names):
        raise SceneError(f"{where}: {len(names)} entry_names but {len(rows)} entry_values")
    matrix = []
    for i, row in enumerate(rows):
        _check_keys(row, "AllowedCollisionEntry", f"{where}.entry_values[{i}]")
        vals = row.get("enabled") if isinstance(row, Mapping) else row
        vals = _as_list(vals, f"{where}.entry_values[{i}]")
        if len(vals) != len(names) or not all(isinstance(v, bool) for v in vals):
            raise SceneError(
                f"{where}.entry_values[{i}] ({names[i]!r}): expected {len(names)} booleans, "
                f"got {vals!r}"
            )
        matrix.append(vals)
    pairs = set()
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if matrix[i][j] != matrix[j][i]:
                raise SceneError(
                    f"{where}: not symmetric for ({names[i]!r}, {names[j]!r}): "
                    f"{matrix[i][j]} vs {matrix[j][i]}"
                )
            if matrix[i][j]:
                pairs.add(tuple(sorted((names[i], names[j]))))
    defaults = _as_list(acm.get("default_entry_values"), f"{where}.default_entry_values")
    if any(bool(v) for v in defaults):
        raise SceneError(f"{where}: default_entry_values set to true are not supported")
    return frozenset(pairs)


# ----------------------------------------------------------- motion request


@dataclass(frozen=True, eq=False)
class MotionRequest:
    """Start and goal of a MoveIt joint-space motion request, in the robot's joint order.

    ``start``/``goal``: (n_dof,) [rad or m] in ``joint_names`` order (= the
    robot's ``actuated_joint_names``), read-only. ``*_out_of_limits`` name the
    joints whose *requested* value lies outside the URDF limits (whether or not
    it was clamped); ``clamped`` names the joints moved onto a limit in start or
    goal (only with ``clamp=True``). ``goal_from_start`` names the actuated
    joints the goal did not constrain, which keep their start value.
    ``ignored`` names request joints that exist in the robot but are not
    actuated (mimic followers, fixed joints): their values are dropped.
    """

    joint_names: tuple[str, ...]
    start: np.ndarray
    goal: np.ndarray
    start_out_of_limits: tuple[str, ...] = ()
    goal_out_of_limits: tuple[str, ...] = ()
    clamped: tuple[str, ...] = ()
    goal_from_start: tuple[str, ...] = ()
    ignored: tuple[str, ...] = ()
    group_name: str | None = None


def _joint_values(names, values, robot: RobotModel, where: str) -> tuple[dict, list[str]]:
    if len(names) != len(values):
        raise SceneError(f"{where}: {len(names)} names but {len(values)} positions")
    seen, dup = set(), []
    for n in names:
        if n in seen:
            dup.append(n)
        seen.add(n)
    if dup:
        raise SceneError(f"{where}: joints given more than once: {dup}")
    unknown = [n for n in names if n not in robot.joint]
    if unknown:
        raise SceneError(
            f"{where}: joints not in robot {robot.name!r}: {unknown}; "
            f"its actuated joints are {list(robot.actuated_joint_names)}"
        )
    actuated = set(robot.actuated_joint_names)
    out, ignored = {}, []
    for n, v in zip(names, values):
        try:
            x = float(v)
        except (TypeError, ValueError) as exc:
            raise SceneError(f"{where}: joint {n!r} position {v!r} is not a number") from exc
        if not math.isfinite(x):
            raise SceneError(f"{where}: joint {n!r} position is {x}")
        if n in actuated:
            out[n] = x
        else:
            ignored.append(n)
    return out, ignored


def load_motion_request(
    source: Source, robot: RobotModel, *, clamp: bool = False
) -> MotionRequest:
    """Start state and joint-space goal of a MoveIt ``MotionPlanRequest``.

    ``source``: path or parsed mapping. The start comes from
    ``start_state.joint_state`` (``name`` + ``position`` lists); every actuated
    joint of ``robot`` must appear there. The goal comes from
    ``goal_constraints[0].joint_constraints`` (``joint_name`` + ``position``;
    tolerances are not used; further goal sets are ignored with a warning);
    actuated joints it leaves out keep their start value and are listed in
    ``goal_from_start``. Joint names unknown to the robot raise; names of its
    non-actuated joints (mimic followers, fixed) are dropped and listed in
    ``ignored``. Values outside the joint limits are reported, and with
    ``clamp=True`` moved onto the nearest limit.
    """
    doc = _read_document(source, "motion request")
    _check_keys(doc, "MotionPlanRequest", "motion request")
    names_order = robot.actuated_joint_names
    state = _require(doc, "start_state", "motion request")
    _check_keys(state, "RobotState", "start_state")
    js = _require(state, "joint_state", "start_state")
    where = "start_state.joint_state"
    _check_keys(js, "JointState", where)
    s_names = _as_list(_require(js, "name", where), f"{where}.name")
    s_vals = _as_list(_require(js, "position", where), f"{where}.position")
    start_map, ignored = _joint_values(s_names, s_vals, robot, where)
    missing = [n for n in names_order if n not in start_map]
    if missing:
        raise SceneError(f"{where}: actuated joints missing from the start state: {missing}")

    goals = _as_list(_require(doc, "goal_constraints", "motion request"), "goal_constraints")
    if not goals:
        raise SceneError("motion request: goal_constraints is empty")
    if len(goals) > 1:
        warn(f"motion request: {len(goals)} goal constraint sets; only the first is used", stacklevel=2)
    where = "goal_constraints[0]"
    _check_keys(goals[0], "Constraints", where)
    jcs = _as_list(_require(goals[0], "joint_constraints", where), f"{where}.joint_constraints")
    if not jcs:
        raise SceneError(f"{where}: no joint_constraints (only joint-space goals are supported)")
    g_names, g_vals = [], []
    for k, jc in enumerate(jcs):
        w = f"{where}.joint_constraints[{k}]"
        _check_keys(jc, "JointConstraint", w)
        g_names.append(_require(jc, "joint_name", w))
        g_vals.append(_require(jc, "position", w))
    goal_map, g_ignored = _joint_values(g_names, g_vals, robot, f"{where}.joint_constraints")
    goal_from_start = tuple(n for n in names_order if n not in goal_map)

    start = np.array([start_map[n] for n in names_order], dtype=float)
    goal = np.array([goal_map.get(n, start_map[n]) for n in names_order], dtype=float)
    lo, hi = robot.lower_limits, robot.upper_limits
    s_out = (start < lo) | (start > hi)
    g_out = (goal < lo) | (goal > hi)
    clamped: tuple[str, ...] = ()
    if clamp:
        clamped = tuple(n for n, a, b in zip(names_order, s_out, g_out) if a or b)
        start = np.clip(start, lo, hi)
        goal = np.clip(goal, lo, hi)
    start.setflags(write=False)
    goal.setflags(write=False)
    group = doc.get("group_name")
    return MotionRequest(
        joint_names=tuple(names_order),
        start=start,
        goal=goal,
        start_out_of_limits=tuple(n for n, o in zip(names_order, s_out) if o),
        goal_out_of_limits=tuple(n for n, o in zip(names_order, g_out) if o),
        clamped=clamped,
        goal_from_start=goal_from_start,
        ignored=tuple(dict.fromkeys(ignored + g_ignored)),
        group_name=group if isinstance(group, str) and group else None,
    )


# ------------------------------------------------------ MotionBenchMaker


class MBMProblem(NamedTuple):
    """One MotionBenchMaker problem: ``family`` (e.g. ``"cage"``), 1-based ``index``,
    and the parsed ``scene`` and ``request`` documents."""

    family: str
    index: int  # type: ignore[assignment]  # shadows tuple.index; kept: callers read .index
    scene: dict
    request: dict


_MBM_MEMBER = re.compile(r"(?:^|/)([A-Za-z0-9_]+?)(?:_panda)?/(scene|request)(\d+)\.yaml$")


def iter_mbm_problems(
    archive_path: str | os.PathLike,
    families: str | Iterable[str] | None = None,
    limit: int | None = None,
) -> Iterator[MBMProblem]:
    """Yield MotionBenchMaker problems from their tar archive, without extracting to disk.

    ``archive_path``: e.g. ``shared/benchmarks/mbm_panda/problems.tar.bz2``
    (layout ``problems/<family>_panda/sceneNNNN.yaml`` + ``requestNNNN.yaml``).
    ``families``: names without the ``_panda`` suffix (default: all, sorted);
    an unknown name raises :class:`SceneError` listing those present.
    ``limit``: at most this many problems *per family* (lowest indices first).
    Problems come out sorted by family, then index. A scene without its request
    (or the reverse) raises.
    """
    path = Path(archive_path)
    if not path.is_file():
        raise SceneError(f"MotionBenchMaker archive not found: {path}")
    if limit is not None and (not isinstance(limit, int) or limit < 0):
        raise SceneError(f"limit must be a non-negative integer or None, got {limit!r}")
    wanted = (
        None if families is None else ({families} if isinstance(families, str) else set(families))
    )
    found: dict[tuple[str, int], dict[str, bytes]] = {}
    present: set[str] = set()
    with tarfile.open(path, mode="r:*") as tar:
        for member in tar:
            if not member.isfile():
                continue
            m = _MBM_MEMBER.search(member.name)
            if m is None:
                continue
            family, kind, idx = m.group(1), m.group(2), int(m.group(3))
            present.add(family)
            if wanted is not None and family not in wanted:
                continue
            if member.size > MAX_FILE_BYTES:
                raise SceneError(f"{member.name}: {member.size} bytes, above the limit")
            fh = tar.extractfile(member)
            if fh is None:
                continue
            found.setdefault((family, idx), {})[kind] = fh.read()
    if wanted is not None:
        unknown = sorted(wanted - present)
        if unknown:
            raise SceneError(
                f"unknown MotionBenchMaker families {unknown}; the archive holds {sorted(present)}"
            )
    per_family: dict[str, int] = {}
    for family, idx in sorted(found):
        if limit is not None and per_family.get(family, 0) >= limit:
            continue
        parts = found[(family, idx)]
        if set(parts) != {"scene", "request"}:
            missing = ({"scene", "request"} - set(parts)).pop()
            raise SceneError(f"{path}: {family} problem {idx:04d} has no {missing} file")
        per_family[family] = per_family.get(family, 0) + 1
        origin = f"{path}:{family}/{idx:04d}"
        scene = _load_yaml_text(parts["scene"].decode("utf-8"), origin + " scene")
        request = _load_yaml_text(parts["request"].decode("utf-8"), origin + " request")
        yield MBMProblem(family, idx, scene, request)
