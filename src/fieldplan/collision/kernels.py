"""Compiled narrow phase: support functions, GJK, EPA, and the transform-based all-pairs loop.

Everything here works on the arrays of :class:`fieldplan.geometry.convex.PackedArrays`
(the ``pk`` argument of every compiled function, a named tuple numba accepts
as a single argument) and on world transforms of bodies. Kernels know
nothing about robots: a *body* is the convex hull of the union of its
elements, and ``pairs`` just index bodies (robot links and scene obstacles
alike).

Conventions
-----------
* Transforms ``T_world_body`` are (4, 4) or (3, 4) float64 arrays (only the
  top three rows are read); batch drivers take ``T`` of shape (N, B, 4, 4)
  (or (N, B, 3, 4)): configuration n, body b.
* Distances are in metres. ``signed_distance`` is negative for overlap, its
  magnitude then the penetration depth (the smallest translation that
  separates the bodies). Witness points ``pA``, ``pB`` are in the world
  frame with ``pA - pB = d * n_BA`` (``n_BA`` the unit normal pointing from B
  to A); for overlap they are the deepest points of each body.
* Bodies whose elements are all spheres/capsules of one radius ``r`` are
  handled as (hull of the segments/centres) + ball(r): their distances are
  exact, with the radius subtracted in closed form.

Tolerances
----------
``GJK_EPS_ABS``/``GJK_EPS_REL``: GJK stops when the duality gap
``|v| - v.w/|v|`` (an upper bound of the distance error) is below
``GJK_EPS_ABS + GJK_EPS_REL * |v|``. ``intersect`` reports contact when the
distance is at most ``margin + CONTACT_TOL``. EPA stops when its gap is below
``EPA_EPS_ABS + EPA_EPS_REL * depth`` or when its polytope is full
(``EPA_MAX_VERTICES``; only curved shapes in deep contact get near it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry.convex import CUBE_GRID as _CUBE_GRID
from ..geometry.convex import (
    FLAG_BRUTE_FORCE,
    PackedBodies,
)
from ..errors import ParameterError, ShapeError

__all__ = [
    "CONTACT_TOL",
    "EPA_EPS_ABS",
    "EPA_EPS_REL",
    "GJK_EPS_ABS",
    "GJK_EPS_REL",
    "all_distances_batch",
    "all_distances_batch_nb",
    "gjk_distance",
    "gjk_distance_nb",
    "intersect",
    "intersect_nb",
    "make_workspace",
    "signed_distance",
    "signed_distance_nb",
    "support",
    "support_brute_nb",
    "support_nb",
]

#: Contact tolerance [m]: ``intersect`` is True iff distance <= margin + CONTACT_TOL.
CONTACT_TOL = 1e-9
GJK_EPS_ABS = 1e-12
GJK_EPS_REL = 1e-10
GJK_MAX_ITER = 128
#: Below this core distance [m] GJK treats the bodies as touching (EPA decides).
GJK_ZERO = 1e-12
EPA_EPS_ABS = 1e-12
EPA_EPS_REL = 1e-10
EPA_MAX_VERTICES = 256
EPA_MAX_FACES = 2 * EPA_MAX_VERTICES + 16
EPA_DEGEN = 1e-12

_POINTS, _SPHERE, _BOX, _CYLINDER, _CAPSULE = 0, 1, 2, 3, 4
_TAN_22_5 = 0.41421356237309503

# status codes of the GJK core
_SEPARATED = 0
_OVERLAP = 1
_BELOW = 2
_ABOVE = 3

#: float64 workspace length needed by the GJK core (simplex and witnesses).
# EPA scratch lives in the same workspace (no allocation per call; integer
# fields are stored as float64, exact below 2**53).
_EPA_V = 64
_EPA_VA = _EPA_V + 3 * EPA_MAX_VERTICES
_EPA_VB = _EPA_VA + 3 * EPA_MAX_VERTICES
_EPA_F = _EPA_VB + 3 * EPA_MAX_VERTICES
_EPA_FN = _EPA_F + 3 * EPA_MAX_FACES
_EPA_FD = _EPA_FN + 3 * EPA_MAX_FACES
_EPA_VIS = _EPA_FD + EPA_MAX_FACES
_EPA_STACK = _EPA_VIS + EPA_MAX_FACES
_EPA_HOR = _EPA_STACK + EPA_MAX_FACES
_EPA_CAND = _EPA_HOR + 6 * EPA_MAX_FACES
WS_SIZE = _EPA_CAND + EPA_MAX_FACES
# layout of the workspace: W (4x3) at 0, SA at 12, SB at 24, lambda at 36,
# best witness pA at 40, pB at 43.

_NB = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}
# small hot helpers are inlined at the numba IR level: a call that passes the
# named tuple of arrays by value costs ~200 ns (reference counting of its members)
_NBI = dict(_NB, inline="always")
# The hot core (GJK, EPA, the pair queries and the range loops) is compiled
# without NRT: no reference counting of the named tuple's arrays or of views
# such as T[n, a] (it cost ~200-300 ns per support call), and it can be called
# from several threads without contended atomics. Callees inherit the flag, so
# nothing below may allocate: EPA's scratch lives in ``ws`` (see WS_SIZE).
# GJK's loop (the hot path) inlines the support of bodies made of one hull
# or one box (:func:`_gjk_support`, ~1.3x faster than through calls; bodies
# of several polytopes are packed as one hull, see fieldplan.geometry.convex); other
# bodies, EPA, the witness fix-up and support_nb share one compiled copy of
# the general support (:func:`_body_support_call`): inlining the general
# support in GJK made the first-run compilation ~1.35x longer, at every
# call site ~1.5x.
_NBK = dict(_NB, _nrt=False)
_NBKI = dict(_NBK, inline="always")


# ---------------------------------------------------------------------------
# Support functions
# ---------------------------------------------------------------------------


@njit(**_NBI)
def _dir_index(dx, dy, dz):
    """Cell of direction d in the cube-map support table (see fieldplan.geometry.convex)."""
    ax, ay, az = abs(dx), abs(dy), abs(dz)
    if ax >= ay and ax >= az:
        m, f, u, v = ax, 0 if dx >= 0.0 else 1, dy, dz
    elif ay >= az:
        m, f, u, v = ay, 2 if dy >= 0.0 else 3, dx, dz
    else:
        m, f, u, v = az, 4 if dz >= 0.0 else 5, dx, dy
    if not m > 0.0:
        return 0
    h = 0.5 * _CUBE_GRID / m
    i = min(_CUBE_GRID - 1, int((u + m) * h))
    j = min(_CUBE_GRID - 1, int((v + m) * h))
    return (f * _CUBE_GRID + i) * _CUBE_GRID + j


@njit(**_NBKI)
def _to_parent(T, x, y, z):
    """Point (x, y, z) of the frame posed by ``T`` (4x4 or 3x4) in the parent frame."""
    return (
        T[0, 0] * x + T[0, 1] * y + T[0, 2] * z + T[0, 3],
        T[1, 0] * x + T[1, 1] * y + T[1, 2] * z + T[1, 3],
        T[2, 0] * x + T[2, 1] * y + T[2, 2] * z + T[2, 3],
    )


@njit(**_NBKI)
def _dir_to_child(T, dx, dy, dz):
    """Parent-frame direction d in the frame posed by ``T`` (R^T d)."""
    return (
        T[0, 0] * dx + T[1, 0] * dy + T[2, 0] * dz,
        T[0, 1] * dx + T[1, 1] * dy + T[2, 1] * dz,
        T[0, 2] * dx + T[1, 2] * dy + T[2, 2] * dz,
    )


@njit(**_NBKI)
def _box_corner(half, dx, dy, dz):
    """Support point of a box of half extents ``half`` (3,) in its own frame, direction d."""
    return (
        half[0] if dx >= 0.0 else -half[0],
        half[1] if dy >= 0.0 else -half[1],
        half[2] if dz >= 0.0 else -half[2],
    )


@njit(**_NBI)
def _points_support(pk, e, dx, dy, dz, brute):
    verts = pk.vertices
    s = pk.elem_vert_start[e]
    t = pk.elem_vert_start[e + 1]
    if brute or (pk.elem_flags[e] & FLAG_BRUTE_FORCE) != 0:
        best = s
        bv = verts[s, 0] * dx + verts[s, 1] * dy + verts[s, 2] * dz
        for i in range(s + 1, t):
            val = verts[i, 0] * dx + verts[i, 1] * dy + verts[i, 2] * dz
            if val > bv:
                bv = val
                best = i
        return verts[best, 0], verts[best, 1], verts[best, 2]
    # the support table (see fieldplan.geometry.convex.CUBE_GRID): the support, one of
    # two candidates, or the start of a climb
    c = pk.dir_vertex[pk.elem_dir_row[e], _dir_index(dx, dy, dz)]
    if c >= 0:
        return verts[s + c, 0], verts[s + c, 1], verts[s + c, 2]
    k = -1 - c
    cur = s + (k & 0xFFFF)
    bv = verts[cur, 0] * dx + verts[cur, 1] * dy + verts[cur, 2] * dz
    if k >= 1 << 16:
        o = s + (k >> 16) - 1
        if verts[o, 0] * dx + verts[o, 1] * dy + verts[o, 2] * dz > bv:
            cur = o
        return verts[cur, 0], verts[cur, 1], verts[cur, 2]
    adj_start = pk.adj_start
    adj = pk.adj
    while True:
        nxt = -1
        for j in range(adj_start[cur], adj_start[cur + 1]):
            nb = adj[j]
            val = verts[nb, 0] * dx + verts[nb, 1] * dy + verts[nb, 2] * dz
            if val > bv:
                bv = val
                nxt = nb
        if nxt < 0:
            break
        cur = nxt
    return verts[cur, 0], verts[cur, 1], verts[cur, 2]


@njit(**_NBI)
def _elem_support(pk, e, dx, dy, dz, brute):
    """Support point of element ``e`` in its own frame (radius of cores excluded)."""
    k = pk.elem_kind[e]
    if k == _POINTS:
        return _points_support(pk, e, dx, dy, dz, brute)
    P = pk.elem_params
    if k == _BOX:
        return _box_corner(P[e], dx, dy, dz)
    if k == _CYLINDER:
        rn = math.sqrt(dx * dx + dy * dy)
        z = P[e, 1] if dz >= 0.0 else -P[e, 1]
        if rn > 0.0:
            return P[e, 0] * dx / rn, P[e, 0] * dy / rn, z
        return 0.0, 0.0, z
    r = pk.elem_radius_add[e]
    z = 0.0
    if k == _CAPSULE:
        z = P[e, 1] if dz >= 0.0 else -P[e, 1]
    if r > 0.0:
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n > 0.0:
            return r * dx / n, r * dy / n, z + r * dz / n
    return 0.0, 0.0, z


@njit(**_NBKI)
def _body_support(pk, b, T, dx, dy, dz, brute):
    """World support point of body ``b`` (core) at pose ``T`` in world direction d."""
    bx, by, bz = _dir_to_child(T, dx, dy, dz)
    s = pk.body_elem_start[b]
    t = pk.body_elem_start[b + 1]
    if t - s == 1 and pk.elem_kind[s] == _POINTS:  # one hull, in the body frame already
        px, py, pz = _points_support(pk, s, bx, by, bz, brute)
        return _to_parent(T, px, py, pz)
    ET = pk.elem_T
    px = py = pz = 0.0
    best = -np.inf
    for e in range(s, t):
        ex, ey, ez = _dir_to_child(ET[e], bx, by, bz)
        qx, qy, qz = _elem_support(pk, e, ex, ey, ez, brute)
        rx, ry, rz = _to_parent(ET[e], qx, qy, qz)
        val = rx * bx + ry * by + rz * bz
        if val > best:
            best = val
            px, py, pz = rx, ry, rz
    return _to_parent(T, px, py, pz)


@njit(**_NBK)
def _body_support_call(pk, b, T, dx, dy, dz, brute):
    """:func:`_body_support` as a call (one compiled copy for all the call sites off GJK's loop)."""
    return _body_support(pk, b, T, dx, dy, dz, brute)


@njit(**_NB)
def _support_point(pk, b, d, T, brute):
    """(3,) world support point of body ``b`` (radius included) in world direction ``d``."""
    x, y, z = _body_support_call(pk, b, T, d[0], d[1], d[2], brute)
    r = pk.body_core_radius[b]
    out = np.empty(3)
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if n > 0.0 and r > 0.0:
        x += r * d[0] / n
        y += r * d[1] / n
        z += r * d[2] / n
    out[0], out[1], out[2] = x, y, z
    return out


@njit(**_NB)
def support_nb(pk, b, d, T):
    """(3,) world support point of body ``b`` (radius included) in world direction ``d``."""
    return _support_point(pk, b, d, T, False)


@njit(**_NB)
def support_brute_nb(pk, b, d, T):
    """Like :func:`support_nb` with brute-force vertex scans (a test oracle)."""
    return _support_point(pk, b, d, T, True)


@njit(**_NBI)
def _world_center(pk, b, T):
    c = pk.body_center[b]
    return _to_parent(T, c[0], c[1], c[2])


@njit(**_NBI)
def _sphere_lower_bound(pk, a, TA, b, TB):
    ax, ay, az = _world_center(pk, a, TA)
    bx, by, bz = _world_center(pk, b, TB)
    dx, dy, dz = ax - bx, ay - by, az - bz
    return math.sqrt(dx * dx + dy * dy + dz * dz) - pk.body_radius[a] - pk.body_radius[b]


# ---------------------------------------------------------------------------
# Closest point of a simplex to the origin
# ---------------------------------------------------------------------------


@njit(**_NBK)
def _seg(ax, ay, az, bx, by, bz):
    """Closest point to the origin on segment ab: (mask, la, lb, vx, vy, vz)."""
    ux, uy, uz = bx - ax, by - ay, bz - az
    t = -(ax * ux + ay * uy + az * uz)
    if t <= 0.0:
        return 1, 1.0, 0.0, ax, ay, az
    den = ux * ux + uy * uy + uz * uz
    if t >= den:
        return 2, 0.0, 1.0, bx, by, bz
    t = t / den
    return 3, 1.0 - t, t, ax + t * ux, ay + t * uy, az + t * uz


@njit(**_NBK)
def _tri(ax, ay, az, bx, by, bz, cx, cy, cz):
    """Closest point to the origin on triangle abc: (mask, la, lb, lc, vx, vy, vz).

    Voronoi-region tests (vertex, edge, face); a degenerate (zero-area)
    triangle falls back to the best of its three edges.
    """
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    d1 = -(abx * ax + aby * ay + abz * az)
    d2 = -(acx * ax + acy * ay + acz * az)
    if d1 <= 0.0 and d2 <= 0.0:
        return 1, 1.0, 0.0, 0.0, ax, ay, az
    d3 = -(abx * bx + aby * by + abz * bz)
    d4 = -(acx * bx + acy * by + acz * bz)
    if d3 >= 0.0 and d4 <= d3:
        return 2, 0.0, 1.0, 0.0, bx, by, bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        return 3, 1.0 - t, t, 0.0, ax + t * abx, ay + t * aby, az + t * abz
    d5 = -(abx * cx + aby * cy + abz * cz)
    d6 = -(acx * cx + acy * cy + acz * cz)
    if d6 >= 0.0 and d5 <= d6:
        return 4, 0.0, 0.0, 1.0, cx, cy, cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        return 5, 1.0 - t, 0.0, t, ax + t * acx, ay + t * acy, az + t * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 6, 0.0, 1.0 - t, t, bx + t * (cx - bx), by + t * (cy - by), bz + t * (cz - bz)
    nx = aby * acz - abz * acy
    ny = abz * acx - abx * acz
    nz = abx * acy - aby * acx
    nn = nx * nx + ny * ny + nz * nz
    den = va + vb + vc
    scale = (abx * abx + aby * aby + abz * abz) * (acx * acx + acy * acy + acz * acz)
    if nn <= 1e-24 * scale or den <= 0.0:
        # degenerate: best edge
        m1, l1a, l1b, v1x, v1y, v1z = _seg(ax, ay, az, bx, by, bz)
        m2, l2a, l2c, v2x, v2y, v2z = _seg(ax, ay, az, cx, cy, cz)
        m3, l3b, l3c, v3x, v3y, v3z = _seg(bx, by, bz, cx, cy, cz)
        q1 = v1x * v1x + v1y * v1y + v1z * v1z
        q2 = v2x * v2x + v2y * v2y + v2z * v2z
        q3 = v3x * v3x + v3y * v3y + v3z * v3z
        if q1 <= q2 and q1 <= q3:
            return m1, l1a, l1b, 0.0, v1x, v1y, v1z
        if q2 <= q3:
            mm = (m2 & 1) | ((m2 & 2) << 1)
            return mm, l2a, 0.0, l2c, v2x, v2y, v2z
        return m3 << 1, 0.0, l3b, l3c, v3x, v3y, v3z
    lb = vb / den
    lc = vc / den
    t = (nx * ax + ny * ay + nz * az) / nn
    return 7, 1.0 - lb - lc, lb, lc, nx * t, ny * t, nz * t


@njit(**_NBK)
def _tet_face(ws, i, j, k, o, best, res):
    """Test face (i, j, k) of the tetrahedron against the origin (opposite vertex o).

    Updates ``res`` (mask over global indices, lambdas, v) when the origin is
    outside the face and the face point is closer than ``best``. Returns
    (outside, best).
    """
    ax, ay, az = ws[3 * i], ws[3 * i + 1], ws[3 * i + 2]
    bx, by, bz = ws[3 * j], ws[3 * j + 1], ws[3 * j + 2]
    cx, cy, cz = ws[3 * k], ws[3 * k + 1], ws[3 * k + 2]
    ox, oy, oz = ws[3 * o], ws[3 * o + 1], ws[3 * o + 2]
    ux, uy, uz = bx - ax, by - ay, bz - az
    wx, wy, wz = cx - ax, cy - ay, cz - az
    nx = uy * wz - uz * wy
    ny = uz * wx - ux * wz
    nz = ux * wy - uy * wx
    sp = -(nx * ax + ny * ay + nz * az)
    sd = nx * (ox - ax) + ny * (oy - ay) + nz * (oz - az)
    nn = nx * nx + ny * ny + nz * nz
    ll = (ox - ax) ** 2 + (oy - ay) ** 2 + (oz - az) ** 2
    degenerate = sd * sd <= 1e-20 * nn * ll
    if not (degenerate or sp * sd < 0.0):
        return False, best
    m, la, lb, lc, vx, vy, vz = _tri(ax, ay, az, bx, by, bz, cx, cy, cz)
    q = vx * vx + vy * vy + vz * vz
    if q < best:
        best = q
        mm = 0
        for i4 in range(4):
            res[i4] = 0.0
        if m & 1:
            mm |= 1 << i
            res[i] = la
        if m & 2:
            mm |= 1 << j
            res[j] = lb
        if m & 4:
            mm |= 1 << k
            res[k] = lc
        res[4] = mm
        res[5], res[6], res[7] = vx, vy, vz
    return True, best


@njit(**_NBK)
def _reduce(ws, n):
    """Closest point of the simplex ws[0:3n] to the origin; keep its support set.

    Returns (n_new, vx, vy, vz, inside). Lambdas go to ws[36:36+n_new] and
    the simplex (W, SA, SB) is compacted in place.
    """
    if n == 1:
        ws[36] = 1.0
        return 1, ws[0], ws[1], ws[2], False
    lam0 = lam1 = lam2 = lam3 = 0.0
    if n == 2:
        m, lam0, lam1, vx, vy, vz = _seg(ws[0], ws[1], ws[2], ws[3], ws[4], ws[5])
    elif n == 3:
        m, lam0, lam1, lam2, vx, vy, vz = _tri(
            ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], ws[6], ws[7], ws[8]
        )
    else:
        res = ws[52:60]
        best = np.inf
        any_out = False
        o, best = _tet_face(ws, 0, 1, 2, 3, best, res)
        any_out |= o
        o, best = _tet_face(ws, 0, 3, 1, 2, best, res)
        any_out |= o
        o, best = _tet_face(ws, 0, 2, 3, 1, best, res)
        any_out |= o
        o, best = _tet_face(ws, 1, 3, 2, 0, best, res)
        any_out |= o
        if not any_out:
            return 4, 0.0, 0.0, 0.0, True
        m = int(res[4])
        lam0, lam1, lam2, lam3 = res[0], res[1], res[2], res[3]
        vx, vy, vz = res[5], res[6], res[7]
    lams = (lam0, lam1, lam2, lam3)
    k = 0
    for i in range(n):
        if m & (1 << i):
            if k != i:
                for c in range(3):
                    ws[3 * k + c] = ws[3 * i + c]
                    ws[12 + 3 * k + c] = ws[12 + 3 * i + c]
                    ws[24 + 3 * k + c] = ws[24 + 3 * i + c]
            ws[36 + k] = lams[i]
            k += 1
    return k, vx, vy, vz, False


