"""Fused batch drivers: forward kinematics + broad phase + GJK per configuration.

One compiled loop per query: for each configuration the link poses are
computed (sin/cos vectorised over a chunk of configurations), the poses of
the moving bodies copied into a per-thread (B, 4, 4) buffer that already
holds the static bodies' poses, and the pairs tested. Nothing of shape
(N, B, 4, 4) is ever built.

Bodies ``0 .. Bm-1`` are *moving* (body ``b`` rigidly attached to link
``body_link[b]``); bodies ``Bm .. B-1`` are *static* with pose ``static_T``.
Pairs are split once (:func:`make_plan`) into

* ``dyn``: pair indices whose bounds change with the configuration and that
  are not (moving, static) pairs (self pairs, and static-static pairs);
* a CSR list per moving body of its active (static body, pair index) entries.
  Static bounding spheres are precomputed in the world frame; testing them
  is a tight loop over contiguous arrays, so added obstacles far from the
  robot cost one sphere test per (moving body, obstacle).

The hot functions are compiled without NRT (``_nrt=False``, like the core of
:mod:`fieldplan.kernels`): array arguments, tuple members and views cost no
reference counting. Allocation happens only in the outer drivers.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from .kernels import _ABOVE, CONTACT_TOL, WS_SIZE, _distance, _intersect, make_workspace, support_nb
from .kinematics import _SINCOS_MAX, JOINT_PRISMATIC, JOINT_REVOLUTE, sincos_poly

__all__ = [
    "BatchPlan",
    "all_distances",
    "any_collision",
    "make_plan",
    "min_distance",
    "pair_collisions",
]

#: Configurations whose sin/cos are evaluated together (vectorised).
TRIG_CHUNK = 32

_NB = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
_NBK = dict(_NB, _nrt=False)
_NBP = dict(_NB, parallel=True)


class BatchPlan(NamedTuple):
    """Pair structures of one (bodies, pairs) set; see :func:`make_plan`."""

    body_link: np.ndarray  # (Bm,) int64 link of each moving body
    static_T: np.ndarray  # (Bs, 4, 4) float64 poses of the static bodies
    static_center: np.ndarray  # (Bs, 3) world bounding-sphere centres
    pairs: np.ndarray  # (P, 2) int64 body indices
    dyn: np.ndarray  # (D,) int64 indices into pairs (not moving-static)
    s_x: np.ndarray  # (S,) float64 world x of the sphere centre of static bodies with pairs, sorted
    s_body: np.ndarray  # (S,) int64 their global body index (same order)
    s_start: np.ndarray  # (S+1,) int64 CSR into s_moving / s_pair
    s_moving: np.ndarray  # (K,) int64 moving body of each (moving, static) pair
    s_pair: np.ndarray  # (K,) int64 its pair index
    s_rmax: np.ndarray  # (1,) float64 largest bounding radius of those static bodies
    obb: np.ndarray  # (B, 15) float64 box of each body: R (3x3, columns = axes), centre, half sizes
    #   (body frame for moving bodies, world frame for static bodies)


def make_plan(packed_arrays, body_link, static_T, pairs, obb=None) -> BatchPlan:
    """Split ``pairs`` (P, 2) into the structures the drivers use.

    ``obb``: the bodies' boxes from :func:`body_boxes` (computed when None;
    pass them when several plans share one packing).

    (moving, static) pairs are grouped by static body, the static bodies
    sorted by the world x of their bounding-sphere centre: a query finds the
    obstacles near the robot's bounding box by binary search.
    """
    body_link = np.ascontiguousarray(body_link, dtype=np.int64).reshape(-1)
    static_T = np.ascontiguousarray(static_T, dtype=np.float64).reshape(-1, 4, 4)
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    Bm = len(body_link)
    Bs = static_T.shape[0]
    c = np.asarray(packed_arrays.body_center[Bm:], dtype=np.float64).reshape(-1, 3)
    sc = (np.einsum("bij,bj->bi", static_T[:, :3, :3], c) + static_T[:, :3, 3]).reshape(-1, 3)
    dyn = []
    per_static: list[list[tuple[int, int]]] = [[] for _ in range(Bs)]
    for p, (a, b) in enumerate(pairs):
        if (a < Bm) != (b < Bm):
            m, st = (a, b) if a < Bm else (b, a)
            per_static[st - Bm].append((int(m), p))
        else:
            dyn.append(p)
    used = [i for i in range(Bs) if per_static[i]]
    used.sort(key=lambda i: sc[i, 0])
    start = np.zeros(len(used) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(per_static[i]) for i in used])
    flat = [e for i in used for e in per_static[i]]
    radius = np.asarray(packed_arrays.body_radius, dtype=np.float64)
    rmax = max((float(radius[Bm + i]) for i in used), default=0.0)
    return BatchPlan(
        body_link,
        static_T,
        np.ascontiguousarray(sc),
        pairs,
        np.array(dyn, dtype=np.int64),
        np.array([sc[i, 0] for i in used], dtype=np.float64),
        np.array([Bm + i for i in used], dtype=np.int64),
        start,
        np.array([e[0] for e in flat], dtype=np.int64),
        np.array([e[1] for e in flat], dtype=np.int64),
        np.array([rmax]),
        body_boxes(packed_arrays, Bm, static_T) if obb is None else obb,
    )


def _fibonacci(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + 5.0 ** 0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@njit(**_NB)
def _support_points(pk, b, dirs, warm):
    """(K, 3) body-frame support points of body b in the K directions ``dirs``."""
    out = np.empty((dirs.shape[0], 3))
    eye = np.eye(4)
    for i in range(dirs.shape[0]):
        out[i] = support_nb(pk, b, dirs[i], eye, warm)
    return out


def body_boxes(pk, Bm: int, static_T: np.ndarray) -> np.ndarray:
    """Oriented bounding box of each body (exact extents from the support function).

    Axes: principal axes of support points over many directions, unless the
    body-frame axes give a smaller box. Static bodies' boxes are moved to the world.
    """
    B = pk.body_radius.shape[0]
    out = np.zeros((B, 15))
    dirs = _fibonacci(200)
    eye = np.eye(4)
    _, warm = make_workspace(pk)
    for b in range(B):
        pts = _support_points(pk, b, dirs, warm)
        best = None
        c = pts - pts.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        R_pca = vt.T.copy()
        if np.linalg.det(R_pca) < 0:
            R_pca[:, 2] *= -1
        for R in (np.eye(3), R_pca):
            lo = np.empty(3)
            hi = np.empty(3)
            for k in range(3):
                ax = np.ascontiguousarray(R[:, k])
                hi[k] = support_nb(pk, b, ax, eye, warm) @ ax
                lo[k] = support_nb(pk, b, -ax, eye, warm) @ ax
            half = 0.5 * (hi - lo) + 1e-12
            vol = float(np.prod(half))
            if best is None or vol < best[0]:
                best = (vol, R, R @ (0.5 * (hi + lo)), half)
        _, R, ctr, half = best
        if b >= Bm:
            T = static_T[b - Bm]
            R = T[:3, :3] @ R
            ctr = T[:3, :3] @ ctr + T[:3, 3]
        out[b, 0:9] = R.reshape(-1)
        out[b, 9:12] = ctr
        out[b, 12:15] = half
    return out


@njit(**_NBK)
def _lower(x, v):
    """First index i with x[i] >= v (x sorted)."""
    lo = 0
    hi = x.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if x[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(**_NBK)
def _robot_box(pk, cw, Bm):
    """World AABB of the moving bodies' bounding spheres."""
    rad = pk.body_radius
    x0 = y0 = z0 = np.inf
    x1 = y1 = z1 = -np.inf
    for m in range(Bm):
        r = rad[m]
        x0 = min(x0, cw[m, 0] - r)
        x1 = max(x1, cw[m, 0] + r)
        y0 = min(y0, cw[m, 1] - r)
        y1 = max(y1, cw[m, 1] + r)
        z0 = min(z0, cw[m, 2] - r)
        z1 = max(z1, cw[m, 2] + r)
    return x0, x1, y0, y1, z0, z1


