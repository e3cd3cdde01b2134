"""Planning groups: which actuated joints a plan may move.

A group is an SRDF planning group (by name) or a sequence of joint names. As
in MoveIt, an SRDF group's joints are its listed joints, the parent joint of
each listed link, the joints along each ``(base_link, tip_link)`` chain and
those of its subgroups. Fixed joints carry no motion; a mimic joint moves with
its leader, which is then part of the group.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ConfigurationError, ParameterError

__all__ = ["group_joint_names", "movable_joints"]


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