# ---------------------------------------------------------------------------
# GJK
# ---------------------------------------------------------------------------


@njit(**_NBKI)
def _sup_ci(pk, a, TA, b, TB, dx, dy, dz):
    """Support of A in d and of B in -d (the Minkowski difference's support, split), inlined."""
    pax, pay, paz = _gjk_support(pk, a, TA, dx, dy, dz)
    pbx, pby, pbz = _gjk_support(pk, b, TB, -dx, -dy, -dz)
    return pax, pay, paz, pbx, pby, pbz


@njit(**_NBKI)
def _gjk_support(pk, b, T, dx, dy, dz):
    """:func:`_body_support` for GJK's loop: a body of one hull or one box inline, others through a call.

    (Inlining the general body support here made the first-run compilation
    ~1.35x longer.)
    """
    s = pk.body_elem_start[b]
    kind = pk.elem_kind[s]
    if pk.body_elem_start[b + 1] - s != 1 or (kind != _POINTS and kind != _BOX):
        return _body_support_call(pk, b, T, dx, dy, dz, False)
    bx, by, bz = _dir_to_child(T, dx, dy, dz)
    if kind == _POINTS:  # in the body frame already
        px, py, pz = _points_support(pk, s, bx, by, bz, False)
    else:
        ET = pk.elem_T[s]
        ex, ey, ez = _dir_to_child(ET, bx, by, bz)
        qx, qy, qz = _box_corner(pk.elem_params[s], ex, ey, ez)
        px, py, pz = _to_parent(ET, qx, qy, qz)
    return _to_parent(T, px, py, pz)


