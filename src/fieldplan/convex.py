"""Convex bodies as the compiled narrow phase sees them.

A *body* is the convex hull of the union of one or more
:class:`ConvexElement` s, each placed in the body frame by ``T_body_elem``.
Primitives keep their exact support functions (a cylinder is a cylinder);
point sets are reduced to their hull vertices.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class ElementKind(enum.IntEnum):
    """Element types understood by :mod:`fieldplan.kernels`."""

    POINTS = 0  # convex hull of ``vertices``
    SPHERE = 1  # params = (radius, 0, 0)
    BOX = 2  # params = half extents (hx, hy, hz)
    CYLINDER = 3  # params = (radius, half_length, 0), axis z
    CAPSULE = 4  # params = (radius, half_length, 0), segment along z


@dataclass(frozen=True, eq=False)
class ConvexElement:
    """One convex piece of a body.

    ``T_body_elem``: (4, 4) pose of the element in the body frame.
    ``params``: (3,) primitive sizes [m] as listed in :class:`ElementKind`.
    ``vertices``: (n, 3) points [m] in the element frame (``POINTS`` only).
    """

    kind: ElementKind
    T_body_elem: np.ndarray
    params: np.ndarray
    vertices: np.ndarray | None = None

    @staticmethod
    def points(vertices, T_body_elem=None) -> "ConvexElement":
        v = np.ascontiguousarray(vertices, dtype=float).reshape(-1, 3)
        return ConvexElement(ElementKind.POINTS, _pose(T_body_elem), np.zeros(3), v)

    @staticmethod
    def sphere(radius: float, T_body_elem=None) -> "ConvexElement":
        return ConvexElement(ElementKind.SPHERE, _pose(T_body_elem), np.array([radius, 0.0, 0.0]))

    @staticmethod
    def box(size, T_body_elem=None) -> "ConvexElement":
        """``size``: full side lengths (3,) [m]."""
        half = 0.5 * np.asarray(size, dtype=float).reshape(3)
        return ConvexElement(ElementKind.BOX, _pose(T_body_elem), half)

    @staticmethod
    def cylinder(radius: float, length: float, T_body_elem=None) -> "ConvexElement":
        """Cylinder along z, ``length`` full height [m]."""
        p = np.array([radius, 0.5 * length, 0.0])
        return ConvexElement(ElementKind.CYLINDER, _pose(T_body_elem), p)

    @staticmethod
    def capsule(radius: float, length: float, T_body_elem=None) -> "ConvexElement":
        """Capsule along z: segment of ``length`` [m] swept by a sphere of ``radius``."""
        p = np.array([radius, 0.5 * length, 0.0])
        return ConvexElement(ElementKind.CAPSULE, _pose(T_body_elem), p)


def _pose(T) -> np.ndarray:
    return np.eye(4) if T is None else np.ascontiguousarray(T, dtype=float).reshape(4, 4)
