"""Non-convex links: a link's collision meshes as triangles, and how much its hull overstates them.

A link is checked as the convex hull of its collision elements. For a gripper or a hand exported
as one mesh that hull fills the gap between the fingers. :func:`link_triangles` gives the link's
triangles (link frame) so that the checker can test them exactly against convex bodies (see
``CollisionChecker(..., link_triangles=...)``); :func:`hull_overstatement` measures the hull's
volume against the meshes' own, for the warning that names links checked far too coarsely.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..robot.parts import Box, Link, Mesh

__all__ = ["HULL_OVERSTATEMENT_WARNING", "hull_overstatement", "link_triangles"]

#: A link whose hull holds more than this many times its closed meshes' volume is named in a warning.
HULL_OVERSTATEMENT_WARNING = 3.0

_BOX_FACES = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                       [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])


def _box_triangles(size) -> tuple[np.ndarray, np.ndarray]:
    """The 8 corners and 12 outward triangles of a box of full sizes ``size`` (3,), centred."""
    h = 0.5 * np.asarray(size, dtype=float)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    return corners, _BOX_FACES.copy()


def _pieces(link: Link) -> list[tuple[np.ndarray, np.ndarray]] | str:
    """(vertices, faces) of each collision element in the link frame, or why there are none."""
    from ..robot.meshes import load_mesh

    if not link.collisions:
        return "it has no collision geometry"
    out = []
    for k, el in enumerate(link.collisions):
        g = el.geometry
        if isinstance(g, Mesh):
            v, f = load_mesh(g)
        elif isinstance(g, Box):
            v, f = _box_triangles(g.size)
        else:
            return f"collision[{k}] is a {type(g).__name__.lower()} (only meshes and boxes have triangles)"
        T = el.origin.matrix()
        out.append((np.asarray(v, dtype=float) @ T[:3, :3].T + T[:3, 3], np.asarray(f, dtype=np.int64)))
    return out


def link_triangles(link: Link) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) [m] and faces (m, 3) of all of ``link``'s collision meshes and boxes, link
    frame. Raises :class:`~fieldplan.errors.ParameterError` naming the link when it has other
    geometry (a sphere, a cylinder, ...) or none."""
    pieces = _pieces(link)
    if isinstance(pieces, str):
        raise ParameterError(f"link {link.name!r} cannot be checked as triangles: {pieces}")
    offsets = np.cumsum([0] + [len(v) for v, _ in pieces[:-1]])
    vertices = np.concatenate([v for v, _ in pieces])
    faces = np.concatenate([f + o for (_, f), o in zip(pieces, offsets)])
    return vertices, faces


def _volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume [m^3] enclosed by a closed, consistently oriented mesh (divergence theorem)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def hull_overstatement(link: Link) -> float | None:
    """The volume of the hull of ``link``'s collision meshes and boxes over their own volume (1: convex),
    or None when that is not defined: other geometry, or a piece that is not closed."""
    from scipy.spatial import ConvexHull, QhullError

    from .triangle_mesh import is_closed

    pieces = _pieces(link)
    if isinstance(pieces, str) or not all(is_closed(f) for _, f in pieces):
        return None
    own = sum(abs(_volume(v, f)) for v, f in pieces)
    if not own > 0.0:
        return None
    try:
        hull = ConvexHull(np.concatenate([v for v, _ in pieces])).volume
    except QhullError:  # flat: no volume to overstate
        return None
    return float(hull / own)