@njit(**_NBK)
def _sup_c(pk, a, TA, b, TB, dx, dy, dz):
    """:func:`_sup_ci` through calls, for EPA and the witness fix-up (rare: compile time matters more)."""
    pax, pay, paz = _body_support_call(pk, a, TA, dx, dy, dz, False)
    pbx, pby, pbz = _body_support_call(pk, b, TB, -dx, -dy, -dz, False)
    return pax, pay, paz, pbx, pby, pbz


@njit(**_NBK)
def _gjk(pk, a, TA, b, TB, below, thr, ws):
    """GJK on the cores of bodies a and b (Minkowski difference C = A - B).

    Returns _ABOVE as soon as the lower bound exceeds ``thr`` (``np.inf``
    disables it) and _BELOW as soon as the distance is proven <= ``below``
    (< 0 disables it: a distance query; intersect passes below = thr).
    ``below`` is a float rather than a mode flag so that the one compiled
    GJK serves both queries (an int literal would compile it twice).
    Returns (status, value, n_simplex): for _SEPARATED value is the core
    distance and ws[40:46] the core witnesses; for _OVERLAP the simplex in
    ws is the input of EPA; for _ABOVE value is the lower bound.
    """
    ax, ay, az = _world_center(pk, a, TA)
    bx, by, bz = _world_center(pk, b, TB)
    vx, vy, vz = ax - bx, ay - by, az - bz
    if vx * vx + vy * vy + vz * vz < 1e-30:
        vx, vy, vz = 1.0, 0.0, 0.0
    n = 0
    best_vv = np.inf
    for _ in range(GJK_MAX_ITER):
        pax, pay, paz, pbx, pby, pbz = _sup_ci(pk, a, TA, b, TB, -vx, -vy, -vz)
        wx, wy, wz = pax - pbx, pay - pby, paz - pbz
        if n > 0:
            vv = vx * vx + vy * vy + vz * vz
            vw = vx * wx + vy * wy + vz * wz
            vn = math.sqrt(vv)
            if vw > thr * vn:
                # the lower bound vw/|v| of the (signed) distance exceeds thr
                return _ABOVE, vw / vn, n
            if vv - vw <= vn * (GJK_EPS_ABS + GJK_EPS_REL * vn):
                break
            dup = False
            for i in range(n):
                dx = wx - ws[3 * i]
                dy = wy - ws[3 * i + 1]
                dz = wz - ws[3 * i + 2]
                if dx * dx + dy * dy + dz * dz <= 1e-30:
                    dup = True
            if dup:
                break
        ws[3 * n], ws[3 * n + 1], ws[3 * n + 2] = wx, wy, wz
        ws[12 + 3 * n], ws[13 + 3 * n], ws[14 + 3 * n] = pax, pay, paz
        ws[24 + 3 * n], ws[25 + 3 * n], ws[26 + 3 * n] = pbx, pby, pbz
        n += 1
        n, nvx, nvy, nvz, inside = _reduce(ws, n)
        if inside:
            return _OVERLAP, 0.0, n
        nvv = nvx * nvx + nvy * nvy + nvz * nvz
        if nvv >= best_vv:
            break  # no progress: numerical floor reached
        best_vv = nvv
        vx, vy, vz = nvx, nvy, nvz
        qax = qay = qaz = qbx = qby = qbz = 0.0
        for i in range(n):
            lam = ws[36 + i]
            qax += lam * ws[12 + 3 * i]
            qay += lam * ws[13 + 3 * i]
            qaz += lam * ws[14 + 3 * i]
            qbx += lam * ws[24 + 3 * i]
            qby += lam * ws[25 + 3 * i]
            qbz += lam * ws[26 + 3 * i]
        ws[40], ws[41], ws[42] = qax, qay, qaz
        ws[43], ws[44], ws[45] = qbx, qby, qbz
        if below >= 0.0 and nvv <= below * below:
            return _BELOW, math.sqrt(nvv), n
        if nvv <= GJK_ZERO * GJK_ZERO:
            return _OVERLAP, 0.0, n
    return _SEPARATED, math.sqrt(best_vv), n


