"""Convex bodies as the native core sees them.

A *body* is the convex hull of the union of one or more
:class:`ConvexElement` s, each placed in the body frame by ``T_body_elem``.
Primitives keep their exact support functions (a cylinder is a cylinder);
point sets are reduced here to their hull vertices and edge graph (qhull),
and several polytopes of one body (hulls, boxes) to one hull.
:func:`pack_bodies` hands them to :class:`fieldplan._core.BodySet`, which
gives each large hull a support table (a cube map of ``CUBE_GRID`` x
``CUBE_GRID`` cells per face that answers most support queries with one
lookup; see ``cpp/geometry/support_table.hpp``), a bounding sphere and a box.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Sequence

import numpy as np

from .. import _core
from .._arrays import readonly
from ..errors import ShapeError


class ElementKind(enum.IntEnum):
    """Element types (the codes of the native core)."""

    POINTS = _core.ElementKind.POINTS.value  # convex hull of ``vertices``
    SPHERE = _core.ElementKind.SPHERE.value  # params = (radius, 0, 0)
    BOX = _core.ElementKind.BOX.value  # params = half extents (hx, hy, hz)
    CYLINDER = _core.ElementKind.CYLINDER.value  # params = (radius, half_length, 0), axis z
    CAPSULE = _core.ElementKind.CAPSULE.value  # params = (radius, half_length, 0), segment along z


#: (8, 3) corner signs of a box: its corners are ``BOX_CORNERS * half_extents``.
BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)


@dataclasses.dataclass(frozen=True, eq=False)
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
    def points(vertices, T_body_elem=None) -> ConvexElement:
        v = np.ascontiguousarray(vertices, dtype=float).reshape(-1, 3)
        return ConvexElement(ElementKind.POINTS, _pose(T_body_elem), np.zeros(3), v)

    @staticmethod
    def sphere(radius: float, T_body_elem=None) -> ConvexElement:
        return ConvexElement(ElementKind.SPHERE, _pose(T_body_elem), np.array([radius, 0.0, 0.0]))

    @staticmethod
    def box(size, T_body_elem=None) -> ConvexElement:
        """``size``: full side lengths (3,) [m]."""
        half = 0.5 * np.asarray(size, dtype=float).reshape(3)
        return ConvexElement(ElementKind.BOX, _pose(T_body_elem), half)

    @staticmethod
    def cylinder(radius: float, length: float, T_body_elem=None) -> ConvexElement:
        """Cylinder along z, ``length`` full height [m]."""
        p = np.array([radius, 0.5 * length, 0.0])
        return ConvexElement(ElementKind.CYLINDER, _pose(T_body_elem), p)

    @staticmethod
    def capsule(radius: float, length: float, T_body_elem=None) -> ConvexElement:
        """Capsule along z: segment of ``length`` [m] swept by a sphere of ``radius``."""
        p = np.array([radius, 0.5 * length, 0.0])
        return ConvexElement(ElementKind.CAPSULE, _pose(T_body_elem), p)


def _pose(T) -> np.ndarray:
    return np.eye(4) if T is None else np.ascontiguousarray(T, dtype=float).reshape(4, 4)


# ---------------------------------------------------------------------------
# Packing for the native core
# ---------------------------------------------------------------------------

#: Element flag bits (as the core stores them).
FLAG_BRUTE_FORCE = _core.ElementFlag.BRUTE_FORCE.value  # support by scanning all vertices (small or degenerate hull)
FLAG_FLAT = _core.ElementFlag.FLAT.value  # the element's points span fewer than three dimensions
FLAG_JOGGLED = _core.ElementFlag.JOGGLED.value  # qhull needed the 'QJ' joggle option

#: POINTS elements with at most this many hull vertices use brute-force support.
BRUTE_FORCE_MAX_VERTICES = 12

#: Cells per cube-face side of a hull's support table.
CUBE_GRID = _core.CUBE_GRID
N_DIRECTIONS = 6 * CUBE_GRID * CUBE_GRID


@dataclasses.dataclass(frozen=True, eq=False)
class ElementReport:
    """What packing did to one element (for the caller to report)."""

    body: int
    element: int  # index within the body
    kind: ElementKind
    n_input_points: int
    n_hull_vertices: int
    flat: bool  # fewer than three dimensions spanned (plane, line, point)
    joggled: bool  # qhull needed 'QJ'
    brute_force: bool


@dataclasses.dataclass(frozen=True, eq=False)
class PackedBodies:
    """Bodies packed into a native :class:`fieldplan._core.BodySet`.

    Build with :func:`pack_bodies`. ``reports`` has
    one :class:`ElementReport` per packed element (body-major order; a body
    of several polytopes is packed as one hull). ``body_center`` (B, 3) and
    ``body_radius`` (B,) are the bounding spheres in the body frames [m],
    ``body_core_radius`` (B,) the radius factored out of bodies of
    equal-radius spheres and capsules, ``body_box`` (B, 15) the bodies' boxes
    (axes as the columns of a row-major 3x3, centre, half sizes).
    """

    native: _core.BodySet
    reports: tuple[ElementReport, ...]
    body_center: np.ndarray
    body_radius: np.ndarray
    body_core_radius: np.ndarray
    body_box: np.ndarray

    @staticmethod
    def of(native: _core.BodySet, reports: tuple[ElementReport, ...]) -> PackedBodies:
        centre, radius, core, box = (readonly(a) for a in native.bounds())
        return PackedBodies(native, reports, centre, radius, core, box)

    @property
    def n_bodies(self) -> int:
        return len(self.native)

    @property
    def n_elements(self) -> int:
        return self.native.n_elements

    @property
    def body_has_flat_element(self) -> np.ndarray:
        """(B,) bool: some element of the body is flat (plane/line/point)."""
        out = np.zeros(self.n_bodies, dtype=bool)
        for r in self.reports:
            out[r.body] |= r.flat
        return out

    def support_table(self, element: int) -> np.ndarray:
        """(N_DIRECTIONS,) int32 support-table row of an element (empty when its vertices are scanned)."""
        return self.native.element_table(element)


#: The core's hull holds the points to within this times their largest coordinate, or up to
#: HULL_MAX_TOLERANCE times it when near-coplanar points need more; past that qhull is asked.
HULL_TOLERANCE = 1e-12
HULL_MAX_TOLERANCE = 1e-10


def solid_hull(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertex indices (k,), triangles (m, 3)) of the core's 3-D hull of distinct points (n, 3),
    or None when it made none (flat points, or near-coplanar ones it could not settle)."""
    scale = float(np.abs(pts).max()) if pts.size else 0.0
    if pts.shape[0] < 4 or not scale > 0.0:
        return None
    status, vertices, triangles, _ = _core.convex_hull(
        np.ascontiguousarray(pts, dtype=float), HULL_TOLERANCE * scale, HULL_MAX_TOLERANCE * scale)
    return (vertices.astype(np.int64), triangles.astype(np.int64)) if status is _core.HullStatus.SOLID else None


