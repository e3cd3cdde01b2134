"""Safe SRDF parsing: disabled collision pairs, groups and named group states.

Same untrusted-XML rules as :mod:`fieldplan.robot.urdf` (no DTD/entities, no
network, :data:`~fieldplan.robot.xml.MAX_URDF_BYTES` bound). Joint values are
[rad] or [m] as written.

Matched against a robot, only ``<disable_collisions>`` matters to collision
checking: an entry naming a link the robot lacks is skipped with a
:class:`~fieldplan.errors.FieldplanWarning` (as MoveIt does), or raises with
``strict=True``. Groups, chains, group states, end effectors and virtual
joints that name links or joints the robot lacks never stop a load: each
such element is reported by one warning naming it, its line and the names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from lxml import etree

from ..errors import URDFValidationError, warn
from .model import RobotModel
from .xml import children, locate, parse_floats, parse_xml, read_xml_source

__all__ = ["SRDF", "DisabledPair", "EndEffector", "Group", "GroupState", "load_srdf"]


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
class EndEffector:
    """An ``<end_effector>``: its ``group``, attached to ``parent_link`` (of ``parent_group``)."""

    name: str
    parent_link: str
    group: str = ""
    parent_group: str = ""


@dataclass(frozen=True)
class SRDF:
    """A parsed SRDF.

    ``virtual_joints``: the names declared by ``<virtual_joint>``;
    ``disabled_pairs``: the ``<disable_collisions>`` entries kept (those naming
    links the robot lacks are dropped when loaded against a robot);
    ``mismatches``: one message per element that names a link or joint the
    robot lacks (each was also issued as a warning).
    """

    name: str
    disabled_pairs: tuple[DisabledPair, ...] = ()
    groups: tuple[Group, ...] = ()
    group_states: tuple[GroupState, ...] = ()
    virtual_joints: tuple[str, ...] = ()
    end_effectors: tuple[EndEffector, ...] = ()
    mismatches: tuple[str, ...] = ()
    source: Path | None = field(default=None, compare=False)

    def group_state(self, name: str, group: str | None = None) -> GroupState:
        """The group state called ``name`` (optionally of ``group``); lists the valid ones if absent."""
        for gs in self.group_states:
            if gs.name == name and (group is None or gs.group == group):
                return gs
        valid = sorted({f"{gs.group}/{gs.name}" for gs in self.group_states})
        raise URDFValidationError(f"SRDF has no group state {name!r}; valid (group/name): {valid}")


def _attr(el: etree._Element, name: str, where: str) -> str:
    v = el.get(name)
    if v is None or not v.strip():
        raise URDFValidationError(f"{locate(el, where)}: missing or empty attribute {name!r}")
    return v


def _group(el: etree._Element, what: str) -> Group:
    gname = _attr(el, "name", what)
    where = f"group {gname!r}"
    return Group(
        gname,
        tuple(_attr(c, "name", where) for c in children(el, "joint")),
        tuple(_attr(c, "name", where) for c in children(el, "link")),
        tuple(
            (_attr(c, "base_link", where), _attr(c, "tip_link", where))
            for c in children(el, "chain")
        ),
        tuple(_attr(c, "name", where) for c in children(el, "group")),
    )


def _group_state(el: etree._Element, what: str) -> GroupState:
    sname, sgroup = _attr(el, "name", what), el.get("group") or ""
    where = f"group_state {sname!r}"
    single: dict[str, float] = {}
    multi: dict[str, tuple[float, ...]] = {}
    for c in children(el, "joint"):
        jname = _attr(c, "name", where)
        text = _attr(c, "value", where)
        n = len(text.split())
        values = parse_floats(text, max(n, 1), "value", locate(c, where))
        if n == 1:
            single[jname] = values[0]
        else:
            multi[jname] = values
    return GroupState(sname, sgroup, single, multi)


def load_srdf(source: Any, robot: RobotModel | None = None, *, strict: bool = False) -> SRDF:
    """Parse an SRDF (path, XML string/bytes or file-like).

    With ``robot`` given, every link and joint name is matched against it (see
    the module docstring): a ``<disable_collisions>`` entry naming an unknown
    link is dropped with a :class:`~fieldplan.errors.FieldplanWarning`, or,
    with ``strict=True``, one :class:`URDFValidationError` lists every such
    entry. Other elements naming unknown links or joints only warn. Raises
    :class:`~fieldplan.errors.URDFParseError` for unsafe or malformed XML and
    :class:`~fieldplan.errors.MissingFileError` for a missing file.
    """
    data, path = read_xml_source(source, "SRDF")
    what = f"SRDF {str(path)!r}" if path else "SRDF"
    root = parse_xml(data, what)
    if root.tag != "robot":
        raise URDFValidationError(f"{what}: root element is <{root.tag}>, expected <robot>")
    pair_elements = children(root, "disable_collisions")
    pairs = [
        DisabledPair(_attr(el, "link1", what), _attr(el, "link2", what), el.get("reason") or "")
        for el in pair_elements
    ]
    virtual_elements = children(root, "virtual_joint")
    virtual = tuple(_attr(el, "name", what) for el in virtual_elements)
    group_elements = children(root, "group")
    state_elements = children(root, "group_state")
    effector_elements = children(root, "end_effector")
    effectors = tuple(
        EndEffector(
            _attr(el, "name", what),
            _attr(el, "parent_link", f"end_effector {el.get('name')!r}"),
            el.get("group") or "",
            el.get("parent_group") or "",
        )
        for el in effector_elements
    )
    mismatches: list[str] = []
    if robot is not None:
        matcher = _Matcher(robot, virtual, what)
        kept = matcher.disabled_pairs(pair_elements, pairs, strict)
        matcher.unused_parts(virtual_elements, group_elements, state_elements, effector_elements)
        pairs, mismatches = kept, matcher.messages
    return SRDF(
        root.get("name") or "",
        tuple(pairs),
        tuple(_group(el, what) for el in group_elements),
        tuple(_group_state(el, what) for el in state_elements),
        virtual,
        effectors,
        tuple(mismatches),
        path,
    )


class _Matcher:
    """Matches SRDF elements against a robot's link and joint names, one message per element."""

    def __init__(self, robot: RobotModel, virtual_joints: tuple[str, ...], what: str):
        self.robot = robot
        self.links = set(robot.link_names)
        self.joints = set(robot.joint) | set(virtual_joints)
        self.what = what
        self.messages: list[str] = []

    def _prefix(self, el: etree._Element) -> str:
        return f"{self.what} line {el.sourceline}: {_label(el)}"

    def _report(self, message: str) -> None:
        self.messages.append(message)
        warn(message)

    def disabled_pairs(
        self, elements: list[etree._Element], pairs: list[DisabledPair], strict: bool
    ) -> list[DisabledPair]:
        """The pairs whose two links exist; the others are warned about, or raise when strict."""
        kept, bad = [], []
        for el, pair in zip(elements, pairs):
            unknown = [n for n in (pair.link1, pair.link2) if n not in self.links]
            if not unknown:
                kept.append(pair)
                continue
            bad.append(
                f"{self._prefix(el)} names link(s) {unknown} that robot {self.robot.name!r} lacks"
            )
        if bad and strict:
            raise URDFValidationError(
                f"{len(bad)} <disable_collisions> entries do not match the robot (strict mode): "
                + "; ".join(bad)
            )
        for message in bad:
            self._report(message + "; entry skipped")
        return kept

    def _names(self, el: etree._Element, links: list[str], joints: list[str]) -> None:
        bad_links = sorted({n for n in links if n not in self.links})
        bad_joints = sorted({n for n in joints if n not in self.joints})
        if not bad_links and not bad_joints:
            return
        parts = ([f"link(s) {bad_links}"] if bad_links else []) + (
            [f"joint(s) {bad_joints}"] if bad_joints else []
        )
        self._report(
            f"{self._prefix(el)} names {' and '.join(parts)} that robot {self.robot.name!r} "
            "lacks (not used by collision checking; ignored)"
        )

    def unused_parts(self, virtual, groups, states, effectors) -> None:
        """Warn about virtual joints, groups, group states and end effectors naming unknown names."""
        for el in virtual:
            self._names(el, [el.get("child_link") or ""], [])
        for el in groups:
            links = [c.get("name") or "" for c in children(el, "link")]
            links += [c.get(k) or "" for c in children(el, "chain") for k in ("base_link", "tip_link")]
            self._names(el, links, [c.get("name") or "" for c in children(el, "joint")])
        for el in states:
            self._names(el, [], [c.get("name") or "" for c in children(el, "joint")])
        for el in effectors:
            self._names(el, [el.get("parent_link") or ""], [])


def _label(el: etree._Element) -> str:
    """``<tag name='...'>`` (or the pair of a ``<disable_collisions>``) for messages."""
    if el.tag == "disable_collisions":
        return f"<disable_collisions link1={el.get('link1')!r} link2={el.get('link2')!r}>"
    name = el.get("name")
    return f"<{el.tag} name={name!r}>" if name is not None else f"<{el.tag}>"
