"""Alternative URDF loaders producing the same :class:`~fieldplan.robot.model.RobotModel`.

``"builtin"`` is :func:`fieldplan.robot.loader.load_robot` (URDF, or MJCF through ``mujoco``). ``"urchin"`` and
``"pybullet"`` parse with those packages (installed through the extras
``fieldplan[urchin]`` / ``fieldplan[pybullet]``) and convert their result;
they are useful as cross-checks. In every backend the document is first read
and vetted by fieldplan's safe XML reader (size bound, no DTD/entities), and
the third-party parser only ever sees those vetted bytes. Mesh URIs are
resolved by fieldplan's resolver, so ``package_dirs`` works the same way.

Known differences of the ``"pybullet"`` backend (pybullet's model, not bugs):

* ``<mimic>`` is ignored by pybullet: mimic followers come back as ordinary
  actuated joints (``mimic=None``).
* Links and joints are in pybullet's order (base, then one link per joint in
  pybullet's traversal order), which can differ from document order; so the
  actuated joint order can differ too. Compare by name.
* A ``continuous`` joint that has a ``<limit>`` comes back as ``revolute``
  with those limits (pybullet stores both the same way).
* A link without ``<visual>`` gets pybullet's visual copy of its collision
  shapes; geometry names and effort/velocity of continuous joints are lost.
* Transforms are recomputed from pybullet's centre-of-mass frames, so they
  match the URDF to floating-point round-off (~1e-12), not bit for bit.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .._rotations import quaternion_rows
from ..errors import FieldplanError, ParameterError, URDFValidationError, require, warn
from .loader import load_robot
from .mesh_uri import PackageDirs, PackageFinder, resolve_mesh_uri
from .model import RobotModel
from .parts import (
    Box,
    Cylinder,
    Geometry,
    GeometryElement,
    Joint,
    JointLimit,
    JointType,
    Link,
    Mesh,
    Mimic,
    Sphere,
    origin_from_matrix,
)
from .urdf_schema import unknown_markup
from .xml import parse_xml, read_xml_source

__all__ = ["BACKENDS", "load_robot_with"]

BACKENDS = ("builtin", "urchin", "pybullet")


def load_robot_with(
    backend: str,
    path: Any,
    package_dirs: PackageDirs = None,
    strict: bool = False,
    missing_meshes: str = "error",
) -> RobotModel:
    """Load the URDF file ``path`` with ``backend`` (one of :data:`BACKENDS`).

    ``strict``: see :func:`~fieldplan.robot.urdf.load_robot`; the other
    backends apply its check of unknown elements and attributes (warnings, or
    :class:`URDFValidationError` when strict) and otherwise parse as they do.
    ``missing_meshes="fallback"`` (see :func:`~fieldplan.robot.urdf.load_robot`)
    is the builtin backend's only.

    Raises :class:`ParameterError` for an unknown backend,
    :class:`~fieldplan.errors.OptionalDependencyError` when its package is
    missing, and fieldplan's URDF/mesh errors otherwise.
    """
    if backend not in BACKENDS:
        raise ParameterError(f"unknown URDF backend {backend!r}; valid backends: {list(BACKENDS)}")
    if backend == "builtin":
        return load_robot(path, package_dirs, strict, missing_meshes=missing_meshes)
    if missing_meshes != "error":
        raise ParameterError(
            f"missing_meshes={missing_meshes!r} is supported by the 'builtin' backend only"
        )
    data, src = read_xml_source(path, "URDF")
    what = f"URDF {str(src)!r}" if src else "URDF"
    root = parse_xml(data, what)  # vet before a third-party parser sees it
    for message in unknown_markup(root, what):
        if strict:
            raise URDFValidationError(message + " (strict mode)")
        warn(message + "; ignored")
    base_dir = src.parent if src else None
    finder = PackageFinder(package_dirs, base_dir)
    if backend == "urchin":
        return _load_urchin(data, src, base_dir, finder)
    return _load_pybullet(data, src, base_dir, finder)


# --------------------------------------------------------------------------- helpers


def _quat_matrix(pos, quat_xyzw) -> np.ndarray:
    """(4, 4) transform of a pybullet position and quaternion ``(x, y, z, w)``."""
    T = np.eye(4)
    if any(quat_xyzw):  # pybullet's frames are never zero quaternions; keep identity if one is
        T[:3, :3] = quaternion_rows(*(float(v) for v in quat_xyzw))
    T[:3, 3] = pos
    return T


# --------------------------------------------------------------------------- urchin


def _load_urchin(
    data: bytes, src: Path | None, base_dir: Path | None, finder: PackageFinder
) -> RobotModel:
    urchin = require("urchin", "urchin")
    # urchin resolves package:// only through ROS_PACKAGE_PATH (0.0.31) or its own rules (older
    # releases): it is handed absolute paths from fieldplan's resolver instead, so package_dirs
    # works and no process-wide environment is touched.
    text, back = _rewrite_meshes(data, base_dir, finder)
    fh = io.BytesIO(text)
    fh.name = str(src) if src else "robot.urdf"  # urchin takes its base folder from .name
    try:
        u = urchin.URDF.load(fh, lazy_load_meshes=True)
    except FieldplanError:
        raise
    except Exception as exc:  # urchin raises ValueError/KeyError/... on bad robots
        raise URDFValidationError(
            f"urchin cannot load the URDF: {type(exc).__name__}: {exc}"
        ) from exc

    def geometry(g, link: str) -> Geometry | None:
        if g.box is not None:
            return Box(tuple(float(v) for v in g.box.size))  # type: ignore[arg-type]
        if g.cylinder is not None:
            return Cylinder(float(g.cylinder.radius), float(g.cylinder.length))
        if g.sphere is not None:
            return Sphere(float(g.sphere.radius))
        if g.mesh is not None:
            path = g.mesh.filename
            s = [float(v) for v in (g.mesh.scale if g.mesh.scale is not None else (1.0,))]
            s = s * 3 if len(s) == 1 else s
            return Mesh(back.get(path, path), (s[0], s[1], s[2]), Path(path))
        return None

    def elements(items, link: str) -> tuple[GeometryElement, ...]:
        out = []
        for it in items:
            g = geometry(it.geometry, link)
            if g is not None:
                out.append(
                    GeometryElement(g, origin_from_matrix(it.origin), getattr(it, "name", None))
                )
        return tuple(out)

    links = tuple(
        Link(ul.name, elements(ul.visuals, ul.name), elements(ul.collisions, ul.name))
        for ul in u.links
    )
    joints = []
    for j in u.joints:
        try:
            jt = JointType(j.joint_type)
        except ValueError:
            from ..errors import UnsupportedJointError

            raise UnsupportedJointError(
                f"joint {j.name!r}: type {j.joint_type!r} is not supported"
            ) from None
        limit = None
        if j.limit is not None and jt is not JointType.FIXED:
            lo = float(j.limit.lower) if j.limit.lower is not None else 0.0
            hi = float(j.limit.upper) if j.limit.upper is not None else 0.0
            limit = JointLimit(lo, hi, float(j.limit.effort or 0.0), float(j.limit.velocity or 0.0))
        mimic = None
        if j.mimic is not None:
            mimic = Mimic(j.mimic.joint, float(j.mimic.multiplier), float(j.mimic.offset))
        axis = (1.0, 0.0, 0.0)
        if jt is not JointType.FIXED and j.axis is not None:
            a = np.asarray(j.axis, float)
            axis = tuple(float(v) for v in a / np.linalg.norm(a))  # type: ignore[assignment]
        joints.append(
            Joint(j.name, jt, j.parent, j.child, origin_from_matrix(j.origin), axis, limit, mimic)
        )
    root = u.base_link.name
    return RobotModel(u.name, links, tuple(joints), root, source=src)


# --------------------------------------------------------------------------- pybullet


@contextlib.contextmanager
def _quiet_stdout():
    """Silence pybullet's C-level prints on fd 1 (library code must not print)."""
    try:
        fd = os.dup(1)
    except OSError:  # pragma: no cover - no stdout at all
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)


