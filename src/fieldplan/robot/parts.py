"""The frozen parts a robot is made of: frames, geometry, links and joints (see :mod:`.model`).

Plain records, read from a URDF by :mod:`.urdf` (or another backend) and
assembled into a :class:`~fieldplan.robot.model.RobotModel`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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


def origin_from_matrix(T: np.ndarray) -> Origin:
    """URDF origin (xyz [m], rpy [rad]) of a homogeneous transform ``(4, 4)``; inverse of ``Origin.matrix``.

    Yaw first, then pitch and roll from the matrix with the yaw taken out: accurate to round-off
    at and near gimbal lock (pitch = +-pi/2), where the yaw is arbitrary and the roll makes up.
    """
    T = np.asarray(T, dtype=float)
    R = T[:3, :3]
    yaw = math.atan2(R[1, 0], R[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    pitch = math.atan2(-R[2, 0], c * R[0, 0] + s * R[1, 0])
    roll = math.atan2(s * R[0, 2] - c * R[1, 2], c * R[1, 1] - s * R[0, 1])
    return Origin(tuple(float(v) for v in T[:3, 3]), (roll, pitch, yaw))  # type: ignore[arg-type]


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


@dataclass(frozen=True)
class Capsule:
    """Capsule (MJCF): a segment of ``length`` [m] along its frame's z axis, centred, swept by a
    sphere of ``radius`` [m]."""

    radius: float
    length: float


@dataclass(frozen=True)
class Ellipsoid:
    """Ellipsoid (MJCF) of semi-axes ``radii`` [m] along its frame's axes, centred (checked as a
    covering polytope: see :func:`fieldplan.geometry.hulls.ellipsoid_cover`)."""

    radii: Vec3


@dataclass(frozen=True, eq=False)
class PointSet:
    """Geometry given by its points: ``vertices`` (n, 3) [m] in the element frame, read-only (an
    MJCF mesh as MuJoCo compiled it, scale applied); its convex hull is the collision body.
    ``name`` says where the points came from (the MJCF mesh asset)."""

    vertices: np.ndarray
    name: str = ""


Geometry = Box | Cylinder | Sphere | Mesh | Capsule | Ellipsoid | PointSet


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


@dataclass(frozen=True)
class ExcludedPair:
    """Two links a model's own collision filter never checks, and why (see :class:`CollisionFilter`)."""

    a: str
    b: str
    reason: str


@dataclass(frozen=True)
class CollisionFilter:
    """A model's own rule of which link pairs collide (an MJCF's contype/conaffinity, parent and
    exclude rules, see :mod:`fieldplan.robot.mjcf_pairs`): every pair of links with geometry is
    checked except ``excluded``. It replaces fieldplan's adjacency rule for that model."""

    excluded: tuple[ExcludedPair, ...] = ()


@dataclass(frozen=True)
class Keyframe:
    """A named configuration a model defines (an MJCF ``<key>``): ``q`` in actuated-joint order."""

    name: str
    q: tuple[float, ...]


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
