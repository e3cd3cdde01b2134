"""MJCF (MuJoCo) robots: a model compiled by MuJoCo, read into a frozen RobotModel.

MuJoCo itself compiles the document (``MjSpec.from_file`` then ``compile``, through the optional
``mujoco`` package, ``pip install 'fieldplan[mujoco]'``), so default classes, ``<include>``,
``meshdir``/``assetdir``, mesh ``scale`` and ``autolimits`` are resolved as MuJoCo resolves them;
fieldplan reads the compiled model. It is compiled with ``discardvisual``: geoms that take part in
no contact (``contype = conaffinity = 0`` and no ``<pair>``) are dropped before their meshes are
read. How the model becomes links and joints:

* every body but the world body is a link of the body's name (an unnamed one: ``body<id>``);
  the root link is ``world``, MuJoCo's world body, which has no geometry (its geoms are scene
  obstacles: see :func:`fieldplan.io.mjcf.load_mjcf_scene`);
* a body without joints hangs from its parent by a fixed joint ``<body>/weld``; so does a body
  with a ``free`` joint (only top-level bodies have one): it is read as fixed at the pose the
  model gives it (``qpos0``), the robot's base or a loose object standing where it stands;
* a ``hinge`` joint is ``revolute`` with its ``range`` (``continuous`` when not limited), a
  ``slide`` joint ``prismatic`` (an unlimited slide is an error); a ``ball`` joint raises
  :class:`~fieldplan.errors.UnsupportedJointError` naming it;
* a body of several joints is a chain: after each joint but the last comes a link without
  geometry named ``<body>/<joint>``; when the last joint is a hinge whose anchor (``pos``) is not
  the body's origin, the chain ends in a link ``<body>/<joint>`` at the anchor and a fixed joint
  ``<body>/anchor`` to the body's frame. Every ``q`` value is MuJoCo's ``qpos`` of that joint,
  ``ref`` included, so ranges and keyframes read unchanged;
* an equality ``<joint joint1= joint2= polycoef=>`` with ``polycoef[2:] = 0`` makes ``joint1``
  a mimic follower of ``joint2`` (``qpos1 = qpos1_0 + c0 + c1 (qpos2 - qpos2_0)``); a nonlinear
  one, or one without ``joint2``, raises :class:`~fieldplan.errors.MJCFError`; other equality
  constraints (connect, weld, tendon, ...) close loops fieldplan does not model: each is a
  warning (an error with ``strict=True``), as is an inactive joint equality;
* collision geometry: every geom MuJoCo can make contacts with (``contype`` or ``conaffinity``
  non-zero, or named in a ``<pair>``; MuJoCo's ``group`` is a viewer convention, not a
  collision rule, and is not read): ``box``, ``sphere``, ``capsule``, ``cylinder`` and ``mesh``
  exactly (a mesh as MuJoCo compiled it: the vertices of the convex hull MuJoCo collides it as,
  recentred and scaled by the compiler, at the geom's compiled pose; fieldplan's body is their
  hull, the same body; ``maxhullvert`` is honoured so),
  an ``ellipsoid`` as a covering polytope (see :func:`fieldplan.geometry.hulls.ellipsoid_cover`);
  ``plane``, ``hfield`` and ``sdf`` geoms on a body raise :class:`~fieldplan.errors.MJCFError`
  (a world-body plane is a scene obstacle). Links get no visual elements;
* the model's own pair rules (parent-child, ``<exclude>``, ``<pair>``, contype/conaffinity; see
  :mod:`fieldplan.robot.mjcf_pairs`) are the model's ``collision_filter``;
* each ``<key>`` is a named configuration (``robot.named_configurations[name]``; an unnamed key
  is ``key<i>``): its ``qpos`` of the actuated joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._rotations import quaternion_rows
from ..errors import MJCFError, UnsupportedJointError, require, warn
from .mjcf_pairs import link_exclusions, world_allowed
from .model import RobotModel
from .parts import (
    Box,
    Capsule,
    CollisionFilter,
    Cylinder,
    Ellipsoid,
    Geometry,
    GeometryElement,
    Joint,
    JointLimit,
    JointType,
    Keyframe,
    Link,
    Mimic,
    PointSet,
    Sphere,
    origin_from_matrix,
)
from .urdf import check_tree, resolve_mimics

__all__ = ["MJCF", "PLANE_HALF_SIZE", "PLANE_THICKNESS", "WORLD", "WorldGeom", "load_mjcf", "read_mjcf"]

#: The root link: MuJoCo's world body.
WORLD = "world"
#: A world-body plane is a box of 2 x this [m] square whose top face is the plane ...
PLANE_HALF_SIZE = 100.0
#: ... and this thick [m] below it: exact for anything within PLANE_HALF_SIZE of its centre.
PLANE_THICKNESS = 10.0

_FREE, _BALL, _SLIDE, _HINGE = 0, 1, 2, 3  # mjtJoint
_PLANE, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = 0, 2, 3, 4, 5, 6, 7  # mjtGeom
_GEOM_TYPES = {0: "plane", 1: "hfield", 2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder",
               6: "box", 7: "mesh", 8: "sdf"}
_EQ_JOINT = 2  # mjtEq


@dataclass(frozen=True, eq=False)
class WorldGeom:
    """A collision geom of the world body: its name (``geom<id>`` when unnamed), geometry, pose
    ``T_world_geom`` (4, 4) and the links MuJoCo's filter never lets touch it."""

    name: str
    geometry: Geometry
    T_world_geom: np.ndarray
    allowed_links: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class MJCF:
    """An MJCF read whole: the robot (every body) and the world body's collision geoms."""

    robot: RobotModel
    world_geoms: tuple[WorldGeom, ...]


