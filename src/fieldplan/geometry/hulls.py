"""One convex body per link, built from its collision geometry.

Each link's body is the convex hull of the union of all its collision
elements (visual elements only when a link has no collision element), every
element placed by its ``<origin>`` with the mesh ``scale`` applied.
Primitives stay exact for the narrow phase; ``link_hull`` gives the fine
``scipy.spatial.ConvexHull`` the seed API exposes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import MeshError, URDFValidationError, warn
from ..robot.model import RobotModel
from ..robot.parts import (
    Box,
    Capsule,
    Cylinder,
    Ellipsoid,
    GeometryElement,
    Link,
    Mesh,
    PointSet,
    Sphere,
)
from .convex import ConvexElement, ElementKind, polytope_points, solid_hull

if TYPE_CHECKING:  # scipy is imported where a hull is made (it costs about 0.3 s)
    from scipy.spatial import ConvexHull

#: Points per circle used to sample round primitives for the fine hull.
CIRCLE_SEGMENTS = 32
#: Offset [m] used to thicken fewer than four points into a valid 3-D hull.
THICKEN = 1e-9
#: Subdivisions of the icosahedron whose grown copy covers an ellipsoid (2,562 vertices).
ELLIPSOID_SUBDIVISIONS = 4


@dataclass(frozen=True)
class LinkGeometry:
    """What geometry a link got.

    ``source``: "collision", "visual" (fallback) or "none".
    ``elements``: the convex elements of its body (empty when "none").
    ``skipped``: human-readable reasons for elements that were not used.
    ``degenerate``: why its fine hull needed help (flat, < 4 points), else None.
    ``n_hull_vertices``: vertices of its fine hull (round shapes sampled), the hull drawn by the
    viewer and returned by ``convex_hulls``. ``checked_as``: what the collision queries test,
    one entry per packed element (:func:`~fieldplan.geometry.convex.describe_packed`), e.g.
    ``("exact cylinder",)`` or ``("hull of 43 vertices",)``; a body of several entries is the
    convex hull of all of them.
    """

    link: str
    source: str
    elements: tuple[ConvexElement, ...]
    kinds: tuple[str, ...]
    skipped: tuple[str, ...] = ()
    degenerate: str | None = None
    n_hull_vertices: int = 0
    checked_as: tuple[str, ...] = ()

    @property
    def has_geometry(self) -> bool:
        return bool(self.elements)

    def points(self) -> np.ndarray:
        """(n, 3) surface points [m] of all its elements in the link frame (see :func:`element_points`)."""
        return np.concatenate([element_points(e) for e in self.elements])


def element_from_geometry(element: GeometryElement, load_meshes: bool = True) -> ConvexElement | None:
    """The convex element of one URDF geometry element (``None`` for a mesh when meshes are off)."""
    from ..robot.meshes import load_mesh_vertices

    g, T = element.geometry, element.origin.matrix()
    if isinstance(g, Box):
        return ConvexElement.box(g.size, T)
    if isinstance(g, Sphere):
        return ConvexElement.sphere(g.radius, T)
    if isinstance(g, Cylinder):
        return ConvexElement.cylinder(g.radius, g.length, T)
    if isinstance(g, Mesh):
        if not load_meshes:
            return None
        return ConvexElement.points(load_mesh_vertices(g), T)
    if isinstance(g, Capsule):
        return ConvexElement.capsule(g.radius, g.length, T)
    if isinstance(g, PointSet):
        return ConvexElement.points(g.vertices, T)
    if isinstance(g, Ellipsoid):
        return ConvexElement.points(ellipsoid_cover(g.radii), T)
    raise URDFValidationError(f"unsupported geometry {type(g).__name__}")


def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """(unit vertices (n, 3), triangles (m, 3)) of a subdivided icosahedron."""
    t = (1 + 5**0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(subdivisions):
        mid: dict[tuple[int, int], int] = {}

        def middle(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in mid:
                p = verts[a] + verts[b]
                verts.append(p / np.linalg.norm(p))
                mid[key] = len(verts) - 1
            return mid[key]

        faces = [tri for a, b, c in faces
                 for ab, bc, ca in [(middle(a, b), middle(b, c), middle(c, a))]
                 for tri in ([a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca])]
    return np.array(verts), np.array(faces)


def ellipsoid_cover(radii) -> np.ndarray:
    """(n, 3) vertices [m] of a polytope that contains the ellipsoid of semi-axes ``radii`` (3,).

    fieldplan's core has no ellipsoid, and the hull of points on an ellipsoid lies inside it (a
    collision could be missed), so an ellipsoid is checked as this cover instead: a subdivided
    icosahedron (:data:`ELLIPSOID_SUBDIVISIONS`) grown until each of its faces is outside the unit
    sphere, then stretched by ``radii`` (a linear map keeps the containment). It reaches at most
    0.12% of the largest semi-axis beyond the ellipsoid (its vertices, by 0.114%): a collision
    is never missed, and a reported distance is at most that much short.
    """
    v, f = _icosphere(ELLIPSOID_SUBDIVISIONS)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    inner = np.min(np.abs(np.einsum("ij,ij->i", n, a)) / np.linalg.norm(n, axis=1))
    return v / inner * np.asarray(radii, dtype=float).reshape(3)


def link_geometry(link: Link, load_meshes: bool = True) -> LinkGeometry:
    """Collect the convex elements of ``link`` (collision first, visual as fallback)."""
    source, chosen = "collision", link.collisions
    if not chosen and link.visuals:
        source, chosen = "visual", link.visuals
        warn(f"link {link.name!r} has no collision geometry; its visual geometry is checked instead")
    elements, kinds, skipped = [], [], []
    for k, el in enumerate(chosen):
        conv = element_from_geometry(el, load_meshes)
        label = type(el.geometry).__name__.lower()
        if conv is None:  # only a mesh, with meshes off
            name = getattr(el.geometry, "filename", "")
            skipped.append(f"{source}[{k}] {label} {name!r}: meshes not loaded")
            continue
        elements.append(conv)
        kinds.append(label)
    if not elements:
        source = "none"
    return LinkGeometry(link.name, source, tuple(elements), tuple(kinds), tuple(skipped))


def robot_geometry(model: RobotModel, load_meshes: bool = True) -> dict[str, LinkGeometry]:
    """Link name -> :class:`LinkGeometry` for every link of ``model`` (document order)."""
    out = {}
    for link in model.links:
        try:
            out[link.name] = link_geometry(link, load_meshes)
        except MeshError as exc:
            raise type(exc)(f"link {link.name!r}: {exc}") from exc
    return out


def element_points(el: ConvexElement) -> np.ndarray:
    """Surface sample (n, 3) [m] of an element in the body frame (exact corners for boxes)."""
    kind, p = el.kind, el.params
    if kind in (ElementKind.POINTS, ElementKind.BOX):
        return polytope_points(el)
    if kind == ElementKind.SPHERE:
        local = _sphere_points(p[0])
    else:  # cylinder or capsule along z
        t = np.linspace(0.0, 2 * np.pi, CIRCLE_SEGMENTS, endpoint=False)
        ring = np.stack([p[0] * np.cos(t), p[0] * np.sin(t), np.zeros_like(t)], axis=1)
        if kind == ElementKind.CYLINDER:
            local = np.concatenate([ring + [0, 0, p[1]], ring - [0, 0, p[1]]])
        else:
            cap = _sphere_points(p[0])
            local = np.concatenate([cap + [0, 0, p[1]], cap - [0, 0, p[1]]])
    T = el.T_body_elem
    return local @ T[:3, :3].T + T[:3, 3]


def _sphere_points(radius: float) -> np.ndarray:
    n = CIRCLE_SEGMENTS * CIRCLE_SEGMENTS // 4
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    pts = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    return radius * np.concatenate([pts, [[0, 0, 1], [0, 0, -1]]])


def _fine(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, str | None]:
    """(points (n, 3), vertex indices (k,), outward triangles (m, 3), why it was degenerate or None)
    of the fine hull of ``points``: the core's hull, or :func:`fine_hull`'s (qhull) for flat or few
    points, whose points may be thickened."""
    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 3), axis=0)
    hull = solid_hull(pts)
    if hull is not None:
        return pts, hull[0], hull[1], None
    qhull, why = fine_hull(pts)
    return qhull.points, qhull.vertices, qhull.simplices, why


def hull_vertices(points: np.ndarray) -> tuple[np.ndarray, str | None]:
    """Vertices (k, 3) of the fine hull of ``points`` (n, 3) and why it was degenerate (or None)."""
    pts, vertices, _, why = _fine(points)
    return pts[vertices], why


def hull_mesh(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (k, 3), outward triangles (m, 3) into them) of the fine hull of ``points`` (n, 3),
    for drawing."""
    pts, _, triangles, _ = _fine(points)
    used = np.unique(triangles)
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return pts[used], remap[triangles]


def fine_hull(points: np.ndarray) -> tuple[ConvexHull, str | None]:
    """A 3-D ``ConvexHull`` of ``points`` (n, 3) and why it was degenerate (or None).

    Flat input is joggled (Qhull ``QJ``); fewer than four distinct points are
    thickened by :data:`THICKEN` so a valid hull always exists.
    """
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 3), axis=0)
    why = None
    if len(pts) < 4:
        why = f"only {len(pts)} distinct point(s): thickened by {THICKEN} m"
        offsets = THICKEN * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
        pts = (pts[:, None, :] + offsets[None]).reshape(-1, 3)
    try:
        return ConvexHull(pts), why
    except QhullError:
        return ConvexHull(pts, qhull_options="QJ"), why or "flat (coplanar) points: joggled"
