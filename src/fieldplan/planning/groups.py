"""Planning groups: which actuated joints a plan may move.

A group is an SRDF planning group (by name) or a sequence of joint names. As
in MoveIt, an SRDF group's joints are its listed joints, the parent joint of
each listed link, the joints along each ``(base_link, tip_link)`` chain and
those of its subgroups. Fixed joints carry no motion; a mimic joint moves with
its leader, which is then part of the group.

A group name the SRDF lacks (a MoveIt request's ``panda_arm`` against an SRDF
whose group is ``arm``) is resolved by :func:`resolve_group`: to the one SRDF
group that moves the same joints as the problem, with a warning, else an
error naming a group that would work.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from ..errors import ConfigurationError, ParameterError, warn

__all__ = ["group_joint_names", "movable_joints", "resolve_group"]


def _python_hint(group: str) -> str:
    return f"group={group!r}"


def resolve_group(checker, name: str, joints: Iterable[str], *,
                  hint: Callable[[str], str] = _python_hint, same_joints: bool = True) -> str:
    """The SRDF planning group of ``checker`` that ``name`` stands for.

    ``joints``: the joints the problem moves (a request's goal joints, or those in which start
    and goal differ). ``name`` itself when the SRDF has that group; else (with ``same_joints``)
    the one SRDF group whose actuated joints are exactly those (mimic joints count as their
    leaders), with a :class:`~fieldplan.errors.FieldplanWarning`; else :class:`ParameterError`
    listing the groups and, through ``hint`` (``group='arm'``; the command line says
    ``--group arm``), the smallest group that moves every one of ``joints``.
    """
    srdf = checker.srdf
    if srdf is None:
        raise ParameterError(f"group {name!r} needs the checker's SRDF (CollisionChecker(..., srdf=...))")
    names = [g.name for g in srdf.groups]
    if name in names:
        return name
    actuated = checker.robot.actuated_joint_names
    wanted = set(_moved_names(checker, list(joints))) if joints else set()
    moves = {}
    for g in names:
        try:
            moves[g] = set(_moved_names(checker, g))
        except (ParameterError, ConfigurationError):  # a group that moves nothing, or is broken
            continue
    same = [g for g in moves if moves[g] == wanted]
    order = ", ".join(n for n in actuated if n in wanted)
    if len(same) == 1 and same_joints:
        warn(f"planning group {name!r} is not in the SRDF; planning with its group {same[0]!r}, "
             f"the one that moves the same joints ({order})")
        return same[0]
    listing = "; ".join(f"{g}: {', '.join(n for n in actuated if n in moves[g])}" for g in moves)
    message = f"unknown planning group {name!r}; SRDF groups: {listing or ', '.join(names)}"
    if len(same) > 1:
        message += f". Groups {same} all move the joints of the problem ({order}): name one, e.g. {hint(same[0])}"
    else:
        covering = sorted((g for g in moves if moves[g] >= wanted and wanted), key=lambda g: (len(moves[g]), g))
        if covering:
            message += f". {hint(covering[0])} would work (it moves {order}, the joints of the problem)"
        else:
            message += f". Name one of them ({hint('NAME')}) or the joints to move"
    raise ParameterError(message)


def _moved_names(checker, group: str | Sequence[str]) -> list[str]:
    mask = movable_joints(checker, group)
    return [n for n, m in zip(checker.robot.actuated_joint_names, mask) if m]


def group_joint_names(checker, group: str) -> tuple[str, ...]:
    """Joint names of the SRDF planning group ``group`` of ``checker`` (document order of the URDF)."""
    srdf = checker.srdf
    if srdf is None:
        raise ParameterError(f"group {group!r} needs the checker's SRDF (CollisionChecker(..., srdf=...))")
    groups = {g.name: g for g in srdf.groups}
    robot = checker.robot
    parent_joint = robot.parent_joint
    names: set[str] = set()
    seen: set[str] = set()

    def add(name: str) -> None:
        if name not in groups:
            raise ParameterError(f"unknown planning group {name!r}; SRDF groups: {sorted(groups)}")
        if name in seen:
            return
        seen.add(name)
        g = groups[name]
        names.update(g.joints)
        names.update(parent_joint[link].name for link in g.links if link in parent_joint)
        for base, tip in g.chains:
            link = tip
            while link != base and link in parent_joint:
                names.add(parent_joint[link].name)
                link = parent_joint[link].parent
        for sub in g.subgroups:
            add(sub)

    add(group)
    return tuple(j.name for j in robot.joints if j.name in names)


def movable_joints(checker, group: str | Sequence[str] | None) -> np.ndarray:
    """(n_dof,) bool: the actuated joints that ``group`` moves (None: all of them)."""
    robot = checker.robot
    n = robot.n_dof
    if group is None:
        return np.ones(n, dtype=bool)
    names = group_joint_names(checker, group) if isinstance(group, str) else tuple(group)
    index = {name: i for i, name in enumerate(robot.actuated_joint_names)}
    unknown = [name for name in names if name not in robot.joint]
    if unknown:
        raise ConfigurationError(f"group joints {unknown} are not joints of the robot; actuated joints: {list(index)}")
    out = np.zeros(n, dtype=bool)
    for name in names:
        joint = robot.joint[name]
        while joint.mimic is not None:  # a mimic joint moves with its leader
            joint = robot.joint[joint.mimic.joint]
        if joint.name in index:
            out[index[joint.name]] = True
    if not out.any():
        raise ParameterError(f"group {group!r} moves no actuated joint")
    return out