@njit(**_NBK)
def _static_window(pk, plan, cw, Bm, lim):
    """Range [i0, i1) of sorted static bodies whose x slab can be within lim of the robot box."""
    x0, x1, y0, y1, z0, z1 = _robot_box(pk, cw, Bm)
    e = lim + plan.s_rmax[0]
    i0 = _lower(plan.s_x, x0 - e)
    i1 = _lower(plan.s_x, x1 + e)
    while i1 < plan.s_x.shape[0] and plan.s_x[i1] <= x1 + e:
        i1 += 1
    return i0, i1, x0, x1, y0, y1, z0, z1


@njit(**_NBK)
def _box_far(cw, rad, s, x0, x1, y0, y1, z0, z1, lim):
    """True when static sphere s is farther than lim from the box."""
    r = rad[s] + lim
    dx = max(0.0, max(x0 - cw[s, 0], cw[s, 0] - x1))
    dy = max(0.0, max(y0 - cw[s, 1], cw[s, 1] - y1))
    dz = max(0.0, max(z0 - cw[s, 2], cw[s, 2] - z1))
    return dx * dx + dy * dy + dz * dz > r * r


# ---------------------------------------------------------------------------
# Per-configuration setup
# ---------------------------------------------------------------------------




@njit(**_NBK)
def _trig(Qt, n0, n1, kin, C, S):
    """cos/sin (revolute) or joint value (prismatic, in S) of configurations n0..n1; Qt (n_dof, N)."""
    jtype = kin.jtype
    qidx = kin.qidx
    mult = kin.mult
    offset = kin.offset
    for i in range(jtype.shape[0]):
        if jtype[i] == JOINT_REVOLUTE:
            qi = qidx[i]
            m = mult[i]
            o = offset[i]
            for n in range(n0, n1):
                s, c = sincos_poly(m * Qt[qi, n] + o)
                S[i, n - n0] = s
                C[i, n - n0] = c
            for n in range(n0, n1):  # rare: huge angles
                v = m * Qt[qi, n] + o
                if abs(v) >= _SINCOS_MAX:
                    S[i, n - n0] = np.sin(v)
                    C[i, n - n0] = np.cos(v)
        elif jtype[i] == JOINT_PRISMATIC:
            qi = qidx[i]
            m = mult[i]
            o = offset[i]
            for n in range(n0, n1):
                S[i, n - n0] = m * Qt[qi, n] + o


