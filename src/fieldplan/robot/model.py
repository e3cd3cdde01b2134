"""The frozen model of a parsed robot: its links and joints (see :mod:`.parts`) as one tree.

A :class:`RobotModel` is immutable; derived views (actuated joint order,
name -> index maps, compiled kinematics) are computed once on first use.

Joint order rule: the *actuated joints* are the joints that are neither
``fixed`` nor ``mimic`` followers, in the order they appear in the URDF
document. Every configuration vector ``q`` is in this order. The *moving joints*
add the mimic followers (every joint that is not ``fixed``, in document order):
the vector of tools that keep mimic joints as coordinates of their own (pinocchio,
pybullet). :meth:`RobotModel.expand_mimic` and :meth:`RobotModel.fold_mimic`
convert between the two (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import ConfigurationError, ShapeError
from .kinematics import Kinematics
from .parts import (  # re-exported: the parts were defined here before they had a module
    Box,
    CollisionFilter,
    Cylinder,
    Geometry,
    GeometryElement,
    Joint,
    JointLimit,
    JointType,
    Keyframe,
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
    #: The model's own rule of which link pairs collide (an MJCF's), or None: fieldplan's rule.
    collision_filter: CollisionFilter | None = field(default=None, compare=False)
    #: Configurations the model names (an MJCF's ``<key>`` elements), in document order.
    keyframes: tuple[Keyframe, ...] = field(default=(), compare=False)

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

    @cached_property
    def moving_joint_names(self) -> tuple[str, ...]:
        """Every joint that is not ``fixed``, mimic followers included, in document order:
        the order of :meth:`expand_mimic`'s vectors."""
        return tuple(j.name for j in self.joints if j.type is not JointType.FIXED)

    @cached_property
    def _mimic_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per moving joint: its actuated leader's index (itself when actuated), multiplier and
        offset; and the moving-vector index of every actuated joint."""
        q_index = {name: i for i, name in enumerate(self.actuated_joint_names)}
        moving = [self.joint[name] for name in self.moving_joint_names]
        leader = np.array([q_index[j.name if j.mimic is None else j.mimic.joint] for j in moving], dtype=np.intp)
        scale = np.array([1.0 if j.mimic is None else j.mimic.multiplier for j in moving])
        offset = np.array([0.0 if j.mimic is None else j.mimic.offset for j in moving])
        actuated = np.array([i for i, j in enumerate(moving) if j.mimic is None], dtype=np.intp)
        return leader, scale, offset, actuated

    def expand_mimic(self, q) -> np.ndarray:
        """(..., n_dof) actuated ``q`` -> (..., len(moving_joint_names)) values of every moving
        joint, each mimic follower at ``multiplier * q[leader] + offset`` [rad | m] (a new array)."""
        a = np.asarray(q, dtype=float)
        if a.ndim == 0 or a.shape[-1] != self.n_dof:
            raise ShapeError(f"expand_mimic: q must have shape (..., {self.n_dof}) for joints "
                             f"{list(self.actuated_joint_names)}, got {a.shape}")
        leader, scale, offset, _ = self._mimic_map
        return a[..., leader] * scale + offset

    def fold_mimic(self, q_full, *, tol: float = 1e-9) -> np.ndarray:
        """(..., len(moving_joint_names)) values of every moving joint -> (..., n_dof) actuated ``q``.

        Each mimic follower must sit at ``multiplier * leader + offset`` within ``tol`` [rad | m];
        otherwise :class:`ConfigurationError` names the follower, its leader and both values
        (nothing is dropped silently)."""
        a = np.asarray(q_full, dtype=float)
        names = self.moving_joint_names
        if a.ndim == 0 or a.shape[-1] != len(names):
            raise ShapeError(f"fold_mimic: q_full must have shape (..., {len(names)}) for the moving joints "
                             f"{list(names)}, got {a.shape}")
        flat = a.reshape(-1, len(names))
        bad = ~np.isfinite(flat)
        if bad.any():
            row, k = np.argwhere(bad)[0]
            raise ConfigurationError(f"fold_mimic: joint {names[k]!r} has the value {flat[row, k]} (row {row}); "
                                     "joint values must be finite")
        leader, scale, offset, actuated = self._mimic_map
        q = a[..., actuated]
        error = np.abs(a - (q[..., leader] * scale + offset)).reshape(-1, len(names))
        if error.max(initial=0.0) > tol:
            row, k = np.unravel_index(int(np.argmax(error)), error.shape)
            mimic = {j.name: j.mimic for j in self.joints if j.mimic is not None}[names[k]]
            where = f" (row {row})" if error.shape[0] > 1 else ""
            raise ConfigurationError(
                f"fold_mimic{where}: joint {names[k]!r} = {flat[row, k]:.9g} does not follow its leader "
                f"{mimic.joint!r}: expected {mimic.multiplier:g} * {flat[row, actuated[leader[k]]]:.9g} + "
                f"{mimic.offset:g}; set it so, or pass the actuated values alone "
                f"({list(self.actuated_joint_names)})"
            )
        return q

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

    @cached_property
    def named_configurations(self) -> dict[str, np.ndarray]:
        """Keyframe name -> its read-only configuration (n_dof,) in actuated-joint order."""
        out = {}
        for key in self.keyframes:
            q = np.array(key.q, dtype=float)
            q.setflags(write=False)
            out[key.name] = q
        return out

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