# ---------------------------------------------------------------------------
# EPA
# ---------------------------------------------------------------------------


@njit(**_NBK)
def _epa_add(V, VA, VB, i, pax, pay, paz, pbx, pby, pbz):
    VA[i, 0], VA[i, 1], VA[i, 2] = pax, pay, paz
    VB[i, 0], VB[i, 1], VB[i, 2] = pbx, pby, pbz
    V[i, 0], V[i, 1], V[i, 2] = pax - pbx, pay - pby, paz - pbz


@njit(**_NBK)
def _epa_face(V, F, FN, FD, f, i, j, k):
    F[f, 0], F[f, 1], F[f, 2] = i, j, k
    ux, uy, uz = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
    wx, wy, wz = V[k, 0] - V[i, 0], V[k, 1] - V[i, 1], V[k, 2] - V[i, 2]
    nx = uy * wz - uz * wy
    ny = uz * wx - ux * wz
    nz = ux * wy - uy * wx
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nn <= 1e-300:
        FN[f, 0] = FN[f, 1] = FN[f, 2] = 0.0
        FD[f] = np.inf
        return
    nx, ny, nz = nx / nn, ny / nn, nz / nn
    FN[f, 0], FN[f, 1], FN[f, 2] = nx, ny, nz
    d = nx * V[i, 0] + ny * V[i, 1] + nz * V[i, 2]
    FD[f] = max(0.0, d)