def _hull_graph(pts: np.ndarray, keep: np.ndarray, simplices: np.ndarray):
    """Hull vertices pts[keep] and their CSR edge graph (local indices) from the triangles."""
    remap = -np.ones(pts.shape[0], dtype=np.int64)
    remap[keep] = np.arange(keep.size)
    simp = remap[simplices]
    edges = np.concatenate([simp[:, [0, 1]], simp[:, [1, 2]], simp[:, [2, 0]]])
    edges = np.unique(np.concatenate([edges, edges[:, ::-1]]), axis=0)
    start = np.searchsorted(edges[:, 0], np.arange(keep.size + 1)).astype(np.int64)
    return pts[keep], start, edges[:, 1].astype(np.int64)


def _reduce_points(pts: np.ndarray):
    """Hull vertices, CSR adjacency (local indices) and flags of a point set."""
    pts = np.unique(pts, axis=0)
    n = pts.shape[0]
    flags = 0
    centred = pts - pts.mean(axis=0)
    scale = float(np.abs(centred).max()) if n > 1 else 0.0
    sv = np.linalg.svd(centred, compute_uv=False) if n > 1 else np.zeros(1)
    rank = int(np.sum(sv > 1e-10 * max(scale, 1e-300) * np.sqrt(n))) if scale > 0 else 0
    if rank >= 3 and n >= 4:
        hull = solid_hull(pts)
        if hull is not None:
            return (*_hull_graph(pts, *hull), flags)
        from scipy.spatial import ConvexHull, QhullError

        # qhull may rescale its input in place, hence the copy
        for opts in ("Qc", "QJ"):
            try:
                qhull = ConvexHull(pts.copy(), qhull_options=opts)
            except QhullError:
                continue
            if opts == "QJ":
                flags |= FLAG_JOGGLED | FLAG_BRUTE_FORCE
            keep = np.asarray(qhull.vertices, dtype=np.int64)
            return (*_hull_graph(pts, keep, np.asarray(qhull.simplices, dtype=np.int64)), flags)
        rank = 2  # qhull refused both ways: treat as flat
    flags |= FLAG_FLAT | FLAG_BRUTE_FORCE
    if rank == 2 and n >= 3:
        from scipy.spatial import ConvexHull, QhullError

        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        uv = centred @ vt[:2].T
        try:
            verts = pts[ConvexHull(uv).vertices]
        except QhullError:
            verts = pts
    elif rank == 1:
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        s = centred @ vt[0]
        verts = pts[[int(np.argmin(s)), int(np.argmax(s))]]
    elif rank == 0:
        verts = pts[:1]
    else:
        verts = pts
    m = verts.shape[0]
    return verts, np.zeros(m + 1, dtype=np.int64), np.zeros(0, dtype=np.int64), flags


