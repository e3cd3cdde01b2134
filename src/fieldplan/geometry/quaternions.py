"""Quaternion component order: fieldplan's (x, y, z, w), as ROS, beside (w, x, y, z), as MuJoCo and mink.

Every quaternion fieldplan takes or returns is ``(x, y, z, w)``, the scalar last
(``Scene.add(..., quaternion=)``, ``Pose``, MoveIt files). These helpers reorder
quaternions from libraries that put the scalar first; they only reorder (the norm rule
of :mod:`fieldplan.geometry.scene` applies where a quaternion is used). See docs/conventions.md.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError, ShapeError

__all__ = ["QUATERNION_ORDERS", "as_xyzw", "quat_wxyz_to_xyzw", "quat_xyzw_to_wxyz"]

#: The component orders :func:`as_xyzw` (and ``Pose(..., quat_order=)``) accept.
QUATERNION_ORDERS = ("xyzw", "wxyz")


def _quaternions(q, what: str) -> np.ndarray:
    try:
        a = np.asarray(q, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{what} must be numbers of shape (..., 4), got {q!r}") from exc
    if a.ndim == 0 or a.shape[-1] != 4:
        raise ShapeError(f"{what} must have shape (..., 4), got {a.shape}")
    return a


def quat_wxyz_to_xyzw(q) -> np.ndarray:
    """(..., 4) quaternions (w, x, y, z) (MuJoCo, mink) -> (x, y, z, w) (fieldplan, ROS); a new array."""
    a = _quaternions(q, "quaternion (w, x, y, z)")
    return np.concatenate([a[..., 1:], a[..., :1]], axis=-1)


def quat_xyzw_to_wxyz(q) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) (fieldplan, ROS) -> (w, x, y, z) (MuJoCo, mink); a new array."""
    a = _quaternions(q, "quaternion (x, y, z, w)")
    return np.concatenate([a[..., 3:], a[..., :3]], axis=-1)


def as_xyzw(q, order: str) -> np.ndarray:
    """(..., 4) quaternions given in ``order`` (one of :data:`QUATERNION_ORDERS`) as (x, y, z, w)."""
    if order == "xyzw":
        return _quaternions(q, "quaternion (x, y, z, w)").copy()
    if order == "wxyz":
        return quat_wxyz_to_xyzw(q)
    raise ParameterError(f"quaternion order {order!r} is not known; use one of {list(QUATERNION_ORDERS)} "
                         "('xyzw': ROS, fieldplan; 'wxyz': MuJoCo, mink)")