@njit(**_NBK)
def _epa_face_oriented(V, F, FN, FD, f, i, j, k, cx, cy, cz):
    _epa_face(V, F, FN, FD, f, i, j, k)
    s = FN[f, 0] * (V[i, 0] - cx) + FN[f, 1] * (V[i, 1] - cy) + FN[f, 2] * (V[i, 2] - cz)
    if s < 0.0:
        _epa_face(V, F, FN, FD, f, i, k, j)


@njit(**_NBK)
def _epa(pk, a, TA, b, TB, ws, nsimp):
    """Penetration of the cores: (depth >= 0, n_f (3), pA (3), pB (3)).

    n_f is the outward normal of C = A - B at its boundary point closest to
    the origin (A must move by -depth * n_f to separate). When C is flat the
    depth is 0 and the GJK witnesses are returned.
    """
    V = ws[_EPA_V:_EPA_VA].reshape((EPA_MAX_VERTICES, 3))
    VA = ws[_EPA_VA:_EPA_VB].reshape((EPA_MAX_VERTICES, 3))
    VB = ws[_EPA_VB:_EPA_F].reshape((EPA_MAX_VERTICES, 3))
    for i in range(nsimp):
        _epa_add(
            V, VA, VB, i,
            ws[12 + 3 * i], ws[13 + 3 * i], ws[14 + 3 * i],
            ws[24 + 3 * i], ws[25 + 3 * i], ws[26 + 3 * i],
        )
    gax, gay, gaz, gbx, gby, gbz = ws[40], ws[41], ws[42], ws[43], ws[44], ws[45]
    if nsimp == 1 or nsimp == 4:
        # GJK witnesses of an enclosing tetrahedron were never written: use vertex 0
        gax, gay, gaz = VA[0, 0], VA[0, 1], VA[0, 2]
        gbx, gby, gbz = VB[0, 0], VB[0, 1], VB[0, 2]
    nv = nsimp
    if nv == 1:
        found = False
        for k in range(6):
            s = 1.0 if k % 2 == 0 else -1.0
            dx = s if k // 2 == 0 else 0.0
            dy = s if k // 2 == 1 else 0.0
            dz = s if k // 2 == 2 else 0.0
            pax, pay, paz, pbx, pby, pbz = _sup_c(pk, a, TA, b, TB, dx, dy, dz)
            ex = pax - pbx - V[0, 0]
            ey = pay - pby - V[0, 1]
            ez = paz - pbz - V[0, 2]
            if ex * ex + ey * ey + ez * ez > EPA_DEGEN * EPA_DEGEN:
                _epa_add(V, VA, VB, 1, pax, pay, paz, pbx, pby, pbz)
                found = True
                break
        if not found:
            return 0.0, 0.0, 0.0, 1.0, gax, gay, gaz, gbx, gby, gbz
        nv = 2
    if nv == 2:
        lx, ly, lz = V[1, 0] - V[0, 0], V[1, 1] - V[0, 1], V[1, 2] - V[0, 2]
        ln = math.sqrt(lx * lx + ly * ly + lz * lz)
        lx, ly, lz = lx / ln, ly / ln, lz / ln
        if abs(lx) < 0.57735:
            ux, uy, uz = 0.0, lz, -ly  # l x e_x
        else:
            ux, uy, uz = -lz, 0.0, lx  # e_y x l
        un = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / un, uy / un, uz / un
        u2x = ly * uz - lz * uy
        u2y = lz * ux - lx * uz
        u2z = lx * uy - ly * ux
        found = False
        for k in range(6):
            ang = k * (math.pi / 3.0)
            c, s = math.cos(ang), math.sin(ang)
            dx, dy, dz = c * ux + s * u2x, c * uy + s * u2y, c * uz + s * u2z
            pax, pay, paz, pbx, pby, pbz = _sup_c(pk, a, TA, b, TB, dx, dy, dz)
            ex = pax - pbx - V[0, 0]
            ey = pay - pby - V[0, 1]
            ez = paz - pbz - V[0, 2]
            t = ex * lx + ey * ly + ez * lz
            ex, ey, ez = ex - t * lx, ey - t * ly, ez - t * lz
            if ex * ex + ey * ey + ez * ez > EPA_DEGEN * EPA_DEGEN:
                _epa_add(V, VA, VB, 2, pax, pay, paz, pbx, pby, pbz)
                found = True
                break
        if not found:
            return 0.0, ux, uy, uz, gax, gay, gaz, gbx, gby, gbz
        nv = 3
    F = ws[_EPA_F:_EPA_FN].reshape((EPA_MAX_FACES, 3))
    FN = ws[_EPA_FN:_EPA_FD].reshape((EPA_MAX_FACES, 3))
    FD = ws[_EPA_FD:_EPA_VIS]
    if nv == 3:
        ux, uy, uz = V[1, 0] - V[0, 0], V[1, 1] - V[0, 1], V[1, 2] - V[0, 2]
        wx, wy, wz = V[2, 0] - V[0, 0], V[2, 1] - V[0, 1], V[2, 2] - V[0, 2]
        nx = uy * wz - uz * wy
        ny = uz * wx - ux * wz
        nz = ux * wy - uy * wx
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / nn, ny / nn, nz / nn
        pax, pay, paz, pbx, pby, pbz = _sup_c(pk, a, TA, b, TB, nx, ny, nz)
        offp = nx * (pax - pbx - V[0, 0]) + ny * (pay - pby - V[0, 1]) + nz * (paz - pbz - V[0, 2])
        qax, qay, qaz, qbx, qby, qbz = _sup_c(pk, a, TA, b, TB, -nx, -ny, -nz)
        offm = -(nx * (qax - qbx - V[0, 0]) + ny * (qay - qby - V[0, 1]) + nz * (qaz - qbz - V[0, 2]))
        if offp <= EPA_DEGEN:
            return 0.0, nx, ny, nz, gax, gay, gaz, gbx, gby, gbz
        if offm <= EPA_DEGEN:
            return 0.0, -nx, -ny, -nz, gax, gay, gaz, gbx, gby, gbz
        _epa_add(V, VA, VB, 3, pax, pay, paz, pbx, pby, pbz)
        _epa_add(V, VA, VB, 4, qax, qay, qaz, qbx, qby, qbz)
        nv = 5
        cx = (V[0, 0] + V[1, 0] + V[2, 0] + V[3, 0] + V[4, 0]) / 5.0
        cy = (V[0, 1] + V[1, 1] + V[2, 1] + V[3, 1] + V[4, 1]) / 5.0
        cz = (V[0, 2] + V[1, 2] + V[2, 2] + V[3, 2] + V[4, 2]) / 5.0
        _epa_face_oriented(V, F, FN, FD, 0, 0, 1, 3, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 1, 1, 2, 3, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 2, 2, 0, 3, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 3, 0, 1, 4, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 4, 1, 2, 4, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 5, 2, 0, 4, cx, cy, cz)
        nf = 6
    else:
        cx = 0.25 * (V[0, 0] + V[1, 0] + V[2, 0] + V[3, 0])
        cy = 0.25 * (V[0, 1] + V[1, 1] + V[2, 1] + V[3, 1])
        cz = 0.25 * (V[0, 2] + V[1, 2] + V[2, 2] + V[3, 2])
        _epa_face_oriented(V, F, FN, FD, 0, 0, 1, 2, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 1, 0, 1, 3, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 2, 0, 2, 3, cx, cy, cz)
        _epa_face_oriented(V, F, FN, FD, 3, 1, 2, 3, cx, cy, cz)
        nf = 4

    vis = ws[_EPA_VIS:_EPA_STACK]
    stack = ws[_EPA_STACK:_EPA_HOR]
    horizon = ws[_EPA_HOR:_EPA_CAND].reshape((3 * EPA_MAX_FACES, 2))
    cand = ws[_EPA_CAND:WS_SIZE]
    # best face so far (the minimum face distance never decreases in exact
    # arithmetic; if rounding makes it drop, the earlier face is kept)
    bd = -1.0
    b0 = b1 = b2 = 0
    bnx = bny = bnz = 0.0
    for _ in range(EPA_MAX_VERTICES):
        f = 0
        for g in range(1, nf):
            if FD[g] < FD[f]:
                f = g
        d = FD[f]
        if d == np.inf or d < bd - 1e-14 * (1.0 + bd):
            break
        bd = d
        b0, b1, b2 = int(F[f, 0]), int(F[f, 1]), int(F[f, 2])
        nx, ny, nz = FN[f, 0], FN[f, 1], FN[f, 2]
        bnx, bny, bnz = nx, ny, nz
        pax, pay, paz, pbx, pby, pbz = _sup_c(pk, a, TA, b, TB, nx, ny, nz)
        wx, wy, wz = pax - pbx, pay - pby, paz - pbz
        gap = wx * nx + wy * ny + wz * nz - d
        if gap <= EPA_EPS_ABS + EPA_EPS_REL * d or nv >= EPA_MAX_VERTICES:
            break
        # faces visible from w: flood fill from f over shared edges, so that
        # the removed region is connected and its boundary a single loop. The
        # faces w is in front of (and f) are listed first: a neighbour found
        # among them is visible, one that is not among them is behind the
        # horizon, so the fill searches this short list, not every face.
        nc = 0
        for g in range(nf):
            vis[g] = 0.0
            j0 = int(F[g, 0])
            sv = FN[g, 0] * (wx - V[j0, 0]) + FN[g, 1] * (wy - V[j0, 1]) + FN[g, 2] * (wz - V[j0, 2])
            if sv > 0.0 or g == f:
                cand[nc] = g
                nc += 1
        vis[f] = 1.0
        stack[0] = f
        top = 1
        nh = 0
        while top > 0:
            top -= 1
            g = int(stack[top])
            for q in range(3):
                i0 = int(F[g, q])
                i1 = int(F[g, (q + 1) % 3])
                # neighbour across edge (i0, i1) holds the edge (i1, i0)
                h = -1
                for c in range(nc):
                    g2 = int(cand[c])
                    if (
                        (F[g2, 0] == i1 and F[g2, 1] == i0)
                        or (F[g2, 1] == i1 and F[g2, 2] == i0)
                        or (F[g2, 2] == i1 and F[g2, 0] == i0)
                    ):
                        h = g2
                        break
                if h >= 0 and vis[h] != 0.0:
                    continue
                if h >= 0:
                    vis[h] = 1.0
                    stack[top] = h
                    top += 1
                    continue
                horizon[nh, 0], horizon[nh, 1] = i0, i1
                nh += 1
        # compact the surviving faces
        k = 0
        for g in range(nf):
            if vis[g] == 0.0:
                if k != g:
                    F[k, 0], F[k, 1], F[k, 2] = F[g, 0], F[g, 1], F[g, 2]
                    FN[k, 0], FN[k, 1], FN[k, 2] = FN[g, 0], FN[g, 1], FN[g, 2]
                    FD[k] = FD[g]
                k += 1
        if k + nh > EPA_MAX_FACES:
            break
        _epa_add(V, VA, VB, nv, pax, pay, paz, pbx, pby, pbz)
        for q in range(nh):
            _epa_face(V, F, FN, FD, k + q, int(horizon[q, 0]), int(horizon[q, 1]), nv)
        nv += 1
        nf = k + nh
        if nf == 0:
            break
    if bd < 0.0:
        return 0.0, 0.0, 0.0, 1.0, gax, gay, gaz, gbx, gby, gbz
    d = bd
    nx, ny, nz = bnx, bny, bnz
    i0, i1, i2 = b0, b1, b2
    # barycentric coordinates of d*n in the best face
    px, py, pz = d * nx, d * ny, d * nz
    e0x, e0y, e0z = V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]
    e1x, e1y, e1z = V[i2, 0] - V[i0, 0], V[i2, 1] - V[i0, 1], V[i2, 2] - V[i0, 2]
    e2x, e2y, e2z = px - V[i0, 0], py - V[i0, 1], pz - V[i0, 2]
    d00 = e0x * e0x + e0y * e0y + e0z * e0z
    d01 = e0x * e1x + e0y * e1y + e0z * e1z
    d11 = e1x * e1x + e1y * e1y + e1z * e1z
    d20 = e2x * e0x + e2y * e0y + e2z * e0z
    d21 = e2x * e1x + e2y * e1y + e2z * e1z
    den = d00 * d11 - d01 * d01
    if den > 0.0:
        lv = (d11 * d20 - d01 * d21) / den
        lw = (d00 * d21 - d01 * d20) / den
    else:
        lv = lw = 1.0 / 3.0
    lu = 1.0 - lv - lw
    qax = lu * VA[i0, 0] + lv * VA[i1, 0] + lw * VA[i2, 0]
    qay = lu * VA[i0, 1] + lv * VA[i1, 1] + lw * VA[i2, 1]
    qaz = lu * VA[i0, 2] + lv * VA[i1, 2] + lw * VA[i2, 2]
    qbx = lu * VB[i0, 0] + lv * VB[i1, 0] + lw * VB[i2, 0]
    qby = lu * VB[i0, 1] + lv * VB[i1, 1] + lw * VB[i2, 1]
    qbz = lu * VB[i0, 2] + lv * VB[i1, 2] + lw * VB[i2, 2]
    return d, nx, ny, nz, qax, qay, qaz, qbx, qby, qbz


