"""URDF parsing and validation into a frozen robot model.

:func:`load_robot` turns a URDF (path, XML string/bytes or file-like object)
into a frozen :class:`~fieldplan.robot.model.RobotModel`. Lengths are [m], angles
[rad]. The document is untrusted: DTDs and entity declarations are refused
before parsing, the parser has entities, DTD loading and network switched
off, and documents larger than :data:`MAX_URDF_BYTES` are refused.

Actuated joints (the order of every ``q``) are the joints that are neither
``fixed`` nor mimic followers, in document order.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from lxml import etree

from ..errors import (
    MeshNotFoundError,
    ParameterError,
    UnsupportedJointError,
    URDFValidationError,
    warn,
)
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
    Origin,
    Sphere,
)
from .urdf_schema import unknown_markup
from .xml import children, locate, parse_floats, parse_xml, read_xml_source

__all__ = ["MISSING_MESHES", "check_tree", "load_robot", "resolve_mimics", "robot_from_root"]


_SUPPORTED_TYPES = {t.value: t for t in JointType}
_UNSUPPORTED_TYPES = ("floating", "planar")
_SHAPE_TAGS = ("box", "cylinder", "sphere", "mesh")

def _float_attr(el, attr: str, where: str, default: float | None = None) -> float:
    text = el.get(attr)
    if text is None:
        if default is None:
            raise URDFValidationError(f"{where}: missing attribute {attr!r}")
        return default
    return parse_floats(text, 1, attr, where)[0]


def _vec3_attr(el, attr: str, where: str, default=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
    text = el.get(attr)
    if text is None:
        return default
    return parse_floats(text, 3, attr, where)  # type: ignore[return-value]


def _positive(values, attr: str, where: str) -> None:
    for v in values:
        if not v > 0:
            raise URDFValidationError(f"{where}: attribute {attr!r} must be > 0, got {v!r}")


def _name(el, where: str) -> str:
    name = el.get("name")
    if name is None or not name.strip():
        raise URDFValidationError(f"{where}: missing or empty attribute 'name'")
    return name


# ---------------------------------------------------------------------------
# URDF -> RobotModel
# ---------------------------------------------------------------------------


class _Builder:
    def __init__(
        self,
        strict: bool,
        resolve_meshes: bool,
        finder: PackageFinder,
        base_dir: Path | None,
        missing_meshes: str = "error",
    ):
        self.strict = strict
        self.resolve_meshes = resolve_meshes
        self.missing_meshes = missing_meshes
        self.dropped: set[str] = set()  # links that lost an element to missing_meshes="fallback"
        self.finder = finder
        self.base_dir = base_dir

    def warn(self, msg: str, effect: str = "") -> None:
        """A :class:`~fieldplan.errors.FieldplanWarning` (``msg; effect``), or an error in strict mode."""
        if self.strict:
            raise URDFValidationError(msg + " (strict mode)")
        warn(f"{msg}; {effect}" if effect else msg, stacklevel=4)

    # -- geometry -----------------------------------------------------------

    def origin(self, parent_el, where: str) -> Origin:
        found = children(parent_el, "origin")
        if not found:
            return Origin()
        el = found[0]
        w = locate(el, where)
        return Origin(_vec3_attr(el, "xyz", w), _vec3_attr(el, "rpy", w))

    def shape(self, el, where: str, link: str, mesh_optional: bool = False) -> Geometry | None:
        """The shape of ``el``; ``mesh_optional``: an unresolvable mesh warns (path None).

        None when the mesh cannot be found and ``missing_meshes="fallback"`` drops it.
        """
        w = locate(el, where)
        if el.tag == "box":
            if el.get("size") is None:
                raise URDFValidationError(f"{w}: missing attribute 'size'")
            size = parse_floats(el.get("size"), 3, "size", w)
            _positive(size, "size", w)
            return Box(size)  # type: ignore[arg-type]
        if el.tag == "cylinder":
            r, L = _float_attr(el, "radius", w), _float_attr(el, "length", w)
            _positive([r], "radius", w)
            _positive([L], "length", w)
            return Cylinder(r, L)
        if el.tag == "sphere":
            r = _float_attr(el, "radius", w)
            _positive([r], "radius", w)
            return Sphere(r)
        # mesh
        filename = el.get("filename")
        if filename is None or not filename.strip():
            raise URDFValidationError(f"{w}: missing or empty attribute 'filename'")
        scale: tuple[float, ...] = (1.0, 1.0, 1.0)
        if el.get("scale") is not None:
            scale = parse_floats(el.get("scale"), (1, 3), "scale", w)
            if len(scale) == 1:
                scale = scale * 3
            if 0.0 in scale:  # a negative factor mirrors the mesh; zero flattens it
                raise URDFValidationError(f"{w}: attribute 'scale' must be non-zero, got {scale}")
        path = None
        if self.resolve_meshes:
            try:
                path = resolve_mesh_uri(
                    filename.strip(), self.base_dir, link=link, _finder=self.finder
                )
            except MeshNotFoundError as exc:
                found = " ".join(str(exc).removeprefix(f"link {link!r}: ").split())
                if mesh_optional:
                    self.warn(f"{where}: {found}; the link's collision geometry stands in for it")
                elif self.missing_meshes == "fallback":
                    warn(f"{where}: {found}; element dropped (missing_meshes='fallback')")
                    self.dropped.add(link)
                    return None
                else:
                    raise MeshNotFoundError(
                        f"{exc} (missing_meshes='fallback' loads the robot without this element, "
                        "its link falling back to its other collision elements or its visual "
                        "geometry)"
                    ) from None
        return Mesh(filename, scale, path)  # type: ignore[arg-type]

    def element(
        self, el, kind: str, index: int, link: str, mesh_optional: bool = False
    ) -> GeometryElement | None:
        where = f"link {link!r} <{kind}> #{index}"
        origin = self.origin(el, where)
        geoms = children(el, "geometry")
        if not geoms:
            self.warn(f"{where} has no <geometry>; element dropped")
            return None
        if len(geoms) > 1:
            raise URDFValidationError(f"{where} has {len(geoms)} <geometry> elements; expected one")
        shapes = [c for c in geoms[0] if isinstance(c.tag, str)]
        known = [c for c in shapes if c.tag in _SHAPE_TAGS]
        unknown = [c.tag for c in shapes if c.tag not in _SHAPE_TAGS]
        if unknown:
            self.warn(f"{where}: unknown geometry {unknown} (valid: {list(_SHAPE_TAGS)}); ignored")
        if not known:
            if not unknown:
                self.warn(f"{where}: empty <geometry>; element dropped")
            return None
        if len(known) > 1:
            raise URDFValidationError(
                f"{where}: <geometry> holds {len(known)} shapes; expected one"
            )
        shape = self.shape(known[0], where, link, mesh_optional)
        return None if shape is None else GeometryElement(shape, origin, el.get("name"))

    def link(self, el) -> Link:
        name = _name(el, locate(el, "robot"))
        out: dict[str, tuple[GeometryElement, ...]] = {}
        # Collision first: a visual mesh that cannot be found is only a warning when
        # collision geometry exists, since collision checking never reads visuals.
        for kind in ("collision", "visual"):
            items = []
            for i, sub in enumerate(children(el, kind)):
                g = self.element(sub, kind, i, name, kind == "visual" and bool(out["collision"]))
                if g is not None:
                    items.append(g)
            out[kind] = tuple(items)
        if name in self.dropped and not out["collision"]:
            stand_in = "its visual geometry" if out["visual"] else "no geometry (never collides)"
            warn(f"link {name!r}: no collision element is left; the link is checked with {stand_in}")
        elif out["visual"] and not out["collision"]:
            self.warn(f"link {name!r} has visual but no collision geometry")
        return Link(name, out["visual"], out["collision"])

    # -- joints -------------------------------------------------------------

    def joint(self, el) -> Joint:
        name = _name(el, locate(el, "robot"))
        where = f"joint {name!r}"
        jtype = el.get("type")
        if jtype in _UNSUPPORTED_TYPES:
            raise UnsupportedJointError(
                f"{where}: joint type {jtype!r} is not supported (supported: {sorted(_SUPPORTED_TYPES)})"
            )
        if jtype not in _SUPPORTED_TYPES:
            raise URDFValidationError(
                f"{where}: unknown joint type {jtype!r} (valid: {sorted(_SUPPORTED_TYPES)})"
            )
        jt = _SUPPORTED_TYPES[jtype]
        links = {}
        for tag in ("parent", "child"):
            found = children(el, tag)
            if len(found) != 1 or not (found[0].get("link") or "").strip():
                raise URDFValidationError(f"{where}: needs exactly one <{tag} link=...>")
            links[tag] = found[0].get("link")
        origin = self.origin(el, where)
        axis = (1.0, 0.0, 0.0)
        axes = children(el, "axis")
        if axes:
            w = locate(axes[0], where)
            raw = _vec3_attr(axes[0], "xyz", w, default=(1.0, 0.0, 0.0))
            norm = math.sqrt(sum(a * a for a in raw))
            if jt is not JointType.FIXED:
                if not norm > 1e-12 or not math.isfinite(norm):
                    raise URDFValidationError(f"{w}: axis {raw} has zero length")
                axis = tuple(a / norm for a in raw)  # type: ignore[assignment]
        limit = None
        limits = children(el, "limit")
        if limits:
            w = locate(limits[0], where)
            lo = _float_attr(limits[0], "lower", w, 0.0)
            hi = _float_attr(limits[0], "upper", w, 0.0)
            effort = _float_attr(limits[0], "effort", w, 0.0)
            velocity = _float_attr(limits[0], "velocity", w, 0.0)
            if jt in (JointType.REVOLUTE, JointType.PRISMATIC) and lo > hi:
                raise URDFValidationError(f"{w}: lower limit {lo} > upper limit {hi}")
            limit = JointLimit(lo, hi, effort, velocity)
        elif jt in (JointType.REVOLUTE, JointType.PRISMATIC):
            raise URDFValidationError(f"{where}: a {jtype} joint needs a <limit lower= upper=>")
        if jt is JointType.FIXED:
            limit = None
        mimic = None
        mimics = children(el, "mimic")
        if mimics:
            w = locate(mimics[0], where)
            leader = mimics[0].get("joint")
            if not leader:
                raise URDFValidationError(f"{w}: missing attribute 'joint'")
            if leader == name:
                raise URDFValidationError(f"{w}: joint mimics itself")
            mimic = Mimic(
                leader,
                _float_attr(mimics[0], "multiplier", w, 1.0),
                _float_attr(mimics[0], "offset", w, 0.0),
            )
            if jt is JointType.FIXED:
                self.warn(f"{w}: a fixed joint cannot move, its <mimic> is ignored")
                mimic = None
        return Joint(name, jt, links["parent"], links["child"], origin, axis, limit, mimic)


def _prefixed_leader(follower: str, leader: str, names: Iterable[str]) -> str | None:
    """The one joint named ``P + leader`` where ``P`` also starts ``follower``, else None.

    Robots assembled from prefixed copies of a part (``Left_``/``Right_`` hands) often keep the
    part's unprefixed mimic leaders; the copy's own leader is the only safe reading.
    """
    found = [
        n for n in names
        if len(n) > len(leader) and n.endswith(leader) and follower.startswith(n[: -len(leader)])
    ]
    return found[0] if len(found) == 1 else None


def resolve_mimics(joints: list[Joint], builder: _Builder | None = None) -> list[Joint]:
    """Point every mimic follower at an actuated leader, composing mimic-of-mimic chains.

    A leader that does not exist is read as the follower's prefixed copy of it when exactly one
    such joint exists (warned through ``builder``, an error in strict mode).
    """
    joints = [_with_prefixed_leader(j, joints, builder) for j in joints]
    by_name = {j.name: j for j in joints}
    out = []
    for j in joints:
        if j.mimic is None:
            out.append(j)
            continue
        mult, off, cur, seen = 1.0, 0.0, j, [j.name]
        while cur.mimic is not None:
            m = cur.mimic
            leader = by_name.get(m.joint)
            if leader is None:
                raise URDFValidationError(
                    f"joint {cur.name!r}: mimic leader {m.joint!r} does not exist"
                )
            if leader.type is JointType.FIXED:
                raise URDFValidationError(
                    f"joint {cur.name!r}: mimic leader {m.joint!r} is a fixed joint"
                )
            # q_cur = m.mult * q_leader + m.off; q_j = mult * q_cur + off
            mult, off = mult * m.multiplier, mult * m.offset + off
            if leader.name in seen:
                raise URDFValidationError(
                    f"joint {j.name!r}: mimic chain forms a cycle {seen + [leader.name]}"
                )
            seen.append(leader.name)
            cur = leader
        if not (math.isfinite(mult) and math.isfinite(off)):
            raise URDFValidationError(
                f"joint {j.name!r}: mimic chain gives a non-finite multiplier/offset"
            )
        out.append(
            Joint(
                j.name,
                j.type,
                j.parent,
                j.child,
                j.origin,
                j.axis,
                j.limit,
                Mimic(cur.name, mult, off),
            )
        )
    return out


def check_tree(links: list[Link], joints: list[Joint]) -> str:
    """Validate names and tree shape; return the root link name."""
    if not links:
        raise URDFValidationError("robot has no <link>")
    names: set[str] = set()
    for link in links:
        if link.name in names:
            raise URDFValidationError(f"duplicate link name {link.name!r}")
        names.add(link.name)
    jnames: set[str] = set()
    parent_of: dict[str, Joint] = {}
    children: dict[str, list[str]] = {}
    for j in joints:
        if j.name in jnames:
            raise URDFValidationError(f"duplicate joint name {j.name!r}")
        jnames.add(j.name)
        for role, ln in (("parent", j.parent), ("child", j.child)):
            if ln not in names:
                raise URDFValidationError(f"joint {j.name!r}: {role} link {ln!r} does not exist")
        if j.parent == j.child:
            raise URDFValidationError(
                f"joint {j.name!r}: link {j.child!r} is its own parent (cycle)"
            )
        if j.child in parent_of:
            raise URDFValidationError(
                f"link {j.child!r} has two parents: joints {parent_of[j.child].name!r} and {j.name!r}"
            )
        parent_of[j.child] = j
        children.setdefault(j.parent, []).append(j.child)
    roots = [link.name for link in links if link.name not in parent_of]
    if not roots:
        raise URDFValidationError(
            "the joints form a cycle: every link has a parent, so there is no root"
        )
    if len(roots) > 1:
        shown = ", ".join(repr(r) for r in roots[:10]) + (" ..." if len(roots) > 10 else "")
        raise URDFValidationError(
            f"robot has {len(roots)} root links (links with no parent joint): {shown}"
        )
    reached, stack = {roots[0]}, [roots[0]]
    while stack:  # each link is pushed once: terminates on any graph
        for c in children.get(stack.pop(), ()):
            if c not in reached:
                reached.add(c)
                stack.append(c)
    if len(reached) != len(links):
        cyc = [link.name for link in links if link.name not in reached]
        raise URDFValidationError(
            f"links {cyc[:10]} are not reachable from root {roots[0]!r}: the joints form a cycle"
        )
    return roots[0]


def _with_prefixed_leader(j: Joint, joints: list[Joint], builder: _Builder | None) -> Joint:
    names = [k.name for k in joints]
    if j.mimic is None or j.mimic.joint in names:
        return j
    leader = _prefixed_leader(j.name, j.mimic.joint, names)
    if leader is None:
        near = [n for n in names if n.endswith(j.mimic.joint)][:5]
        hint = f"; joints with that ending: {near}" if near else ""
        raise URDFValidationError(
            f"joint {j.name!r}: mimic leader {j.mimic.joint!r} does not exist{hint}; "
            "fix the <mimic joint=...> attribute"
        )
    if builder is not None:
        builder.warn(
            f"joint {j.name!r}: mimic leader {j.mimic.joint!r} does not exist",
            f"assumed {leader!r}, the joint of the same name with the follower's prefix",
        )
    return Joint(
        j.name, j.type, j.parent, j.child, j.origin, j.axis, j.limit,
        Mimic(leader, j.mimic.multiplier, j.mimic.offset),
    )


MISSING_MESHES = ("error", "fallback")


def load_robot(
    source: Any,
    package_dirs: PackageDirs = None,
    strict: bool = False,
    *,
    resolve_meshes: bool = True,
    missing_meshes: str = "error",
) -> RobotModel:
    """Parse a URDF into a frozen :class:`RobotModel`.

    ``source``: a path (``str``/``Path``), XML text (a ``str``/``bytes`` starting
    with ``<``) or a file-like object with ``read()``. ``package_dirs``: a folder,
    a list of folders (each either holding package folders or being the package
    folder itself, recognised by its name or its ``package.xml``), or a dict
    package name -> folder; see :func:`resolve_mesh_uri` for the full order.

    ``resolve_meshes=False`` skips all filesystem checks (``Mesh.path`` is None).

    ``missing_meshes``: ``"error"`` (default) raises :class:`MeshNotFoundError` for a
    collision mesh (or a link's only visual mesh) that cannot be found; ``"fallback"``
    drops that element with a warning naming it, so its link is checked with its other
    collision elements, else its visual geometry, else not at all (each case warned).

    A ``<mimic>`` naming a joint that does not exist is read as the follower's prefixed
    copy of it when exactly one joint is named ``P + leader`` with ``P`` a prefix of the
    follower (``Left_index_q2`` mimicking ``index_q1`` -> ``Left_index_q1``; warned, an
    error when strict); otherwise it is an error.

    Mesh ``scale`` factors may be negative (a mirrored part); zero is an error.

    ``strict``: invalid robots and unresolvable collision meshes are errors in
    every mode. These are :class:`~fieldplan.errors.FieldplanWarning` by
    default and :class:`URDFValidationError` with ``strict=True``: an element
    or attribute URDF does not define inside a ``<link>`` or ``<joint>`` (see
    :mod:`fieldplan.robot.urdf_schema`; the message names it and its line), an
    unknown geometry tag (e.g. ``<capsule>``), a ``<visual>``/``<collision>``
    without usable geometry, a link that has visual but no collision geometry,
    a visual mesh that cannot be found on a link with collision geometry (it
    is kept with ``path=None``), and a ``<robot>`` without a name.

    Raises :class:`URDFParseError` (unreadable, too large, not XML, DTD/entity
    declarations), :class:`URDFValidationError` (invalid robot; the message names
    the element), :class:`UnsupportedJointError` (floating/planar) and
    :class:`MeshNotFoundError`; a missing file raises
    :class:`~fieldplan.errors.MissingFileError`.
    """
    data, path = read_xml_source(source, "URDF")
    root = parse_xml(data, f"URDF {str(path)!r}" if path else "URDF")
    return robot_from_root(root, path, package_dirs, strict,
                           resolve_meshes=resolve_meshes, missing_meshes=missing_meshes)


def robot_from_root(
    root: etree._Element,
    path: Path | None,
    package_dirs: PackageDirs = None,
    strict: bool = False,
    *,
    resolve_meshes: bool = True,
    missing_meshes: str = "error",
) -> RobotModel:
    """:func:`load_robot` of a document already read and parsed: ``root`` its root element,
    ``path`` the file it came from (None for text: relative mesh paths then have no folder)."""
    what = f"URDF {str(path)!r}" if path else "URDF"
    if root.tag != "robot":
        hint = " (an MJCF document: fieldplan.load_robot reads it)" if root.tag == "mujoco" else ""
        raise URDFValidationError(f"{what}: root element is <{root.tag}>, expected <robot>{hint}")
    if missing_meshes not in MISSING_MESHES:
        raise ParameterError(
            f"missing_meshes must be one of {list(MISSING_MESHES)}, got {missing_meshes!r}"
        )
    base_dir = path.parent if path else None
    builder = _Builder(
        strict, resolve_meshes, PackageFinder(package_dirs, base_dir), base_dir, missing_meshes
    )
    name = root.get("name") or ""
    if not name.strip():
        builder.warn(f"{what} <robot> has no 'name' attribute")
        name = path.stem if path else "robot"
    for message in unknown_markup(root, what):
        builder.warn(message, "ignored")
    links = [builder.link(el) for el in children(root, "link")]
    joints = [builder.joint(el) for el in children(root, "joint")]
    root_link = check_tree(links, joints)
    joints = resolve_mimics(joints, builder)
    return RobotModel(
        name=name, links=tuple(links), joints=tuple(joints), root=root_link, source=path
    )
