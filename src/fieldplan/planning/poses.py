"""Goal poses of a link, and configurations that reach them.

A :class:`Pose` is a goal for :func:`fieldplan.plan` (solved into a
configuration first, by :func:`solve_pose`) and for the
:class:`~fieldplan.ReactiveController` (steered toward directly).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import InitVar, dataclass

import numpy as np

from .. import _core
from .._arrays import readonly
from .._checks import finite_real
from ..errors import ParameterError, SceneError, ShapeError
from ..geometry.quaternions import as_xyzw
from ..geometry.scene import pose_from_position_quaternion

__all__ = ["Pose", "pose_link_index", "solve_pose"]


@dataclass(frozen=True, eq=False)
class Pose:
    """A goal pose of ``link``'s frame: ``position`` (3,) [m] and ``quaternion`` (x, y, z, w) in the world.

    ``quaternion=None`` asks for the position only. The goal is reached when the
    frame origin is within ``position_tolerance`` [m] and its orientation within
    ``orientation_tolerance`` [rad] (angle of the rotation between them).
    ``quat_order="wxyz"`` reads ``quaternion`` as (w, x, y, z), MuJoCo's and mink's order; the
    record holds it as (x, y, z, w) either way (docs/conventions.md).
    """

    link: str
    position: Sequence[float]
    quaternion: Sequence[float] | None = (0.0, 0.0, 0.0, 1.0)
    position_tolerance: float = 1e-3
    orientation_tolerance: float = 1e-2
    quat_order: InitVar[str] = "xyzw"

    def __post_init__(self, quat_order: str):
        if not isinstance(self.link, str) or not self.link:
            raise ParameterError(f"Pose link must be a link name, got {self.link!r}")
        for name in ("position_tolerance", "orientation_tolerance"):
            object.__setattr__(self, name, finite_real(getattr(self, name), f"Pose {name}", positive=True))
        quaternion = (0.0, 0.0, 0.0, 1.0) if self.quaternion is None else self.quaternion
        try:
            quaternion = tuple(as_xyzw(quaternion, quat_order).tolist())
            T = pose_from_position_quaternion(self.position, quaternion)
        except (SceneError, ShapeError) as exc:  # they name the bad value
            raise ParameterError(f"Pose of link {self.link!r}: {exc}") from exc
        if self.quaternion is not None:
            object.__setattr__(self, "quaternion", quaternion)
        object.__setattr__(self, "_matrix", readonly(T))

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) world pose of the goal frame (read-only)."""
        return self._matrix  # type: ignore[attr-defined]


def pose_link_index(checker, pose: Pose) -> int:
    """The kinematic index of the pose's link; ParameterError naming the links if unknown."""
    if pose.link not in checker.robot.link_index:
        raise ParameterError(f"Pose link {pose.link!r} is not a link of the robot; links: {list(checker.robot.link_names)}")
    return int(checker.kinematics.link_indices(pose.link)[0])


def solve_pose(checker, pose: Pose, q0, *, attempts: int = 8, seed: int = 0):
    """A collision-free configuration placing ``pose.link`` at ``pose`` (within its tolerances), or None.

    Damped least squares from ``q0``, then from random configurations within
    the limits (``attempts`` in all, seeded); each solution is checked with the
    checker.
    """
    link = pose_link_index(checker, pose)
    robot = checker.robot
    lower, upper = robot.lower_limits, robot.upper_limits
    lo = np.where(np.isfinite(lower), lower, -np.pi)
    hi = np.where(np.isfinite(upper), upper, np.pi)
    rng = np.random.default_rng(seed)
    start = checker.configuration(q0, "start")
    for k in range(attempts):
        q = start if k == 0 else rng.uniform(lo, hi)
        q, reached = _core.solve_pose(checker.native_world(), link, np.ascontiguousarray(pose.matrix),
                                      pose.quaternion is not None, pose.position_tolerance,
                                      pose.orientation_tolerance, np.ascontiguousarray(q, dtype=float),
                                      np.asarray(lower, dtype=float), np.asarray(upper, dtype=float))
        if reached and not checker.check_collision(q):
            return np.array(q)
    return None