# ---------------------------------------------------------------------------
# Pair queries
# ---------------------------------------------------------------------------


@njit(**_NBK)
def _intersect(pk, a, TA, b, TB, margin, ws):
    thr = margin + CONTACT_TOL + pk.body_core_radius[a] + pk.body_core_radius[b]
    status, val, _n = _gjk(pk, a, TA, b, TB, thr, thr, ws)
    if status == _ABOVE:
        return False
    if status == _SEPARATED:
        return val <= thr
    return True


@njit(**_NBK)
def _distance(pk, a, TA, b, TB, signed, cutoff, ws):
    """(status, d, pA xyz, pB xyz). status _ABOVE: d > cutoff (d is a lower bound)."""
    return _distance_inline(pk, a, TA, b, TB, signed, cutoff, ws)


@njit(**_NBKI)
def _distance_inline(pk, a, TA, b, TB, signed, cutoff, ws):
    """:func:`_distance` inlined, for the all-pairs loop: a call passes the ~100 words of ``pk``
    (~7% of an all-pairs query); inlining it at every call site made compiling ~1.3x longer."""
    ra = pk.body_core_radius[a]
    rb = pk.body_core_radius[b]
    status, val, n = _gjk(pk, a, TA, b, TB, -1.0, cutoff + ra + rb, ws)
    if status == _ABOVE:
        return _ABOVE, val - ra - rb, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if status == _SEPARATED:
        pax, pay, paz = ws[40], ws[41], ws[42]
        pbx, pby, pbz = ws[43], ws[44], ws[45]
        if ra + rb > 0.0:
            dx, dy, dz = pax - pbx, pay - pby, paz - pbz
            dn = math.sqrt(dx * dx + dy * dy + dz * dz)
            if dn > 0.0:
                dx, dy, dz = dx / dn, dy / dn, dz / dn
            pax, pay, paz = pax - ra * dx, pay - ra * dy, paz - ra * dz
            pbx, pby, pbz = pbx + rb * dx, pby + rb * dy, pbz + rb * dz
        return _SEPARATED, val - ra - rb, pax, pay, paz, pbx, pby, pbz
    if n == 1 or n == 4:
        ws[40], ws[41], ws[42] = ws[12], ws[13], ws[14]
        ws[43], ws[44], ws[45] = ws[24], ws[25], ws[26]
    if not signed:
        return _OVERLAP, 0.0, ws[40], ws[41], ws[42], ws[43], ws[44], ws[45]
    depth, nx, ny, nz, pax, pay, paz, pbx, pby, pbz = _epa(pk, a, TA, b, TB, ws, n)
    # EPA's barycentric witnesses may sit below a curved surface (a chord of
    # support points); put them on the surfaces: a witness that is not in its
    # body's support plane is replaced by the support point, and the other
    # one follows at the penetration vector.
    sax, say, saz, sbx, sby, sbz = _sup_c(pk, a, TA, b, TB, nx, ny, nz)
    ea = nx * (sax - pax) + ny * (say - pay) + nz * (saz - paz)
    eb = -(nx * (sbx - pbx) + ny * (sby - pby) + nz * (sbz - pbz))
    wtol = 1e-10 + 1e-8 * depth
    if ea > wtol and eb > wtol:
        pax, pay, paz, pbx, pby, pbz = sax, say, saz, sbx, sby, sbz
    elif ea > wtol:
        pax, pay, paz = sax, say, saz
        pbx, pby, pbz = sax - depth * nx, say - depth * ny, saz - depth * nz
    elif eb > wtol:
        pbx, pby, pbz = sbx, sby, sbz
        pax, pay, paz = sbx + depth * nx, sby + depth * ny, sbz + depth * nz
    # n_BA = -n_f; pA = pA_core - ra n_BA, pB = pB_core + rb n_BA
    pax, pay, paz = pax + ra * nx, pay + ra * ny, paz + ra * nz
    pbx, pby, pbz = pbx - rb * nx, pby - rb * ny, pbz - rb * nz
    return _OVERLAP, -depth - ra - rb, pax, pay, paz, pbx, pby, pbz