def _rewrite_meshes(
    data: bytes, base_dir: Path | None, finder: PackageFinder
) -> tuple[bytes, dict[str, str]]:
    """The vetted URDF with every mesh filename replaced by its resolved absolute path."""
    from lxml import etree

    root = parse_xml(data)
    back: dict[str, str] = {}
    for link in root.iter("link"):
        for mesh in link.iter("mesh"):
            uri = mesh.get("filename")
            if uri:
                path = str(
                    resolve_mesh_uri(uri.strip(), base_dir, link=link.get("name"), _finder=finder)
                )
                back.setdefault(path, uri)
                mesh.set("filename", path)
    return etree.tostring(root, xml_declaration=True, encoding="utf-8"), back


def _load_pybullet(
    data: bytes, src: Path | None, base_dir: Path | None, finder: PackageFinder
) -> RobotModel:
    p = require("pybullet", "pybullet")
    text, back = _rewrite_meshes(data, base_dir, finder)
    with tempfile.TemporaryDirectory(prefix="fieldplan-pb-") as tmp:
        tmp_urdf = Path(tmp) / "robot.urdf"
        tmp_urdf.write_bytes(text)
        with _quiet_stdout():
            cid = p.connect(p.DIRECT)
        try:
            with _quiet_stdout():
                try:
                    body = p.loadURDF(
                        str(tmp_urdf),
                        useFixedBase=True,
                        flags=p.URDF_USE_IMPLICIT_CYLINDER,  # URDF_MAINTAIN_LINK_ORDER crashes pybullet 3.2.7 on UR5
                        physicsClientId=cid,
                    )
                except p.error as exc:
                    raise URDFValidationError(f"pybullet cannot load the URDF: {exc}") from exc
            return _pybullet_model(p, cid, body, src, back)
        finally:
            p.disconnect(physicsClientId=cid)