def _pose(pos, quat_wxyz) -> np.ndarray:
    """(4, 4) transform of a MuJoCo position and quaternion ``(w, x, y, z)``."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    T = np.eye(4)
    T[:3, :3] = quaternion_rows(x, y, z, w)
    T[:3, 3] = pos
    return T


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _rotation(axis, angle: float) -> np.ndarray:
    half = 0.5 * angle
    return _pose((0.0, 0.0, 0.0), (math.cos(half), *(math.sin(half) * np.asarray(axis, float))))


class _Reader:
    """One compiled model read into links, joints and world geoms."""

    def __init__(self, m: Any, mujoco: Any, what: str, strict: bool):
        self.m, self.mj, self.what, self.strict = m, mujoco, what, strict
        self.body_names = [self._name("BODY", b) or f"body{b}" for b in range(m.nbody)]
        self.body_names[0] = WORLD
        self.joint_names = [self._name("JOINT", j) or f"joint{j}" for j in range(m.njnt)]
        explicit = {int(g) for g in (*m.pair_geom1, *m.pair_geom2)}
        self.collides = [bool(m.geom_contype[g] or m.geom_conaffinity[g]) or g in explicit
                         for g in range(m.ngeom)]

    def _name(self, kind: str, i: int) -> str:
        return self.mj.mj_id2name(self.m, getattr(self.mj.mjtObj, f"mjOBJ_{kind}"), i) or ""

    def geom_name(self, g: int) -> str:
        return self._name("GEOM", g) or f"geom{g}"

    def warn(self, message: str) -> None:
        if self.strict:
            raise MJCFError(message + " (strict mode)")
        warn(message + "; ignored", stacklevel=5)

    # ------------------------------------------------------------ geometry

    def geometry(self, g: int, *, world: bool) -> tuple[Geometry, np.ndarray]:
        """The geometry of geom ``g`` and its pose (4, 4) in its body's frame."""
        m = self.m
        kind, size = int(m.geom_type[g]), [float(v) for v in m.geom_size[g]]
        T = _pose(m.geom_pos[g], m.geom_quat[g])
        where = f"{self.what}: geom {self.geom_name(g)!r} of body {self.body_names[m.geom_bodyid[g]]!r}"
        if kind == _SPHERE:
            return Sphere(size[0]), T
        if kind == _CAPSULE:
            return Capsule(size[0], 2.0 * size[1]), T
        if kind == _CYLINDER:
            return Cylinder(size[0], 2.0 * size[1]), T
        if kind == _BOX:
            return Box((2.0 * size[0], 2.0 * size[1], 2.0 * size[2])), T
        if kind == _ELLIPSOID:
            if size[0] == size[1] == size[2]:
                return Sphere(size[0]), T
            return Ellipsoid((size[0], size[1], size[2])), T
        if kind == _MESH:
            mesh = int(m.geom_dataid[g])
            start, n = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
            used = np.arange(n)
            graph = int(m.mesh_graphadr[mesh])
            if graph >= 0:  # MuJoCo's hull of the mesh: [nvert, nface, edge adr (nvert), vertex ids (nvert), ...]
                nv = int(m.mesh_graph[graph])
                used = np.asarray(m.mesh_graph[graph + 2 + nv:graph + 2 + 2 * nv], dtype=int)
            vertices = np.array(m.mesh_vert[start + used], dtype=float)
            vertices.setflags(write=False)
            return PointSet(vertices, self._name("MESH", mesh) or f"mesh{mesh}"), T
        if kind == _PLANE and world:
            top = T @ _translation((0.0, 0.0, -0.5 * PLANE_THICKNESS))
            return Box((2 * PLANE_HALF_SIZE, 2 * PLANE_HALF_SIZE, PLANE_THICKNESS)), top
        on_body = " (a plane is read only in the world body, as a scene obstacle)" if kind == _PLANE else ""
        raise MJCFError(f"{where}: {_GEOM_TYPES.get(kind, str(kind))} geoms are not supported{on_body}; "
                        "supported: box, sphere, capsule, cylinder, ellipsoid, mesh")

    def collision_geoms(self, body: int) -> list[int]:
        """The geoms of ``body`` that take part in contacts."""
        start, count = int(self.m.body_geomadr[body]), int(self.m.body_geomnum[body])
        return [g for g in range(start, start + count) if self.collides[g]]

    def link(self, body: int) -> Link:
        elements = []
        for g in self.collision_geoms(body):
            geometry, T = self.geometry(g, world=False)
            elements.append(GeometryElement(geometry, origin_from_matrix(T), self.geom_name(g)))
        return Link(self.body_names[body], (), tuple(elements))

    # ------------------------------------------------------------ joints

    def joints(self, body: int) -> tuple[list[Joint], list[Link]]:
        """The joints that hang ``body`` from its parent, and the links without geometry between."""
        m, name = self.m, self.body_names[body]
        parent = self.body_names[int(m.body_parentid[body])]
        T = _pose(m.body_pos[body], m.body_quat[body])
        ids = list(range(int(m.body_jntadr[body]), int(m.body_jntadr[body]) + int(m.body_jntnum[body])))
        for j in ids:
            if int(m.jnt_type[j]) == _BALL:
                raise UnsupportedJointError(
                    f"{self.what}: joint {self.joint_names[j]!r} of body {name!r} is a ball joint; "
                    "fieldplan models hinge and slide joints (a free joint of a top-level body is read "
                    "as fixed)")
        if not ids or int(m.jnt_type[ids[0]]) == _FREE:
            return [Joint(f"{name}/weld", JointType.FIXED, parent, name, origin_from_matrix(T))], []
        joints, links, prev = [], [], parent
        for k, j in enumerate(ids):
            jtype, jname = int(m.jnt_type[j]), self.joint_names[j]
            axis = np.asarray(m.jnt_axis[j], dtype=float)
            ref = float(m.qpos0[m.jnt_qposadr[j]])
            limited = bool(m.jnt_limited[j])
            limit = JointLimit(float(m.jnt_range[j][0]), float(m.jnt_range[j][1])) if limited else None
            if jtype == _HINGE:
                anchor = np.asarray(m.jnt_pos[j], dtype=float)
                T = T @ _translation(anchor) @ _rotation(axis, -ref)
                after = _translation(-anchor)
                jt = JointType.REVOLUTE if limited else JointType.CONTINUOUS
            else:
                if not limited:
                    raise MJCFError(
                        f"{self.what}: slide joint {jname!r} of body {name!r} has no range; "
                        "fieldplan needs finite limits on a prismatic joint (give it range=)")
                T = T @ _translation(-ref * axis)
                anchor = np.zeros(3)
                after = np.eye(4)
                jt = JointType.PRISMATIC
            last = k == len(ids) - 1
            child = name if last and not anchor.any() else f"{name}/{jname}"
            joints.append(Joint(jname, jt, prev, child, origin_from_matrix(T),
                                tuple(float(v) for v in axis), limit))  # type: ignore[arg-type]
            if child != name:
                links.append(Link(child))
            prev, T = child, after
        if prev != name:
            joints.append(Joint(f"{name}/anchor", JointType.FIXED, prev, name, origin_from_matrix(T)))
        return joints, links

    def mimics(self, joints: list[Joint]) -> list[Joint]:
        """``joints`` with the joint equalities of the model as mimic followers."""
        m = self.m
        by_name = {j.name: j for j in joints}
        followers: dict[str, Mimic] = {}
        for e in range(m.neq):
            label = self._name("EQUALITY", e) or f"equality {e}"
            if int(m.eq_type[e]) != _EQ_JOINT:
                self.warn(f"{self.what}: {label!r} is a {_eq_type(self.mj, int(m.eq_type[e]))} "
                          "equality constraint; fieldplan models the kinematic tree, not its loops")
                continue
            j1, j2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
            n1 = self.joint_names[j1]
            if not m.eq_active0[e]:
                self.warn(f"{self.what}: joint equality {label!r} on joint {n1!r} is inactive")
                continue
            c = [float(v) for v in m.eq_data[e][:5]]
            if j2 < 0:
                raise MJCFError(f"{self.what}: joint equality {label!r} holds joint {n1!r} at a "
                                "constant (no joint2); fieldplan reads joint equalities as mimic joints")
            n2 = self.joint_names[j2]
            if any(c[2:]):
                raise MJCFError(f"{self.what}: joint equality {label!r} couples joint {n1!r} to {n2!r} "
                                f"by a nonlinear polycoef {c}; only linear couplings (polycoef[2:] = 0) "
                                "are mimic joints")
            if n1 in followers:
                raise MJCFError(f"{self.what}: joint {n1!r} follows two joint equalities")
            if n1 not in by_name or n2 not in by_name:
                raise MJCFError(f"{self.what}: joint equality {label!r} names a joint that is not a "
                                f"hinge or slide joint of the robot ({n1!r}, {n2!r})")
            y0, x0 = float(m.qpos0[m.jnt_qposadr[j1]]), float(m.qpos0[m.jnt_qposadr[j2]])
            followers[n1] = Mimic(n2, c[1], y0 + c[0] - c[1] * x0)
        return [Joint(j.name, j.type, j.parent, j.child, j.origin, j.axis, j.limit, followers[j.name])
                if j.name in followers else j for j in joints]

    # ------------------------------------------------------------ whole model

    def read(self, name: str, source: Path | None) -> MJCF:
        m = self.m
        links, joints = [Link(WORLD)], []
        for b in range(1, m.nbody):
            js, between = self.joints(b)
            joints.extend(js)
            links.extend(between)
            links.append(self.link(b))
        root = check_tree(links, joints)
        joints = resolve_mimics(self.mimics(joints))
        link_geoms = {self.body_names[b]: self.collision_geoms(b) for b in range(1, m.nbody)}
        model = RobotModel(name, tuple(links), tuple(joints), root, source=source,
                           collision_filter=CollisionFilter(link_exclusions(m, link_geoms)),
                           keyframes=self.keyframes([j for j in joints if j.is_actuated]))
        world = []
        for g in self.collision_geoms(0):
            geometry, T = self.geometry(g, world=True)
            world.append(WorldGeom(self.geom_name(g), geometry, T, world_allowed(m, g, link_geoms)))
        return MJCF(model, tuple(world))

    def keyframes(self, actuated: list[Joint]) -> tuple[Keyframe, ...]:
        m = self.m
        index = {n: j for j, n in enumerate(self.joint_names)}
        adr = [int(m.jnt_qposadr[index[j.name]]) for j in actuated]
        return tuple(Keyframe(self._name("KEY", k) or f"key{k}",
                              tuple(float(m.key_qpos[k][a]) for a in adr)) for k in range(m.nkey))