@njit(**_NBK)
def _fk_soa(kin, C, S, nch, Lt, Ls):
    """FK of a chunk of ``nch`` configurations, SIMD over configurations.

    ``C``/``S`` (L, TRIG_CHUNK) revolute cos/sin from :func:`_trig`;
    ``Lt`` (12, TRIG_CHUNK) scratch; ``Ls`` (L, 12, TRIG_CHUNK): rows 0..2 of
    T_world_link, row-major, configuration last.
    """
    order = kin.order
    parent = kin.parent
    TO = kin.T_origin
    axis = kin.axis
    jtype = kin.jtype
    for k in range(order.shape[0]):
        i = order[k]
        o00 = TO[i, 0, 0]
        o01 = TO[i, 0, 1]
        o02 = TO[i, 0, 2]
        o03 = TO[i, 0, 3]
        o10 = TO[i, 1, 0]
        o11 = TO[i, 1, 1]
        o12 = TO[i, 1, 2]
        o13 = TO[i, 1, 3]
        o20 = TO[i, 2, 0]
        o21 = TO[i, 2, 1]
        o22 = TO[i, 2, 2]
        o23 = TO[i, 2, 3]
        jt = jtype[i]
        if jt == JOINT_REVOLUTE:
            ax = axis[i, 0]
            ay = axis[i, 1]
            az = axis[i, 2]
            for n in range(nch):
                c = C[i, n]
                s = S[i, n]
                t = 1.0 - c
                r00 = t * ax * ax + c
                r01 = t * ax * ay - s * az
                r02 = t * ax * az + s * ay
                r10 = t * ax * ay + s * az
                r11 = t * ay * ay + c
                r12 = t * ay * az - s * ax
                r20 = t * ax * az - s * ay
                r21 = t * ay * az + s * ax
                r22 = t * az * az + c
                Lt[0, n] = o00 * r00 + o01 * r10 + o02 * r20
                Lt[1, n] = o00 * r01 + o01 * r11 + o02 * r21
                Lt[2, n] = o00 * r02 + o01 * r12 + o02 * r22
                Lt[3, n] = o03
                Lt[4, n] = o10 * r00 + o11 * r10 + o12 * r20
                Lt[5, n] = o10 * r01 + o11 * r11 + o12 * r21
                Lt[6, n] = o10 * r02 + o11 * r12 + o12 * r22
                Lt[7, n] = o13
                Lt[8, n] = o20 * r00 + o21 * r10 + o22 * r20
                Lt[9, n] = o20 * r01 + o21 * r11 + o22 * r21
                Lt[10, n] = o20 * r02 + o21 * r12 + o22 * r22
                Lt[11, n] = o23
        elif jt == JOINT_PRISMATIC:
            ax = axis[i, 0]
            ay = axis[i, 1]
            az = axis[i, 2]
            for n in range(nch):
                # the joint value is kept in S by _trig for prismatic joints
                v = S[i, n]
                dx = ax * v
                dy = ay * v
                dz = az * v
                Lt[0, n] = o00
                Lt[1, n] = o01
                Lt[2, n] = o02
                Lt[3, n] = o03 + o00 * dx + o01 * dy + o02 * dz
                Lt[4, n] = o10
                Lt[5, n] = o11
                Lt[6, n] = o12
                Lt[7, n] = o13 + o10 * dx + o11 * dy + o12 * dz
                Lt[8, n] = o20
                Lt[9, n] = o21
                Lt[10, n] = o22
                Lt[11, n] = o23 + o20 * dx + o21 * dy + o22 * dz
        else:
            for n in range(nch):
                Lt[0, n] = o00
                Lt[1, n] = o01
                Lt[2, n] = o02
                Lt[3, n] = o03
                Lt[4, n] = o10
                Lt[5, n] = o11
                Lt[6, n] = o12
                Lt[7, n] = o13
                Lt[8, n] = o20
                Lt[9, n] = o21
                Lt[10, n] = o22
                Lt[11, n] = o23
        p = parent[i]
        if p >= 0:
            for r in range(3):
                for n in range(nch):
                    a0 = Ls[p, 4 * r, n]
                    a1 = Ls[p, 4 * r + 1, n]
                    a2 = Ls[p, 4 * r + 2, n]
                    a3 = Ls[p, 4 * r + 3, n]
                    Ls[i, 4 * r, n] = a0 * Lt[0, n] + a1 * Lt[4, n] + a2 * Lt[8, n]
                    Ls[i, 4 * r + 1, n] = a0 * Lt[1, n] + a1 * Lt[5, n] + a2 * Lt[9, n]
                    Ls[i, 4 * r + 2, n] = a0 * Lt[2, n] + a1 * Lt[6, n] + a2 * Lt[10, n]
                    Ls[i, 4 * r + 3, n] = a0 * Lt[3, n] + a1 * Lt[7, n] + a2 * Lt[11, n] + a3
        else:
            for r in range(12):
                for n in range(nch):
                    Ls[i, r, n] = Lt[r, n]