def _pybullet_model(p, cid: int, body: int, src: Path | None, back: dict[str, str]) -> RobotModel:
    base_name, robot_name = (s.decode("utf-8") for s in p.getBodyInfo(body, physicsClientId=cid))
    n = p.getNumJoints(body, physicsClientId=cid)
    infos = [p.getJointInfo(body, i, physicsClientId=cid) for i in range(n)]
    names = [base_name] + [info[12].decode("utf-8") for info in infos]

    def T_link_com(i: int) -> np.ndarray:
        d = p.getDynamicsInfo(body, i, physicsClientId=cid)
        return _quat_matrix(d[3], d[4])

    coms = {i: T_link_com(i) for i in range(-1, n)}

    def geometry(gtype: int, dims, filename: bytes, link: str) -> Geometry | None:
        if gtype == p.GEOM_BOX:
            return Box(tuple(float(v) for v in dims[:3]))  # type: ignore[arg-type]
        if gtype == p.GEOM_SPHERE:
            return Sphere(float(dims[0]))
        if gtype == p.GEOM_CYLINDER:
            return Cylinder(float(dims[1]), float(dims[0]))
        if gtype == p.GEOM_MESH:
            path = filename.decode("utf-8", "replace")
            if not os.path.isfile(path):
                return None
            sx, sy, sz = (float(v) for v in dims[:3])
            return Mesh(back.get(path, path), (sx, sy, sz), Path(path).resolve())
        return None  # capsules/planes: not URDF shapes fieldplan models

    collisions: dict[int, list[GeometryElement]] = {i: [] for i in range(-1, n)}
    for i in range(-1, n):
        for shape in p.getCollisionShapeData(body, i, physicsClientId=cid):
            g = geometry(shape[2], shape[3], shape[4], names[i + 1])
            if g is not None:  # collision frames are given in the link's centre-of-mass frame
                T = coms[i] @ _quat_matrix(shape[5], shape[6])
                collisions[i].append(GeometryElement(g, origin_from_matrix(T)))
    visuals: dict[int, list[GeometryElement]] = {i: [] for i in range(-1, n)}
    for shape in p.getVisualShapeData(body, physicsClientId=cid):
        i = shape[1]
        g = geometry(shape[2], shape[3], shape[4], names[i + 1])
        if g is not None and i in visuals:  # visual frames are given in the URDF link frame
            visuals[i].append(
                GeometryElement(g, origin_from_matrix(_quat_matrix(shape[5], shape[6])))
            )
    links = tuple(Link(names[i + 1], tuple(visuals[i]), tuple(collisions[i])) for i in range(-1, n))

    joints = []
    for i, info in enumerate(infos):
        name, jtype, parent = info[1].decode("utf-8"), info[2], info[16]
        lower, upper, effort, velocity = info[8], info[9], info[10], info[11]
        # parentFrame: joint frame in the parent's COM frame, orientation reported inverted;
        # the child's COM frame hangs off the joint frame by the child's inertial rotation.
        T_pf = _quat_matrix(info[14], (0.0, 0.0, 0.0, 1.0))
        T_pf[:3, :3] = _quat_matrix((0, 0, 0), info[15])[:3, :3].T
        R_child_com = coms[i][:3, :3]
        T = coms[parent] @ T_pf
        T[:3, :3] = T[:3, :3] @ R_child_com.T
        axis = (1.0, 0.0, 0.0)
        limit = None
        if jtype == p.JOINT_FIXED:
            jt = JointType.FIXED
        elif jtype in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
            a = R_child_com @ np.asarray(info[13], float)
            axis = tuple(float(v) for v in a / np.linalg.norm(a))  # type: ignore[assignment]
            if jtype == p.JOINT_REVOLUTE and lower > upper:  # pybullet's encoding of "no limit"
                jt = JointType.CONTINUOUS
            else:
                jt = JointType.REVOLUTE if jtype == p.JOINT_REVOLUTE else JointType.PRISMATIC
                limit = JointLimit(float(lower), float(upper), float(effort), float(velocity))
        else:
            from ..errors import UnsupportedJointError

            raise UnsupportedJointError(
                f"joint {name!r}: pybullet joint type {jtype} is not supported"
            )
        joints.append(
            Joint(
                name, jt, names[parent + 1], names[i + 1], origin_from_matrix(T), axis, limit, None
            )
        )
    return RobotModel(robot_name, links, tuple(joints), base_name, source=src)
