"""The frozen model of a parsed robot: its links and joints (see :mod:`.parts`) as one tree.

A :class:`RobotModel` is immutable; derived views (actuated joint order,
name -> index maps, compiled kinematics) are computed once on first use.

Joint order rule: the *actuated joints* are the joints that are neither
``fixed`` nor ``mimic`` followers, in the order they appear in the URDF
document. Every configuration vector ``q`` is in this order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .kinematics import Kinematics
from .parts import (  # re-exported: the parts were defined here before they had a module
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
    Vec3,
    rpy_matrix,
)

__all__ = [
    "Box",
    "Cylinder",
    "Geometry",
    "GeometryElement",
    "Joint",
    "JointLimit",
    "JointType",
    "Link",
    "Mesh",
    "Mimic",
    "Origin",
    "RobotModel",
    "Sphere",
    "Vec3",
    "rpy_matrix",
]


@dataclass(frozen=True)
class RobotModel:
    """An immutable kinematic tree.

    ``links`` and ``joints`` keep document order; ``root`` is the one link
    that is no joint's child. ``source`` is the URDF file when loaded from one.
    """

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    root: str
    source: Path | None = field(default=None, compare=False)

    @cached_property
    def link_names(self) -> tuple[str, ...]:
        """Link names in document order (the link axis of :meth:`fk`)."""
        return tuple(link.name for link in self.links)

    @cached_property
    def link_index(self) -> dict[str, int]:
        """Link name -> index into :attr:`link_names`."""
        return {name: i for i, name in enumerate(self.link_names)}

    @cached_property
    def link(self) -> dict[str, Link]:
        """Link name -> :class:`Link`."""
        return {link.name: link for link in self.links}

    @cached_property
    def joint(self) -> dict[str, Joint]:
        """Joint name -> :class:`Joint`."""
        return {j.name: j for j in self.joints}

    @cached_property
    def actuated_joints(self) -> tuple[Joint, ...]:
        """Moving, non-mimic joints in document order: the order of every ``q``."""
        return tuple(j for j in self.joints if j.is_actuated)

    @cached_property
    def actuated_joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.actuated_joints)

    @property
    def n_dof(self) -> int:
        """Number of actuated joints."""
        return len(self.actuated_joints)

    @cached_property
    def lower_limits(self) -> np.ndarray:
        """(n_dof,) lower position limits; ``-inf`` for continuous/unlimited joints."""
        return np.array([_limit(j)[0] for j in self.actuated_joints], dtype=float)

    @cached_property
    def upper_limits(self) -> np.ndarray:
        """(n_dof,) upper position limits; ``+inf`` for continuous/unlimited joints."""
        return np.array([_limit(j)[1] for j in self.actuated_joints], dtype=float)

    @cached_property
    def parent_joint(self) -> dict[str, Joint]:
        """Child link name -> the joint that moves it (the root has none)."""
        return {j.child: j for j in self.joints}

    @cached_property
    def kinematics(self) -> Kinematics:
        """Compiled batched kinematics of this model (built once)."""
        return Kinematics(self)

    def fk(self, q) -> np.ndarray:
        """World transforms of every link, shape ``(..., n_links, 4, 4)``.

        ``q``: ``(n_dof,)`` or ``(..., n_dof)`` [rad or m] in actuated-joint
        order, or a dict joint name -> value. See :class:`Kinematics`.
        """
        return self.kinematics.fk(q)


def _limit(joint: Joint) -> tuple[float, float]:
    if joint.type is JointType.CONTINUOUS or joint.limit is None:
        return (-np.inf, np.inf)
    return (joint.limit.lower, joint.limit.upper)