def make_workspace() -> np.ndarray:
    """Scratch array ``ws`` for the single-pair ``*_nb`` functions."""
    return np.zeros(WS_SIZE)


@njit(**_NB)
def intersect_nb(pk, a, TA, b, TB, margin, ws):
    """True iff distance(a, b) <= margin + CONTACT_TOL (margin >= 0)."""
    return _intersect(pk, a, TA, b, TB, margin, ws)


@njit(**_NB)
def gjk_distance_nb(pk, a, TA, b, TB, ws):
    """(d >= 0, pA (3,), pB (3,)): distance, 0 with some common point when overlapping."""
    d, pA, pB = _distance_arrays(pk, a, TA, b, TB, False, ws)
    return max(d, 0.0), pA, pB


@njit(**_NB)
def signed_distance_nb(pk, a, TA, b, TB, ws):
    """(d, pA (3,), pB (3,)): signed distance (d < 0: penetration depth -d)."""
    return _distance_arrays(pk, a, TA, b, TB, True, ws)


@njit(**_NB)
def _distance_arrays(pk, a, TA, b, TB, signed, ws):
    _st, d, pax, pay, paz, pbx, pby, pbz = _distance(pk, a, TA, b, TB, signed, np.inf, ws)
    pA = np.empty(3)
    pB = np.empty(3)
    pA[0], pA[1], pA[2] = pax, pay, paz
    pB[0], pB[1], pB[2] = pbx, pby, pbz
    return d, pA, pB