def _eq_type(mujoco: Any, code: int) -> str:
    names = {int(v): k.removeprefix("mjEQ_").lower() for k, v in mujoco.mjtEq.__members__.items()}
    return names.get(code, str(code))


def read_mjcf(source: Any, *, strict: bool = False) -> MJCF:
    """Compile the MJCF ``source`` (a path, or the XML text) with MuJoCo and read the robot and the
    world body's collision geoms (see the module docstring for every reading).

    A path's files (``<include>``, meshes) are found as MuJoCo finds them, from the file's folder
    and the compiler's ``meshdir``/``assetdir``; text is compiled as text, its file references
    MuJoCo's to resolve. Raises :class:`~fieldplan.errors.OptionalDependencyError` without
    ``mujoco``, :class:`~fieldplan.errors.MJCFError` for a document MuJoCo refuses (its message)
    or one holding what fieldplan does not model, and
    :class:`~fieldplan.errors.UnsupportedJointError` for a ball joint.
    """
    mujoco = require("mujoco", "mujoco")
    path = Path(source).resolve() if not (isinstance(source, str) and source.lstrip().startswith("<")) \
        else None
    what = f"MJCF {str(path)!r}" if path else "MJCF"
    try:
        spec = mujoco.MjSpec.from_file(str(path)) if path else mujoco.MjSpec.from_string(source)
        spec.compiler.discardvisual = True  # visual-only geoms and their meshes are never read
        m = spec.compile()
    except ValueError as exc:
        raise MJCFError(f"MuJoCo cannot compile {what}: {exc}") from exc
    name = spec.modelname if spec.modelname and spec.modelname != "MuJoCo Model" else \
        (path.stem if path else "robot")
    return _Reader(m, mujoco, what, strict).read(name, path)


def load_mjcf(source: Any, *, strict: bool = False) -> RobotModel:
    """The robot of the MJCF ``source`` (see :func:`read_mjcf`)."""
    return read_mjcf(source, strict=strict).robot