def _check_element(b: int, i: int, el) -> None:
    """Raise :class:`ShapeError` naming body ``b`` element ``i`` unless ``el`` is a valid element."""
    if not isinstance(el, ConvexElement):
        raise ShapeError(f"body {b} element {i} is not a ConvexElement: {type(el)!r}")
    kind = ElementKind(el.kind)
    T = np.asarray(el.T_body_elem, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ShapeError(f"body {b} element {i}: T_body_elem must be a finite (4, 4) array")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ShapeError(f"body {b} element {i}: T_body_elem rotation is not orthonormal")
    p = np.asarray(el.params, dtype=float).reshape(3)
    if kind != ElementKind.POINTS and (not np.all(np.isfinite(p)) or np.any(p < 0)):
        raise ShapeError(f"body {b} element {i} ({kind.name}): params must be finite and >= 0")
    if kind == ElementKind.POINTS:
        if el.vertices is None:
            raise ShapeError(f"body {b} element {i}: POINTS element without vertices")
        v = np.asarray(el.vertices, dtype=float)
        if v.size == 0:
            raise ShapeError(f"body {b} element {i}: POINTS element has no vertices")
        if not np.all(np.isfinite(v)):
            raise ShapeError(f"body {b} element {i}: POINTS element has non-finite vertices")


def _merge_polytopes(elems: list[ConvexElement]) -> list[ConvexElement]:
    """Several polytope elements (hulls, boxes) as one hull of all their vertices, in the body frame.

    The body is the hull of the union of its elements either way; one hull
    takes one support-table lookup per support instead of one per element.
    Bodies with a round element, or of one element, are returned unchanged.
    """
    if len(elems) < 2 or any(e.kind not in (ElementKind.POINTS, ElementKind.BOX) for e in elems):
        return elems
    return [ConvexElement.points(np.concatenate([polytope_points(e) for e in elems]))]


def polytope_points(el: ConvexElement) -> np.ndarray:
    """(n, 3) vertices [m] of a POINTS or BOX element (a box's 8 corners) in the body frame."""
    local = el.vertices if el.kind == ElementKind.POINTS else BOX_CORNERS * el.params
    T = np.asarray(el.T_body_elem, dtype=float)
    return np.asarray(local, dtype=float).reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]


def describe_packed(report: ElementReport) -> str:
    """What the queries test for one packed element: ``"exact box"`` (a primitive, by its support
    function) or ``"hull of N vertices"`` (meshes and merged polytopes)."""
    if report.kind == ElementKind.POINTS:
        return f"hull of {report.n_hull_vertices} vertices"
    return f"exact {report.kind.name.lower()}"


def pack_bodies(bodies: Sequence[Sequence[ConvexElement]]) -> PackedBodies:
    """Pack bodies (each a non-empty sequence of elements) for the native core.

    POINTS elements are reduced to their convex hull vertices (in the body
    frame) with their edge graph; flat or tiny point sets are marked for
    brute-force support. A body of several polytopes (hulls, boxes) is packed
    as one hull of all their vertices. Raises :class:`ShapeError` (a
    ``ValueError``) naming the body for an empty body or a bad element.
    """
    bodies = list(bodies)
    if not bodies:
        raise ShapeError("pack_bodies needs at least one body")
    body_start, kinds, poses, params, flags = [0], [], [], [], []
    vert_start, verts, adj_start, adj = [0], [], [0], []
    reports = []
    nv = 0
    for b, elems in enumerate(bodies):
        elems = list(elems)
        if not elems:
            raise ShapeError(f"body {b} has no convex elements")
        for i, el in enumerate(elems):
            _check_element(b, i, el)
        elems = _merge_polytopes(elems)
        for i, el in enumerate(elems):
            kind = ElementKind(el.kind)
            T = np.asarray(el.T_body_elem, dtype=float)
            n_in, n_hull, fl = 0, 0, 0
            if kind == ElementKind.POINTS:
                # stored in the body frame: the support of a body of one hull skips the element pose
                raw = polytope_points(el)
                T = np.eye(4)
                n_in = raw.shape[0]
                v, st, ad, fl = _reduce_points(raw)
                if v.shape[0] <= BRUTE_FORCE_MAX_VERTICES:
                    fl |= FLAG_BRUTE_FORCE
                verts.append(v)
                adj.append(ad + nv)
                adj_start.extend((st[1:] + adj_start[-1]).tolist())
                nv += v.shape[0]
                n_hull = v.shape[0]
            kinds.append(int(kind))
            poses.append(T)
            params.append(np.asarray(el.params, dtype=float).reshape(3))
            flags.append(fl)
            vert_start.append(nv)
            reports.append(ElementReport(b, i, kind, n_in, n_hull, bool(fl & FLAG_FLAT), bool(fl & FLAG_JOGGLED),
                                         bool(fl & FLAG_BRUTE_FORCE)))
        body_start.append(body_start[-1] + len(elems))
    native = _core.BodySet(
        np.array(body_start, dtype=np.int32),
        np.array(kinds, dtype=np.int32),
        np.array(flags, dtype=np.int32),
        np.array(poses, dtype=float).reshape(-1, 4, 4),
        np.array(params, dtype=float).reshape(-1, 3),
        np.array(vert_start, dtype=np.int32),
        np.concatenate(verts) if verts else np.zeros((0, 3)),
        np.array(adj_start, dtype=np.int32),
        np.concatenate(adj).astype(np.int32) if adj else np.zeros(0, dtype=np.int32),
    )
    return PackedBodies.of(native, tuple(reports))