@njit(**_NBK)
def _setup(n, j, kin, C, S, L, pk, plan, Tw, cw, ow):
    """Configuration n (column j of the chunk FK in L) -> moving poses in Tw, centres in cw."""
    bl = plan.body_link
    bc = pk.body_center
    for b in range(bl.shape[0]):
        li = bl[b]
        for r in range(3):
            t0 = L[li, 4 * r, j]
            t1 = L[li, 4 * r + 1, j]
            t2 = L[li, 4 * r + 2, j]
            t3 = L[li, 4 * r + 3, j]
            Tw[b, r, 0] = t0
            Tw[b, r, 1] = t1
            Tw[b, r, 2] = t2
            Tw[b, r, 3] = t3
            cw[b, r] = t0 * bc[b, 0] + t1 * bc[b, 1] + t2 * bc[b, 2] + t3
        ow[b, 15] = -1.0  # world box of a moving body: computed on demand (_obb_world)


@njit(**_NB)
def _scratch(pk, plan, kin):
    """Per-thread buffers: C, S, L, Tw (statics filled), cw, ws, warm."""
    L = kin.order.shape[0]
    C = np.ones((L, TRIG_CHUNK))
    S = np.zeros((L, TRIG_CHUNK))
    Lb = np.zeros((L, 12, TRIG_CHUNK))
    Lt = np.zeros((12, TRIG_CHUNK))
    B = pk.body_radius.shape[0]
    Bm = plan.body_link.shape[0]
    Tw = np.zeros((B, 4, 4))
    cw = np.zeros((B, 3))
    for s in range(B - Bm):
        Tw[Bm + s] = plan.static_T[s]
        cw[Bm + s] = plan.static_center[s]
    for b in range(Bm):
        Tw[b, 3, 3] = 1.0
    ws = np.zeros(WS_SIZE)
    warm = -np.ones(pk.elem_kind.shape[0], dtype=np.int64)
    # world boxes: statics copied once, moving ones per configuration
    ow = np.zeros((B, 16))
    for b in range(Bm, B):
        for i in range(15):
            ow[b, i] = plan.obb[b, i]
    return C, S, (Lb, Lt), Tw, cw, ow, ws, warm


@njit(**_NBK)
def _lb2(pk, cw, a, b, lim):
    """(far, squared centre distance): far iff the sphere lower bound exceeds lim."""
    dx = cw[a, 0] - cw[b, 0]
    dy = cw[a, 1] - cw[b, 1]
    dz = cw[a, 2] - cw[b, 2]
    dd = dx * dx + dy * dy + dz * dz
    r = pk.body_radius[a] + pk.body_radius[b] + lim
    return dd > r * r


