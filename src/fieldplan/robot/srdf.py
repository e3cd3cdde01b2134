"""Safe SRDF parsing: disabled collision pairs, groups and named group states.

Same untrusted-XML rules as :mod:`fieldplan.robot.urdf` (no DTD/entities, no
network, :data:`~fieldplan.robot.urdf.MAX_URDF_BYTES` bound). Joint values are
[rad] or [m] as written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import URDFValidationError
from .model import RobotModel
from .urdf import _children, _where, parse_floats, parse_xml, read_xml_source

__all__ = ["SRDF", "DisabledPair", "Group", "GroupState", "load_srdf"]


class DisabledPair(NamedTuple):
    """A ``<disable_collisions link1= link2= reason=>`` entry (unpacks as ``(link1, link2, reason)``)."""

    link1: str
    link2: str
    reason: str = ""


@dataclass(frozen=True)
class Group:
    """A planning group: its joints, links, ``(base_link, tip_link)`` chains and subgroups."""

    name: str
    joints: tuple[str, ...] = ()
    links: tuple[str, ...] = ()
    chains: tuple[tuple[str, str], ...] = ()
    subgroups: tuple[str, ...] = ()


@dataclass(frozen=True)
class GroupState:
    """A named configuration of ``group`` (``""`` when the SRDF names none).

    Group references are not checked: many real SRDFs name groups they never define.

    ``joint_values``: joint name -> value for single-valued joints [rad or m];
    ``multi_dof_values``: joint name -> tuple for multi-valued (virtual) joints.
    """

    name: str
    group: str
    joint_values: dict[str, float] = field(default_factory=dict, hash=False)
    multi_dof_values: dict[str, tuple[float, ...]] = field(default_factory=dict, hash=False)


@dataclass(frozen=True)
class SRDF:
    """A parsed SRDF. ``virtual_joints`` are the names declared by ``<virtual_joint>``."""

    name: str
    disabled_pairs: tuple[DisabledPair, ...] = ()
    groups: tuple[Group, ...] = ()
    group_states: tuple[GroupState, ...] = ()
    virtual_joints: tuple[str, ...] = ()
    source: Path | None = field(default=None, compare=False)

    def group_state(self, name: str, group: str | None = None) -> GroupState:
        """The group state called ``name`` (optionally of ``group``); lists the valid ones if absent."""
        for gs in self.group_states:
            if gs.name == name and (group is None or gs.group == group):
                return gs
        valid = sorted({f"{gs.group}/{gs.name}" for gs in self.group_states})
        raise URDFValidationError(f"SRDF has no group state {name!r}; valid (group/name): {valid}")


def _attr(el, name: str, where: str) -> str:
    v = el.get(name)
    if v is None or not v.strip():
        raise URDFValidationError(f"{_where(el, where)}: missing or empty attribute {name!r}")
    return v


def load_srdf(source: Any, robot: RobotModel | None = None) -> SRDF:
    """Parse an SRDF (path, XML string/bytes or file-like).

    With ``robot`` given, every link and joint name is checked against it and
    one :class:`URDFValidationError` lists all unknown names. Raises
    :class:`~fieldplan.errors.URDFParseError` for unsafe or malformed XML.
    """
    data, path = read_xml_source(source, "SRDF")
    what = f"SRDF {str(path)!r}" if path else "SRDF"
    root = parse_xml(data, what)
    if root.tag != "robot":
        raise URDFValidationError(f"{what}: root element is <{root.tag}>, expected <robot>")
    pairs = tuple(
        DisabledPair(_attr(el, "link1", what), _attr(el, "link2", what), el.get("reason") or "")
        for el in _children(root, "disable_collisions")
    )
    virtual = tuple(_attr(el, "name", what) for el in _children(root, "virtual_joint"))
    groups = []
    for el in _children(root, "group"):
        gname = _attr(el, "name", what)
        groups.append(
            Group(
                gname,
                tuple(_attr(c, "name", f"group {gname!r}") for c in _children(el, "joint")),
                tuple(_attr(c, "name", f"group {gname!r}") for c in _children(el, "link")),
                tuple(
                    (
                        _attr(c, "base_link", f"group {gname!r}"),
                        _attr(c, "tip_link", f"group {gname!r}"),
                    )
                    for c in _children(el, "chain")
                ),
                tuple(_attr(c, "name", f"group {gname!r}") for c in _children(el, "group")),
            )
        )
    states = []
    for el in _children(root, "group_state"):
        sname, sgroup = _attr(el, "name", what), el.get("group") or ""
        where = f"group_state {sname!r}"
        single: dict[str, float] = {}
        multi: dict[str, tuple[float, ...]] = {}
        for c in _children(el, "joint"):
            jname = _attr(c, "name", where)
            text = _attr(c, "value", where)
            n = len(text.split())
            values = parse_floats(text, max(n, 1), "value", _where(c, where))
            if n == 1:
                single[jname] = values[0]
            else:
                multi[jname] = values
        states.append(GroupState(sname, sgroup, single, multi))
    srdf = SRDF(root.get("name") or "", pairs, tuple(groups), tuple(states), virtual, path)
    if robot is not None:
        _check_names(srdf, robot, what)
    return srdf


def _check_names(srdf: SRDF, robot: RobotModel, what: str) -> None:
    links, joints = set(robot.link_names), set(robot.joint) | set(srdf.virtual_joints)
    bad_links = sorted(
        {n for p in srdf.disabled_pairs for n in (p.link1, p.link2) if n not in links}
        | {
            n
            for g in srdf.groups
            for n in (*g.links, *(x for c in g.chains for x in c))
            if n not in links
        }
    )
    bad_joints = sorted(
        {
            n
            for gs in srdf.group_states
            for n in (*gs.joint_values, *gs.multi_dof_values)
            if n not in joints
        }
        | {n for g in srdf.groups for n in g.joints if n not in joints}
    )
    problems = []
    if bad_links:
        problems.append(f"unknown links {bad_links}")
    if bad_joints:
        problems.append(f"unknown joints {bad_joints}")
    if problems:
        raise URDFValidationError(
            f"{what} does not match robot {robot.name!r}: " + "; ".join(problems)
        )
