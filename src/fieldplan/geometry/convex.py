"""Convex bodies as the compiled narrow phase sees them.

A *body* is the convex hull of the union of one or more
:class:`ConvexElement` s, each placed in the body frame by ``T_body_elem``.
Primitives keep their exact support functions (a cylinder is a cylinder);
point sets are reduced to their hull vertices, and several polytopes of one
body (hulls, boxes) to one hull. Each hull gets a support table
(:data:`CUBE_GRID`) that answers most support queries with one lookup.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np


class ElementKind(enum.IntEnum):
    """Element types understood by :mod:`fieldplan.collision.kernels`."""

    POINTS = 0  # convex hull of ``vertices``
    SPHERE = 1  # params = (radius, 0, 0)
    BOX = 2  # params = half extents (hx, hy, hz)
    CYLINDER = 3  # params = (radius, half_length, 0), axis z
    CAPSULE = 4  # params = (radius, half_length, 0), segment along z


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
# Packing for the compiled kernels
# ---------------------------------------------------------------------------

#: Element flag bits stored in :attr:`PackedBodies.elem_flags`.
FLAG_BRUTE_FORCE = 1  # support by scanning all vertices (small or degenerate hull)
FLAG_FLAT = 2  # the element's points span fewer than three dimensions
FLAG_JOGGLED = 4  # qhull needed the 'QJ' joggle option

#: POINTS elements with at most this many hull vertices use brute-force support.
BRUTE_FORCE_MAX_VERTICES = 12

#: Support table (a cube map): a direction d with dominant axis k and sign
#: s falls on face ``f = 2*k + (s < 0)``; the other two components divided by
#: |d_k| (in [-1, 1], in increasing axis order) pick cell (i, j) of a
#: ``CUBE_GRID`` x ``CUBE_GRID`` grid; the table index is
#: ``f*CUBE_GRID**2 + i*CUBE_GRID + j``. A cell is the cone spanned by its four
#: corner directions. Entries hold local vertex indices:
#:
#: - v >= 0: v is the strict maximum at the four corners, hence the support
#:   of every direction in the cell;
#: - -1 - (u + (v + 1) * 2**16): every direction's support is u or v (checked
#:   at the corners and where the line u.d = v.d crosses the cell's edges,
#:   where the margin to all other vertices is least);
#: - -1 - u: otherwise; a hill climb starts at u, the extreme vertex at the
#:   cell centre.
CUBE_GRID = 64
N_DIRECTIONS = 6 * CUBE_GRID * CUBE_GRID


def _face_directions(c: np.ndarray) -> np.ndarray:
    """(6, len(c), len(c), 3) cube-face directions with the other two coordinates from ``c`` (not unit)."""
    n = c.shape[0]
    out = np.zeros((6, n, n, 3))
    for k in range(3):
        o = [a for a in range(3) if a != k]
        for neg in (0, 1):
            f = 2 * k + neg
            out[f, :, :, k] = -1.0 if neg else 1.0
            out[f, :, :, o[0]] = c[:, None]
            out[f, :, :, o[1]] = c[None, :]
    return out


_CELL_CENTRES = _face_directions((np.arange(CUBE_GRID) + 0.5) / CUBE_GRID * 2.0 - 1.0).reshape(-1, 3)
_CELL_CORNERS = _face_directions(np.linspace(-1.0, 1.0, CUBE_GRID + 1))


def _extreme_vertices(dirs: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(argmax (D,), lead over the runner-up (D,), inf for one vertex) of ``dirs @ v.T``, in chunks of ~32 MB."""
    best = np.empty(dirs.shape[0], dtype=np.int64)
    lead = np.full(dirs.shape[0], np.inf)
    step = max(1, (1 << 22) // v.shape[0])
    for i in range(0, dirs.shape[0], step):
        vals = dirs[i : i + step] @ v.T
        rows = np.arange(vals.shape[0])
        k = np.argmax(vals, axis=1)
        best[i : i + step] = k
        if v.shape[0] > 1:
            top = vals[rows, k]
            vals[rows, k] = -np.inf
            lead[i : i + step] = top - vals.max(axis=1)
    return best, lead


def support_table(v: np.ndarray) -> np.ndarray:
    """(N_DIRECTIONS,) int64 support-table row (see CUBE_GRID) of hull vertices ``v`` (V, 3)."""
    G = CUBE_GRID
    tol = 1e-9 * np.abs(v).max()  # a strict maximum: ahead of the runner-up by more than rounding
    best, lead = _extreme_vertices(_CELL_CORNERS.reshape(-1, 3), v)
    best = np.where(lead > tol, best, -1).reshape(6, G + 1, G + 1)
    corner = np.stack([best[:, :-1, :-1], best[:, 1:, :-1], best[:, 1:, 1:], best[:, :-1, 1:]], -1).reshape(-1, 4)
    lo, hi = corner.min(axis=1), corner.max(axis=1)
    certain = (lo >= 0) & (lo == hi)
    row = lo.copy()
    start, _ = _extreme_vertices(_CELL_CENTRES[~certain], v)  # climb starts (16 bits; else vertex 0)
    row[~certain] = -1 - np.where(start < 1 << 16, start, 0)
    two = (lo >= 0) & (lo != hi) & ((corner == lo[:, None]) | (corner == hi[:, None])).all(axis=1)
    if v.shape[0] < 1 << 15 and two.any():
        cells = np.flatnonzero(two)
        pair = _pair_cells(v, cells, lo[cells], hi[cells], tol)
        row[cells[pair]] = -1 - (lo[cells[pair]] + ((hi[cells[pair]] + 1) << 16))
    return row


def _pair_cells(v: np.ndarray, cells: np.ndarray, u: np.ndarray, w: np.ndarray, tol: float) -> np.ndarray:
    """(M,) bool: in cell ``cells[m]``, whose corners' strict maxima are u[m] and w[m], every
    direction's support is u[m] or w[m]. The lead of max(u.d, w.d) over any other vertex is
    convex and piecewise linear over the cell, so it is least at the corners or where
    u.d = w.d crosses the cell's edges: those (at most 4) points are checked."""
    G = CUBE_GRID
    P = _CELL_CORNERS
    f, i, j = cells // (G * G), (cells // G) % G, cells % G
    quad = np.stack([P[f, i, j], P[f, i + 1, j], P[f, i + 1, j + 1], P[f, i, j + 1]], axis=1)  # (M, 4, 3)
    n = v[u] - v[w]
    h = np.einsum("mkc,mc->mk", quad, n)  # (M, 4): > 0 where u leads
    h2 = np.roll(h, -1, axis=1)
    change = (h > 0) != (h2 > 0)
    t = np.where(change, h / np.where(change, h - h2, 1.0), 0.0)
    cross = quad + t[..., None] * (np.roll(quad, -1, axis=1) - quad)  # corner k when no sign change
    ok = np.ones(cells.shape[0], dtype=bool)
    rows = np.arange(cells.shape[0])
    step = max(1, (1 << 20) // v.shape[0])
    for s0 in range(0, cells.shape[0], step):
        sl = slice(s0, s0 + step)
        vals = np.einsum("mkc,vc->mkv", cross[sl], v)  # (m, 4, V)
        r = rows[sl] - s0
        top = np.maximum(vals[r, :, u[sl]], vals[r, :, w[sl]])  # (m, 4)
        vals[r, :, u[sl]] = -np.inf
        vals[r, :, w[sl]] = -np.inf
        ok[sl] = (vals.max(axis=2) < top - tol).all(axis=1)
    return ok


class PackedArrays(NamedTuple):
    """The arrays of :class:`PackedBodies` in the order the kernels take them.

    Numba accepts this named tuple as one argument; see :mod:`fieldplan.collision.kernels`.
    Shapes: B bodies, E elements, V vertices, A adjacency entries.
    """

    body_elem_start: np.ndarray  # (B+1,) int64: elements of body b are [s[b], s[b+1])
    body_center: np.ndarray  # (B, 3) float64 bounding-sphere centre, body frame [m]
    body_radius: np.ndarray  # (B,) float64 bounding-sphere radius [m]
    body_core_radius: np.ndarray  # (B,) float64 swept radius factored out (0 if none)
    elem_kind: np.ndarray  # (E,) int64 ElementKind
    elem_T: np.ndarray  # (E, 3, 4) float64 T_body_elem (identity for POINTS elements)
    elem_params: np.ndarray  # (E, 3) float64 primitive sizes
    elem_radius_add: np.ndarray  # (E,) float64 radius the support adds (sphere/capsule)
    elem_vert_start: np.ndarray  # (E+1,) int64 vertex range
    elem_flags: np.ndarray  # (E,) int64 FLAG_* bits
    elem_dir_row: np.ndarray  # (E,) int64 row of ``dir_vertex`` (climbed POINTS elements; -1 otherwise)
    dir_vertex: np.ndarray  # (H, N_DIRECTIONS) int32 support table rows (local vertices; see CUBE_GRID)
    vertices: np.ndarray  # (V, 3) float64 hull vertices in the body frame [m]
    adj_start: np.ndarray  # (V+1,) int64 CSR row starts into ``adj``
    adj: np.ndarray  # (A,) int64 global vertex indices of hull-edge neighbours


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
    """Bodies packed into flat contiguous arrays for :mod:`fieldplan.collision.kernels`.

    Build with :func:`pack_bodies`. ``arrays`` is the :class:`PackedArrays`
    tuple passed to compiled functions; ``reports`` has one
    :class:`ElementReport` per packed element (body-major order; a body of
    several polytopes is packed as one hull).
    """

    arrays: PackedArrays
    reports: tuple[ElementReport, ...]

    @property
    def n_bodies(self) -> int:
        return int(self.arrays.body_radius.shape[0])

    @property
    def n_elements(self) -> int:
        return int(self.arrays.elem_kind.shape[0])

    @property
    def body_center(self) -> np.ndarray:
        return self.arrays.body_center

    @property
    def body_radius(self) -> np.ndarray:
        return self.arrays.body_radius

    @property
    def elem_flat(self) -> np.ndarray:
        """(E,) bool: element spans fewer than 3 dimensions."""
        return (self.arrays.elem_flags & FLAG_FLAT) != 0

    @property
    def body_has_flat_element(self) -> np.ndarray:
        """(B,) bool: some element of the body is flat (plane/line/point)."""
        out = np.zeros(self.n_bodies, dtype=bool)
        for r in self.reports:
            out[r.body] |= r.flat
        return out

    def body_vertices(self, body: int) -> np.ndarray:
        """(n, 3) hull vertices of the body's POINTS elements in the body frame [m]."""
        a = self.arrays
        out = []
        for e in range(a.body_elem_start[body], a.body_elem_start[body + 1]):
            v = a.vertices[a.elem_vert_start[e] : a.elem_vert_start[e + 1]]
            T = a.elem_T[e]
            out.append(v @ T[:, :3].T + T[:, 3])
        return np.concatenate(out) if out else np.zeros((0, 3))


def _reduce_points(pts: np.ndarray):
    """Hull vertices, CSR adjacency (local indices) and flags of a point set."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(pts, axis=0)
    n = pts.shape[0]
    flags = 0
    centred = pts - pts.mean(axis=0)
    scale = float(np.abs(centred).max()) if n > 1 else 0.0
    sv = np.linalg.svd(centred, compute_uv=False) if n > 1 else np.zeros(1)
    rank = int(np.sum(sv > 1e-10 * max(scale, 1e-300) * np.sqrt(n))) if scale > 0 else 0
    if rank >= 3 and n >= 4:
        # ("Qz" is a Delaunay-only option: with it qhull always failed and every
        # hull fell back to joggle + brute force. qhull may rescale its input
        # in place, hence the copy.)
        for opts in ("Qc", "QJ"):
            try:
                hull = ConvexHull(pts.copy(), qhull_options=opts)
            except QhullError:
                continue
            if opts == "QJ":
                flags |= FLAG_JOGGLED | FLAG_BRUTE_FORCE
            keep = np.asarray(hull.vertices, dtype=np.int64)
            remap = -np.ones(n, dtype=np.int64)
            remap[keep] = np.arange(keep.size)
            simp = remap[hull.simplices]
            edges = np.concatenate([simp[:, [0, 1]], simp[:, [1, 2]], simp[:, [2, 0]]])
            edges = np.concatenate([edges, edges[:, ::-1]])
            edges = np.unique(edges, axis=0)
            verts = pts[keep]
            start = np.searchsorted(edges[:, 0], np.arange(keep.size + 1)).astype(np.int64)
            return verts, start, edges[:, 1].astype(np.int64), flags
        rank = 2  # qhull refused both ways: treat as flat
    flags |= FLAG_FLAT | FLAG_BRUTE_FORCE
    if rank == 2 and n >= 3:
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


def _elem_extent(kind, R, t, params, verts):
    """Per element: AABB (lo, hi) in the body frame."""
    if kind == ElementKind.POINTS:
        p = verts @ R.T + t
        return p.min(axis=0), p.max(axis=0)
    r, h = params[0], params[1]
    if kind == ElementKind.SPHERE:
        ext = np.full(3, r)
    elif kind == ElementKind.BOX:
        ext = np.abs(R) @ params
    elif kind == ElementKind.CYLINDER:
        a = R[:, 2]
        ext = h * np.abs(a) + r * np.sqrt(np.clip(1.0 - a * a, 0.0, None))
    else:  # CAPSULE
        ext = h * np.abs(R[:, 2]) + r
    return t - ext, t + ext


def _elem_max_dist(kind, R, t, params, verts, c):
    """Exact max distance from point ``c`` (body frame) to the element."""
    r, h = params[0], params[1]
    if kind == ElementKind.POINTS:
        return float(np.linalg.norm(verts @ R.T + t - c, axis=1).max())
    if kind == ElementKind.SPHERE:
        return float(np.linalg.norm(t - c) + r)
    if kind == ElementKind.BOX:
        corners = (BOX_CORNERS * params) @ R.T + t
        return float(np.linalg.norm(corners - c, axis=1).max())
    a = R[:, 2]
    best = 0.0
    for sgn in (-1.0, 1.0):
        q = t + sgn * h * a
        if kind == ElementKind.CAPSULE:
            best = max(best, float(np.linalg.norm(c - q) + r))
        else:
            w = c - q
            ax = float(w @ a)
            rad = float(np.linalg.norm(w - ax * a))
            best = max(best, float(np.hypot(ax, rad + r)))
    return best


def _check_element(b: int, i: int, el) -> None:
    """Raise :class:`ShapeError` naming body ``b`` element ``i`` unless ``el`` is a valid element."""
    from ..errors import ShapeError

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


def pack_bodies(bodies: Sequence[Sequence[ConvexElement]]) -> PackedBodies:
    """Pack bodies (each a non-empty sequence of elements) for the kernels.

    POINTS elements are reduced to their convex hull vertices with a vertex
    adjacency graph and a support table; flat or tiny point sets are marked
    for brute-force support. A body of several polytopes (hulls, boxes) is
    packed as one hull of all their vertices. Each body gets a bounding sphere that
    encloses every element exactly. Raises :class:`ShapeError` (a
    ``ValueError``) naming the body for an empty body or a bad element.
    """
    from ..errors import ShapeError

    bodies = list(bodies)
    if not bodies:
        raise ShapeError("pack_bodies needs at least one body")
    body_start = [0]
    kinds, Ts, params, radd, vstart, flags, dirrow, dirv = [], [], [], [], [0], [], [], []
    verts_all, adj_start_all, adj_all = [], [0], []
    centers, radii, core = [], [], []
    reports = []
    nv = 0
    for b, elems in enumerate(bodies):
        elems = list(elems)
        if not elems:
            raise ShapeError(f"body {b} has no convex elements")
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        body_geo = []
        for i, el in enumerate(elems):
            _check_element(b, i, el)
        elems = _merge_polytopes(elems)
        for i, el in enumerate(elems):
            kind = ElementKind(el.kind)
            T = np.asarray(el.T_body_elem, dtype=float)
            R, t = T[:3, :3], T[:3, 3]
            p = np.asarray(el.params, dtype=float).reshape(3)
            n_in = 0
            if kind == ElementKind.POINTS:
                # stored in the body frame (elem_T identity): the support of a
                # body of one hull skips the element transform
                raw = polytope_points(el)
                R, t = np.eye(3), np.zeros(3)
                T = np.eye(4)
                n_in = raw.shape[0]
                v, st, ad, fl = _reduce_points(raw)
                if v.shape[0] <= BRUTE_FORCE_MAX_VERTICES:
                    fl |= FLAG_BRUTE_FORCE
                if fl & FLAG_BRUTE_FORCE:  # scanned, never looked up
                    dirrow.append(-1)
                else:
                    dirrow.append(len(dirv))
                    dirv.append(support_table(v))
                verts_all.append(v)
                adj_all.append(ad + nv)
                adj_start_all.extend((st[1:] + adj_start_all[-1]).tolist())
                nv += v.shape[0]
            else:
                v = np.zeros((0, 3))
                fl = 0
                dirrow.append(-1)
            kinds.append(int(kind))
            Ts.append(T[:3, :4].copy())
            params.append(p)
            radd.append(p[0] if kind in (ElementKind.SPHERE, ElementKind.CAPSULE) else 0.0)
            vstart.append(nv)
            flags.append(fl)
            l, h = _elem_extent(kind, R, t, p, v)
            lo, hi = np.minimum(lo, l), np.maximum(hi, h)
            body_geo.append((kind, R, t, p, v))
            reports.append(
                ElementReport(
                    body=b,
                    element=i,
                    kind=kind,
                    n_input_points=n_in,
                    n_hull_vertices=int(v.shape[0]),
                    flat=bool(fl & FLAG_FLAT),
                    joggled=bool(fl & FLAG_JOGGLED),
                    brute_force=bool(fl & FLAG_BRUTE_FORCE),
                )
            )
        c = 0.5 * (lo + hi)
        centers.append(c)
        radii.append(max(_elem_max_dist(*g, c) for g in body_geo))
        # A body made only of spheres/capsules of one radius r is (hull of cores) + ball(r).
        rs = {float(g[3][0]) for g in body_geo if g[0] in (ElementKind.SPHERE, ElementKind.CAPSULE)}
        only_round = all(g[0] in (ElementKind.SPHERE, ElementKind.CAPSULE) for g in body_geo)
        if only_round and len(rs) == 1:
            r = rs.pop()
            core.append(r)
            for k in range(body_start[-1], body_start[-1] + len(elems)):
                radd[k] = 0.0
        else:
            core.append(0.0)
        body_start.append(body_start[-1] + len(elems))

    ro = _readonly
    arrays = PackedArrays(
        body_elem_start=ro(body_start, np.int64),
        body_center=ro(np.array(centers).reshape(-1, 3), np.float64),
        body_radius=ro(radii, np.float64),
        body_core_radius=ro(core, np.float64),
        elem_kind=ro(kinds, np.int64),
        elem_T=ro(np.array(Ts).reshape(-1, 3, 4), np.float64),
        elem_params=ro(np.array(params).reshape(-1, 3), np.float64),
        elem_radius_add=ro(radd, np.float64),
        elem_vert_start=ro(vstart, np.int64),
        elem_flags=ro(flags, np.int64),
        elem_dir_row=ro(dirrow, np.int64),
        dir_vertex=ro(np.array(dirv).reshape(-1, N_DIRECTIONS), np.int32),
        vertices=ro(np.concatenate(verts_all) if verts_all else np.zeros((0, 3)), np.float64),
        adj_start=ro(adj_start_all if nv else [0], np.int64),
        adj=ro(np.concatenate(adj_all) if adj_all else np.zeros(0), np.int64),
    )
    return PackedBodies(arrays=arrays, reports=tuple(reports))


def _readonly(a, dtype) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=dtype)
    a.setflags(write=False)
    return a


def pack_spheres(centres, radius: float) -> PackedBodies:
    """One body per point of ``centres`` (n, 3) [m]: a sphere of ``radius`` [m] (vectorised).

    The same arrays :func:`pack_bodies` gives for n single-sphere bodies
    placed at the centres, without building n element objects.
    """
    from ..errors import ShapeError

    c = np.ascontiguousarray(centres, dtype=float).reshape(-1, 3)
    n = c.shape[0]
    if n == 0:
        raise ShapeError("pack_spheres needs at least one centre")
    if not np.all(np.isfinite(c)):
        raise ShapeError(f"sphere centre {int(np.argwhere(~np.isfinite(c))[0, 0])} is not finite")
    if not (np.isfinite(radius) and radius > 0):
        raise ShapeError(f"sphere radius must be finite and > 0, got {radius!r}")
    T = np.zeros((n, 3, 4))
    T[:, 0, 0] = T[:, 1, 1] = T[:, 2, 2] = 1.0
    T[:, :, 3] = c
    params = np.zeros((n, 3))
    params[:, 0] = radius
    ro = _readonly
    arrays = PackedArrays(
        body_elem_start=ro(np.arange(n + 1), np.int64),
        body_center=ro(c, np.float64),
        body_radius=ro(np.full(n, float(radius)), np.float64),
        body_core_radius=ro(np.full(n, float(radius)), np.float64),
        elem_kind=ro(np.full(n, int(ElementKind.SPHERE)), np.int64),
        elem_T=ro(T, np.float64),
        elem_params=ro(params, np.float64),
        elem_radius_add=ro(np.zeros(n), np.float64),
        elem_vert_start=ro(np.zeros(n + 1), np.int64),
        elem_flags=ro(np.zeros(n), np.int64),
        elem_dir_row=ro(np.full(n, -1), np.int64),
        dir_vertex=ro(np.zeros((0, N_DIRECTIONS)), np.int32),
        vertices=ro(np.zeros((0, 3)), np.float64),
        adj_start=ro([0], np.int64),
        adj=ro(np.zeros(0), np.int64),
    )
    reports = tuple(ElementReport(b, 0, ElementKind.SPHERE, 0, 0, False, False, False) for b in range(n))
    return PackedBodies(arrays=arrays, reports=reports)


def concat_packed(parts: Sequence[PackedBodies]) -> PackedBodies:
    """The bodies of ``parts`` in order, as one :class:`PackedBodies` (indices shifted)."""
    parts = list(parts)
    if len(parts) == 1:
        return parts[0]
    out = {}
    nb = ne = nv = na = nh = 0
    shifted = []
    for p in parts:
        a = p.arrays
        shifted.append({
            "body_elem_start": a.body_elem_start[:-1] + ne,
            "elem_vert_start": a.elem_vert_start[:-1] + nv,
            "elem_dir_row": np.where(a.elem_dir_row >= 0, a.elem_dir_row + nh, -1),
            "adj_start": a.adj_start[:-1] + na,
            "adj": a.adj + nv,
        })
        nb += a.body_radius.shape[0]
        ne += a.elem_kind.shape[0]
        nv += a.vertices.shape[0]
        na += a.adj.shape[0]
        nh += a.dir_vertex.shape[0]
    ends = {"body_elem_start": ne, "elem_vert_start": nv, "adj_start": na}
    for name in PackedArrays._fields:
        chunks = [s[name] if name in s else getattr(p.arrays, name) for s, p in zip(shifted, parts)]
        if name in ends:
            chunks.append(np.array([ends[name]]))
        out[name] = _readonly(np.concatenate(chunks), chunks[0].dtype)
    reports = []
    base = 0
    for p in parts:
        reports.extend(
            r if base == 0 else ElementReport(r.body + base, *(getattr(r, f) for f in _REPORT_REST))
            for r in p.reports
        )
        base += p.n_bodies
    return PackedBodies(arrays=PackedArrays(**out), reports=tuple(reports))


_REPORT_REST = tuple(f.name for f in dataclasses.fields(ElementReport))[1:]  # all but ``body``