@njit(**_NBK)
def _lb(pk, cw, a, b):
    dx = cw[a, 0] - cw[b, 0]
    dy = cw[a, 1] - cw[b, 1]
    dz = cw[a, 2] - cw[b, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - pk.body_radius[a] - pk.body_radius[b]


@njit(**_NBK)
def _obb_world(ow, Tw, plan, b):
    """Fill ow[b] (world box) from Tw[b] if not done for this configuration."""
    if ow[b, 15] != 0.0 and b < plan.body_link.shape[0]:
        o = plan.obb
        for r in range(3):
            t0 = Tw[b, r, 0]
            t1 = Tw[b, r, 1]
            t2 = Tw[b, r, 2]
            for k in range(3):
                ow[b, 3 * r + k] = t0 * o[b, k] + t1 * o[b, 3 + k] + t2 * o[b, 6 + k]
            ow[b, 9 + r] = t0 * o[b, 9] + t1 * o[b, 10] + t2 * o[b, 11] + Tw[b, r, 3]
        for k in range(3):
            ow[b, 12 + k] = o[b, 12 + k]
        ow[b, 15] = 0.0


@njit(**_NBK)
def _obb_pair_gap(ow, Tw, plan, a, b, thr, sc):
    _obb_world(ow, Tw, plan, a)
    _obb_world(ow, Tw, plan, b)
    return _obb_gap(ow, a, b, thr, sc)


@njit(**_NBK)
def _obb_gap(ow, a, b, thr, sc):
    """Lower bound of the distance of bodies a, b from their world boxes (SAT, 15 axes).

    Returns as soon as the bound exceeds ``thr``. ``sc``: scratch (>= 21 floats).
    """
    tx = ow[b, 9] - ow[a, 9]
    ty = ow[b, 10] - ow[a, 10]
    tz = ow[b, 11] - ow[a, 11]
    for i in range(3):
        for j in range(3):
            v = ow[a, i] * ow[b, j] + ow[a, 3 + i] * ow[b, 3 + j] + ow[a, 6 + i] * ow[b, 6 + j]
            sc[3 * i + j] = v
            sc[9 + 3 * i + j] = abs(v) + 1e-12
    g = -np.inf
    hb0 = ow[b, 12]
    hb1 = ow[b, 13]
    hb2 = ow[b, 14]
    for i in range(3):
        ti = tx * ow[a, i] + ty * ow[a, 3 + i] + tz * ow[a, 6 + i]
        sc[18 + i] = ti
        gap = abs(ti) - ow[a, 12 + i] - (hb0 * sc[9 + 3 * i] + hb1 * sc[10 + 3 * i] + hb2 * sc[11 + 3 * i])
        if gap > g:
            g = gap
            if g > thr:
                return g
    ha0 = ow[a, 12]
    ha1 = ow[a, 13]
    ha2 = ow[a, 14]
    for j in range(3):
        tj = tx * ow[b, j] + ty * ow[b, 3 + j] + tz * ow[b, 6 + j]
        gap = abs(tj) - (ha0 * sc[9 + j] + ha1 * sc[12 + j] + ha2 * sc[15 + j]) - ow[b, 12 + j]
        if gap > g:
            g = gap
            if g > thr:
                return g
    for i in range(3):
        i1 = (i + 1) % 3
        i2 = (i + 2) % 3
        for j in range(3):
            r = sc[3 * i + j]
            ln2 = 1.0 - r * r
            if ln2 < 1e-10:
                continue
            j1 = (j + 1) % 3
            j2 = (j + 2) % 3
            ra = ow[a, 12 + i1] * sc[9 + 3 * i2 + j] + ow[a, 12 + i2] * sc[9 + 3 * i1 + j]
            rb = ow[b, 12 + j1] * sc[9 + 3 * i + j2] + ow[b, 12 + j2] * sc[9 + 3 * i + j1]
            proj = abs(sc[18 + i2] * sc[3 * i1 + j] - sc[18 + i1] * sc[3 * i2 + j])
            gap = (proj - ra - rb) / math.sqrt(ln2)
            if gap > g:
                g = gap
                if g > thr:
                    return g
    return g


#: Slack [m] added before a box bound may cull a pair (covers rounding in the bound).
OBB_SLACK = 1e-9
_SC = 64  # offset of the SAT scratch in the workspace (EPA area, unused outside EPA)


# ---------------------------------------------------------------------------
# Boolean
# ---------------------------------------------------------------------------


@njit(**_NBK)
def _any_range(Qt, n0, n1, kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws, warm):
    lim = margin + CONTACT_TOL
    pairs = plan.pairs
    dyn = plan.dyn
    Bm = plan.body_link.shape[0]
    rad = pk.body_radius
    sc = ws[_SC:]
    for c0 in range(n0, n1, TRIG_CHUNK):
        c1 = min(n1, c0 + TRIG_CHUNK)
        _trig(Qt, c0, c1, kin, C, S)
        _fk_soa(kin, C, S, c1 - c0, L[1], L[0])
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            hit = False
            for k in range(dyn.shape[0]):
                p = dyn[k]
                a = pairs[p, 0]
                b = pairs[p, 1]
                if _lb2(pk, cw, a, b, lim):
                    continue
                if _obb_pair_gap(ow, Tw, plan, a, b, lim + OBB_SLACK, sc) > lim + OBB_SLACK:
                    continue
                if _intersect(pk, a, Tw[a], b, Tw[b], margin, ws, warm):
                    hit = True
                    break
            if not hit and plan.s_x.shape[0] > 0:
                i0, i1, x0, x1, y0, y1, z0, z1 = _static_window(pk, plan, cw, Bm, lim)
                for i in range(i0, i1):
                    s = plan.s_body[i]
                    if _box_far(cw, rad, s, x0, x1, y0, y1, z0, z1, lim):
                        continue
                    for k in range(plan.s_start[i], plan.s_start[i + 1]):
                        m = plan.s_moving[k]
                        if _lb2(pk, cw, m, s, lim):
                            continue
                        if _obb_pair_gap(ow, Tw, plan, m, s, lim + OBB_SLACK, sc) > lim + OBB_SLACK:
                            continue
                        p = plan.s_pair[k]
                        a = pairs[p, 0]
                        b = pairs[p, 1]
                        if _intersect(pk, a, Tw[a], b, Tw[b], margin, ws, warm):
                            hit = True
                            break
                    if hit:
                        break
            out[n] = hit


@njit(**_NB)
def any_collision_nb(Q, kin, pk, plan, margin):
    N = Q.shape[0]
    out = np.zeros(N, dtype=np.bool_)
    C, S, L, Tw, cw, ow, ws, warm = _scratch(pk, plan, kin)
    _any_range(np.ascontiguousarray(Q.T), 0, N, kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws, warm)
    return out


@njit(**_NBP)
def any_collision_par_nb(Q, kin, pk, plan, margin, nchunks):
    N = Q.shape[0]
    out = np.zeros(N, dtype=np.bool_)
    nchunks = max(1, min(N, nchunks))
    Qt = np.ascontiguousarray(Q.T)
    for c in prange(nchunks):
        C, S, L, Tw, cw, ow, ws, warm = _scratch(pk, plan, kin)
        _any_range(Qt, c * N // nchunks, (c + 1) * N // nchunks, kin, pk, plan, margin, out,
                   C, S, L, Tw, cw, ow, ws, warm)
    return out


@njit(**_NBK)
def _pairs_range(Qt, n0, n1, kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws, warm):
    lim = margin + CONTACT_TOL
    pairs = plan.pairs
    sc = ws[_SC:]
    for c0 in range(n0, n1, TRIG_CHUNK):
        c1 = min(n1, c0 + TRIG_CHUNK)
        _trig(Qt, c0, c1, kin, C, S)
        _fk_soa(kin, C, S, c1 - c0, L[1], L[0])
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            for p in range(pairs.shape[0]):
                a = pairs[p, 0]
                b = pairs[p, 1]
                if _lb2(pk, cw, a, b, lim) or _obb_pair_gap(ow, Tw, plan, a, b, lim + OBB_SLACK, sc) > lim + OBB_SLACK:
                    out[n, p] = False
                else:
                    out[n, p] = _intersect(pk, a, Tw[a], b, Tw[b], margin, ws, warm)


@njit(**_NB)
def pair_collisions_nb(Q, kin, pk, plan, margin):
    N = Q.shape[0]
    out = np.zeros((N, plan.pairs.shape[0]), dtype=np.bool_)
    C, S, L, Tw, cw, ow, ws, warm = _scratch(pk, plan, kin)
    _pairs_range(np.ascontiguousarray(Q.T), 0, N, kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws, warm)
    return out


# ---------------------------------------------------------------------------
# Distances
# ---------------------------------------------------------------------------


@njit(**_NBK)
def _min_range(Qt, n0, n1, kin, pk, plan, d_out, i_out, pa_out, pb_out,
               C, S, L, Tw, cw, ow, ws, warm, lbv, lbp, cand):
    pairs = plan.pairs
    dyn = plan.dyn
    rad = pk.body_radius
    Bm = plan.body_link.shape[0]
    sc = ws[_SC:]
    for c0 in range(n0, n1, TRIG_CHUNK):
        c1 = min(n1, c0 + TRIG_CHUNK)
        _trig(Qt, c0, c1, kin, C, S)
        _fk_soa(kin, C, S, c1 - c0, L[1], L[0])
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            # candidate pairs with their sphere lower bounds; ub: an upper
            # bound of the minimum distance (centre distance + radii)
            nl = 0
            ub = np.inf
            for k in range(dyn.shape[0]):
                p = dyn[k]
                a = pairs[p, 0]
                b = pairs[p, 1]
                dx = cw[a, 0] - cw[b, 0]
                dy = cw[a, 1] - cw[b, 1]
                dz = cw[a, 2] - cw[b, 2]
                dc = math.sqrt(dx * dx + dy * dy + dz * dz)
                lbv[nl] = dc - rad[a] - rad[b]
                lbp[nl] = p
                nl += 1
                ub = min(ub, dc + rad[a] + rad[b])
            if plan.s_x.shape[0] > 0:
                i0, i1, x0, x1, y0, y1, z0, z1 = _static_window(pk, plan, cw, Bm, ub)
                for i in range(i0, i1):
                    s = plan.s_body[i]
                    if _box_far(cw, rad, s, x0, x1, y0, y1, z0, z1, ub):
                        continue
                    for k in range(plan.s_start[i], plan.s_start[i + 1]):
                        m = plan.s_moving[k]
                        dx = cw[m, 0] - cw[s, 0]
                        dy = cw[m, 1] - cw[s, 1]
                        dz = cw[m, 2] - cw[s, 2]
                        dc = math.sqrt(dx * dx + dy * dy + dz * dz)
                        v = dc - rad[m] - rad[s]
                        if v < ub:
                            lbv[nl] = v
                            lbp[nl] = plan.s_pair[k]
                            nl += 1
                            ub = min(ub, dc + rad[m] + rad[s])
            q0 = -1
            l0 = np.inf
            for q in range(nl):
                if lbv[q] < l0 or q0 < 0:
                    l0 = lbv[q]
                    q0 = q
            best = np.inf
            bi = -1
            if q0 >= 0:
                p0 = lbp[q0]
                a = pairs[p0, 0]
                b = pairs[p0, 1]
                st, d, pax, pay, paz, pbx, pby, pbz = _distance(
                    pk, a, Tw[a], b, Tw[b], True, np.inf, ws, warm
                )
                best = d
                bi = p0
                pa_out[n, 0], pa_out[n, 1], pa_out[n, 2] = pax, pay, paz
                pb_out[n, 0], pb_out[n, 1], pb_out[n, 2] = pbx, pby, pbz
                # candidates that may beat it, sorted by bound (few)
                nc = 0
                for q in range(nl):
                    v = lbv[q]
                    if v < best and q != q0:
                        k = nc
                        while k > 0 and lbv[cand[k - 1]] > v:
                            cand[k] = cand[k - 1]
                            k -= 1
                        cand[k] = q
                        nc += 1
                for k in range(nc):
                    q = cand[k]
                    if lbv[q] >= best:
                        break
                    p = lbp[q]
                    a = pairs[p, 0]
                    b = pairs[p, 1]
                    if _obb_pair_gap(ow, Tw, plan, a, b, best + OBB_SLACK, sc) - OBB_SLACK >= best:
                        continue
                    st, d, pax, pay, paz, pbx, pby, pbz = _distance(
                        pk, a, Tw[a], b, Tw[b], True, best, ws, warm
                    )
                    if st != _ABOVE and d < best:
                        best = d
                        bi = p
                        pa_out[n, 0], pa_out[n, 1], pa_out[n, 2] = pax, pay, paz
                        pb_out[n, 0], pb_out[n, 1], pb_out[n, 2] = pbx, pby, pbz
            d_out[n] = best
            i_out[n] = bi
            if bi < 0:
                for c in range(3):
                    pa_out[n, c] = np.nan
                    pb_out[n, c] = np.nan


@njit(**_NB)
def min_distance_nb(Q, kin, pk, plan):
    N = Q.shape[0]
    P = plan.pairs.shape[0]
    d = np.empty(N)
    idx = np.empty(N, dtype=np.int64)
    pa = np.empty((N, 3))
    pb = np.empty((N, 3))
    C, S, L, Tw, cw, ow, ws, warm = _scratch(pk, plan, kin)
    _min_range(np.ascontiguousarray(Q.T), 0, N, kin, pk, plan, d, idx, pa, pb, C, S, L, Tw, cw, ow, ws, warm,
               np.empty(P), np.empty(P, np.int64), np.empty(P, np.int64))
    return d, idx, pa, pb


@njit(**_NBP)
def min_distance_par_nb(Q, kin, pk, plan, nchunks):
    N = Q.shape[0]
    P = plan.pairs.shape[0]
    d = np.empty(N)
    idx = np.empty(N, dtype=np.int64)
    pa = np.empty((N, 3))
    pb = np.empty((N, 3))
    nchunks = max(1, min(N, nchunks))
    Qt = np.ascontiguousarray(Q.T)
    for c in prange(nchunks):
        C, S, L, Tw, cw, ow, ws, warm = _scratch(pk, plan, kin)
        _min_range(Qt, c * N // nchunks, (c + 1) * N // nchunks, kin, pk, plan, d, idx, pa, pb,
                   C, S, L, Tw, cw, ow, ws, warm, np.empty(P), np.empty(P, np.int64), np.empty(P, np.int64))
    return d, idx, pa, pb


@njit(**_NBK)
def _all_range(Qt, n0, n1, kin, pk, plan, d, pa, pb, C, S, L, Tw, cw, ow, ws, warm):
    pairs = plan.pairs
    for c0 in range(n0, n1, TRIG_CHUNK):
        c1 = min(n1, c0 + TRIG_CHUNK)
        _trig(Qt, c0, c1, kin, C, S)
        _fk_soa(kin, C, S, c1 - c0, L[1], L[0])
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            for p in range(pairs.shape[0]):
                a = pairs[p, 0]
                b = pairs[p, 1]
                st, dd, pax, pay, paz, pbx, pby, pbz = _distance(
                    pk, a, Tw[a], b, Tw[b], True, np.inf, ws, warm
                )
                d[n, p] = dd
                pa[n, p, 0], pa[n, p, 1], pa[n, p, 2] = pax, pay, paz
                pb[n, p, 0], pb[n, p, 1], pb[n, p, 2] = pbx, pby, pbz


@njit(**_NB)
def all_distances_nb(Q, kin, pk, plan):
    N = Q.shape[0]
    P = plan.pairs.shape[0]
    d = np.empty((N, P))
    pa = np.empty((N, P, 3))
    pb = np.empty((N, P, 3))
    C, S, L, Tw, cw, ow, ws, warm = _scratch(pk, plan, kin)
    _all_range(np.ascontiguousarray(Q.T), 0, N, kin, pk, plan, d, pa, pb, C, S, L, Tw, cw, ow, ws, warm)
    return d, pa, pb


@njit(**_NBP)
def all_distances_par_nb(Q, kin, pk, plan, nchunks):
    N = Q.shape[0]
    P = plan.pairs.shape[0]
    d = np.empty((N, P))
    pa = np.empty((N, P, 3))
    pb = np.empty((N, P, 3))
    nchunks = max(1, min(N, nchunks))
    Qt = np.ascontiguousarray(Q.T)
    for c in prange(nchunks):
        C, S, L, Tw, cw, ow, ws, warm = _scratch(pk, plan, kin)
        _all_range(Qt, c * N // nchunks, (c + 1) * N // nchunks, kin, pk, plan, d, pa, pb,
                   C, S, L, Tw, cw, ow, ws, warm)
    return d, pa, pb


# ---------------------------------------------------------------------------
# Python entry points (Q must be (N, n_dof) C-contiguous float64, finite)
# ---------------------------------------------------------------------------


def _n_chunks() -> int:
    return 4 * numba.get_num_threads()


def any_collision(Q, kin_arrays, packed_arrays, plan: BatchPlan, margin: float, parallel=False):
    """(N,) bool: some pair within ``margin`` + CONTACT_TOL."""
    if parallel and numba.get_num_threads() > 1:
        return any_collision_par_nb(Q, kin_arrays, packed_arrays, plan, float(margin), _n_chunks())
    return any_collision_nb(Q, kin_arrays, packed_arrays, plan, float(margin))


def pair_collisions(Q, kin_arrays, packed_arrays, plan: BatchPlan, margin: float):
    """(N, P) bool per pair."""
    return pair_collisions_nb(Q, kin_arrays, packed_arrays, plan, float(margin))


def min_distance(Q, kin_arrays, packed_arrays, plan: BatchPlan, parallel=False):
    """d (N,), pair index (N,), pA (N, 3), pB (N, 3)."""
    if parallel and numba.get_num_threads() > 1:
        return min_distance_par_nb(Q, kin_arrays, packed_arrays, plan, _n_chunks())
    return min_distance_nb(Q, kin_arrays, packed_arrays, plan)


def all_distances(Q, kin_arrays, packed_arrays, plan: BatchPlan, parallel=False):
    """d (N, P), pA (N, P, 3), pB (N, P, 3)."""
    if parallel and numba.get_num_threads() > 1:
        return all_distances_par_nb(Q, kin_arrays, packed_arrays, plan, _n_chunks())
    return all_distances_nb(Q, kin_arrays, packed_arrays, plan)
