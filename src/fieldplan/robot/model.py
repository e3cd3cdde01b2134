"""Frozen records of a parsed robot: links, joints, geometry.

A :class:`RobotModel` is immutable; derived views (actuated joint order,
name -> index maps, compiled kinematics) are computed once on first use.

Joint order rule: the *actuated joints* are the joints that are neither
``fixed`` nor ``mimic`` followers, in the order they appear in the URDF
document. Every configuration vector ``q`` is in this order.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from .kinematics import Kinematics

Vec3 = tuple[float, float, float]


def rpy_matrix(rpy: Vec3) -> np.ndarray:
    """Rotation matrix (3, 3) of URDF roll-pitch-yaw angles [rad]: R = Rz(y) Ry(p) Rx(r)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class Origin:
    """A URDF ``<origin>``: translation ``xyz`` [m] and roll-pitch-yaw ``rpy`` [rad]."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """Homogeneous transform (4, 4), float64."""
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(self.rpy)
        T[:3, 3] = self.xyz
        return T


@dataclass(frozen=True)
class Box:
    """Box of full side lengths ``size`` [m], centred on its frame."""

    size: Vec3


@dataclass(frozen=True)
class Cylinder:
    """Cylinder of ``radius`` [m] and ``length`` [m] along its frame's z axis, centred."""

    radius: float
    length: float


@dataclass(frozen=True)
class Sphere:
    """Sphere of ``radius`` [m] centred on its frame."""

    radius: float


@dataclass(frozen=True)
class Mesh:
    """Mesh file geometry.

    ``filename`` is the URI as written in the URDF; ``path`` is the resolved
    absolute file (``None`` only when the robot was loaded without resolving
    meshes); ``scale`` multiplies the file's coordinates per axis.
    """

    filename: str
    scale: Vec3 = (1.0, 1.0, 1.0)
    path: Path | None = None


Geometry = Box | Cylinder | Sphere | Mesh


@dataclass(frozen=True)
class GeometryElement:
    """One ``<visual>`` or ``<collision>`` element: its geometry placed at ``origin`` in the link frame."""

    geometry: Geometry
    origin: Origin = Origin()
    name: str | None = None


@dataclass(frozen=True)
class Link:
    """A rigid body with its visual and collision elements (link frame)."""

    name: str
    visuals: tuple[GeometryElement, ...] = ()
    collisions: tuple[GeometryElement, ...] = ()


class JointType(enum.Enum):
    """Joint types fieldplan models."""

    REVOLUTE = "revolute"
    CONTINUOUS = "continuous"
    PRISMATIC = "prismatic"
    FIXED = "fixed"


@dataclass(frozen=True)
class JointLimit:
    """Position limits ``lower``/``upper`` [rad or m], and effort/velocity as written."""

    lower: float
    upper: float
    effort: float = 0.0
    velocity: float = 0.0


@dataclass(frozen=True)
class Mimic:
    """``q_this = multiplier * q_leader + offset``."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Joint:
    """A joint from ``parent`` to ``child`` link; ``axis`` is a unit vector in the joint frame."""

    name: str
    type: JointType
    parent: str
    child: str
    origin: Origin = Origin()
    axis: Vec3 = (1.0, 0.0, 0.0)
    limit: JointLimit | None = None
    mimic: Mimic | None = None

    @property
    def is_actuated(self) -> bool:
        """True for a moving joint that is not a mimic follower."""
        return self.type is not JointType.FIXED and self.mimic is None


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
        from .kinematics import Kinematics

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