# ---------------------------------------------------------------------------
# Batch drivers
# ---------------------------------------------------------------------------


@njit(**_NB)
def all_distances_batch_nb(pk, T, pairs):
    """Signed distance of every pair: d (N, P), pA (N, P, 3), pB (N, P, 3)."""
    N = T.shape[0]
    P = pairs.shape[0]
    d = np.empty((N, P))
    pa = np.empty((N, P, 3))
    pb = np.empty((N, P, 3))
    ws = np.zeros(WS_SIZE)
    for n in range(N):
        for p in range(P):
            a = pairs[p, 0]
            b = pairs[p, 1]
            _st, dd, pax, pay, paz, pbx, pby, pbz = _distance(
                pk, a, T[n, a], b, T[n, b], True, np.inf, ws
            )
            d[n, p] = dd
            pa[n, p, 0], pa[n, p, 1], pa[n, p, 2] = pax, pay, paz
            pb[n, p, 0], pb[n, p, 1], pb[n, p, 2] = pbx, pby, pbz
    return d, pa, pb


# ---------------------------------------------------------------------------
# Python wrappers (validation at the boundary)
# ---------------------------------------------------------------------------


def _check_body(packed: PackedBodies, b, name):
    if not (0 <= int(b) < packed.n_bodies):
        raise ShapeError(f"{name}={b} is not a body index (0..{packed.n_bodies - 1})")
    return int(b)


def _check_pose(T, name):
    T = np.ascontiguousarray(T, dtype=np.float64)
    if T.shape not in ((4, 4), (3, 4)):
        raise ShapeError(f"{name} must have shape (4, 4) or (3, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ShapeError(f"{name} has non-finite entries")
    return T


def _check_margin(margin):
    m = float(margin)
    if not (np.isfinite(m) and m >= 0.0):
        raise ParameterError(f"margin must be finite and >= 0 [m], got {margin!r}")
    return m


def _check_batch(packed: PackedBodies, T, pairs):
    T = np.ascontiguousarray(T, dtype=np.float64)
    if T.ndim != 4 or T.shape[1] != packed.n_bodies or T.shape[2:] not in ((4, 4), (3, 4)):
        raise ShapeError(
            f"T must have shape (N, {packed.n_bodies}, 4, 4) (N configurations, one pose per "
            f"body), got {T.shape}"
        )
    if not np.all(np.isfinite(T)):
        raise ShapeError("T has non-finite entries")
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    if pairs.size and (pairs.min() < 0 or pairs.max() >= packed.n_bodies):
        raise ShapeError(f"pairs index bodies outside 0..{packed.n_bodies - 1}")
    return T, pairs


def support(packed: PackedBodies, body: int, direction, T_world_body) -> np.ndarray:
    """(3,) world support point of ``body`` at pose ``T_world_body`` in ``direction`` (3,)."""
    b = _check_body(packed, body, "body")
    T = _check_pose(T_world_body, "T_world_body")
    d = np.ascontiguousarray(direction, dtype=np.float64).reshape(3)
    return support_nb(packed.arrays, b, d, T)


def gjk_distance(packed: PackedBodies, a: int, T_a, b: int, T_b):
    """(distance >= 0 [m], pA (3,), pB (3,)) between bodies a and b at world poses."""
    a, b = _check_body(packed, a, "a"), _check_body(packed, b, "b")
    ws = make_workspace()
    return gjk_distance_nb(packed.arrays, a, _check_pose(T_a, "T_a"), b, _check_pose(T_b, "T_b"), ws)


def signed_distance(packed: PackedBodies, a: int, T_a, b: int, T_b):
    """(d [m], pA (3,), pB (3,)): signed distance; d < 0 is minus the penetration depth."""
    a, b = _check_body(packed, a, "a"), _check_body(packed, b, "b")
    ws = make_workspace()
    return signed_distance_nb(
        packed.arrays, a, _check_pose(T_a, "T_a"), b, _check_pose(T_b, "T_b"), ws
    )


def intersect(packed: PackedBodies, a: int, T_a, b: int, T_b, margin: float = 0.0) -> bool:
    """True iff distance(a, b) <= margin + CONTACT_TOL."""
    a, b = _check_body(packed, a, "a"), _check_body(packed, b, "b")
    ws = make_workspace()
    return bool(
        intersect_nb(
            packed.arrays, a, _check_pose(T_a, "T_a"), b, _check_pose(T_b, "T_b"),
            _check_margin(margin), ws,
        )
    )


def all_distances_batch(packed: PackedBodies, T, pairs):
    """(d (N, P), pA (N, P, 3), pB (N, P, 3)): signed distance of every pair."""
    T, pairs = _check_batch(packed, T, pairs)
    return all_distances_batch_nb(packed.arrays, T, pairs)


