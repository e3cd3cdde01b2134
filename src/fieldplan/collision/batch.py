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
* a bounding-volume tree over the static bodies, with the pair index of
  every (moving body, static body) pair. Each moving body descends the tree
  with its bounding sphere, so obstacles and point-cloud spheres far from
  it cost nothing beyond the tree nodes that prune them.

The parallel drivers start one worker per thread; the workers claim blocks
of configurations from a shared counter (:mod:`fieldplan.collision.work_sharing`), so
a late or slowed thread takes fewer of them, and every value is checked as
its block is copied in.

The hot functions are compiled without NRT (``_nrt=False``, like the core of
:mod:`fieldplan.collision.kernels`): array arguments, tuple members and views cost no
reference counting. Allocation happens only in the outer drivers.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from ..geometry.convex import ElementKind
from ..errors import ConfigurationError
from .kernels import (
    _ABOVE,
    CONTACT_TOL,
    WS_SIZE,
    _distance,
    _distance_inline,
    _intersect,
    support_nb,
)
from ..robot.kinematics import JOINT_PRISMATIC, JOINT_REVOLUTE, joint_rotation, trig_chunk
from .work_sharing import BLOCK, next_block

__all__ = [
    "BatchPlan",
    "all_distances",
    "any_collision",
    "clearance_radius",
    "make_plan",
    "min_distance",
    "pair_collisions",
]

#: Configurations whose sin/cos are evaluated together (vectorised).
TRIG_CHUNK = 32

_NB = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}
_NBK = dict(_NB, _nrt=False)
# inlined at the numba IR level: a call passing the packed/plan named tuples
# by value costs more than these helpers' own work
_NBKI = dict(_NBK, inline="always")
_NBP = dict(_NB, parallel=True)


class BatchPlan(NamedTuple):
    """Pair structures of one (bodies, pairs) set; see :func:`make_plan`."""

    body_link: np.ndarray  # (Bm,) int64 link of each moving body
    static_T: np.ndarray  # (Bs, 4, 4) float64 poses of the static bodies
    static_center: np.ndarray  # (Bs, 3) world bounding-sphere centres
    pairs: np.ndarray  # (P, 2) int64 body indices
    dyn: np.ndarray  # (D,) int64 indices into pairs (not moving-static)
    # bounding-volume tree over the static bodies with (moving, static) pairs, in
    # heap order (children of node i: 2i+1, 2i+2); the items under a node are
    # t_body[t_first[i]:t_last[i]]; a node of at most TREE_LEAF items is a leaf
    t_lo: np.ndarray  # (Nn, 3) float64 world AABB of the bounding spheres under the node
    t_hi: np.ndarray  # (Nn, 3)     (+inf / -inf for an empty slot)
    t_first: np.ndarray  # (Nn,) int64
    t_last: np.ndarray  # (Nn,) int64
    t_body: np.ndarray  # (S,) int64 global body index of each item
    t_pair: np.ndarray  # (S, Bm) int64 pair index of (moving body, item), -1 none
    m_world: np.ndarray  # (Bm,) bool moving body has some (moving, static) pair
    obb: np.ndarray  # (B, 15) float64 box of each body: R (3x3, columns = axes), centre, half sizes
    #   (body frame for moving bodies, world frame for static bodies)


#: Static bodies per leaf of the plan's tree.
TREE_LEAF = 8


def make_plan(packed_arrays, body_link, static_T, pairs, obb=None, tree_from=None) -> BatchPlan:
    """Split ``pairs`` (P, 2) into the structures the drivers use.

    ``obb``: the bodies' boxes from :func:`body_boxes` (computed when None;
    pass them when several plans share one packing). ``tree_from``: a plan
    of the same packing whose tree is reused when it holds the same static
    bodies (e.g. the world-pairs plan for the all-pairs plan).

    (moving, static) pairs go into a bounding-volume tree over the static
    bodies: each moving body descends it with its oriented box, so a
    query costs about log(S) per moving body plus the obstacles near it,
    however many obstacles (or point-cloud spheres) the scene holds.
    """
    body_link = np.ascontiguousarray(body_link, dtype=np.int64).reshape(-1)
    static_T = np.ascontiguousarray(static_T, dtype=np.float64).reshape(-1, 4, 4)
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    Bm = len(body_link)
    Bs = static_T.shape[0]
    c = np.asarray(packed_arrays.body_center[Bm:], dtype=np.float64).reshape(-1, 3)
    sc = (np.einsum("bij,bj->bi", static_T[:, :3, :3], c) + static_T[:, :3, 3]).reshape(-1, 3)
    is_ms = (pairs[:, 0] < Bm) != (pairs[:, 1] < Bm)
    dyn = np.flatnonzero(~is_ms)
    ms = np.flatnonzero(is_ms)
    moving = np.minimum(pairs[ms, 0], pairs[ms, 1])
    static = np.maximum(pairs[ms, 0], pairs[ms, 1]) - Bm
    used = np.unique(static)
    if tree_from is not None and np.array_equal(np.sort(tree_from.t_body - Bm), used):
        tree, t_body = (tree_from.t_lo, tree_from.t_hi, tree_from.t_first, tree_from.t_last), tree_from.t_body
    else:
        radius = np.asarray(packed_arrays.body_radius, dtype=np.float64)[Bm + used]
        tree, order = _build_tree(sc[used], radius)
        t_body = (Bm + used[order]).astype(np.int64)
    item = np.full(Bs, -1, dtype=np.int64)  # position of each static body in t_body
    item[t_body - Bm] = np.arange(len(t_body))
    t_pair = np.full((len(t_body), Bm), -1, dtype=np.int64)
    t_pair[item[static], moving] = ms
    m_world = np.zeros(Bm, dtype=bool)
    m_world[moving] = True
    return BatchPlan(
        body_link,
        static_T,
        np.ascontiguousarray(sc),
        pairs,
        dyn.astype(np.int64),
        *tree,
        t_body,
        t_pair,
        m_world,
        body_boxes(packed_arrays, Bm, static_T) if obb is None else obb,
    )


def _build_tree(centre: np.ndarray, radius: np.ndarray):
    """Median-split tree over spheres (S, 3), (S,): ((lo, hi, first, last), item order).

    Built level by level: every node of more than TREE_LEAF items is split at
    the median of its centres along their widest axis (one sort per level).
    """
    S = len(centre)
    order = np.arange(S)
    levels = []
    ids, starts, ends = np.array([0]), np.array([0]), np.array([S])
    while S and len(ids):
        levels.append((ids, starts, ends))
        split = ends - starts > TREE_LEAF
        ids, starts, ends = ids[split], starts[split], ends[split]
        if len(ids):
            seg, pos, offs = _segments(starts, ends)
            c = centre[order[pos]]
            extent = np.maximum.reduceat(c, offs, axis=0) - np.minimum.reduceat(c, offs, axis=0)
            key = c[np.arange(len(pos)), np.argmax(extent, axis=1)[seg]]
            order[pos] = order[pos][np.lexsort((key, seg))]
            mid = (starts + ends) // 2
            ids = np.stack([2 * ids + 1, 2 * ids + 2], axis=1).ravel()
            starts, ends = np.stack([starts, mid], axis=1).ravel(), np.stack([mid, ends], axis=1).ravel()
    n_nodes = int(levels[-1][0].max()) + 1 if levels else 0
    first = np.zeros(n_nodes, dtype=np.int64)
    last = np.zeros(n_nodes, dtype=np.int64)
    t_lo = np.full((n_nodes, 3), np.inf)
    t_hi = np.full((n_nodes, 3), -np.inf)
    box_lo = (centre - radius[:, None])[order]
    box_hi = (centre + radius[:, None])[order]
    for ids, starts, ends in levels:
        _, pos, offs = _segments(starts, ends)
        first[ids], last[ids] = starts, ends
        t_lo[ids] = np.minimum.reduceat(box_lo[pos], offs, axis=0)
        t_hi[ids] = np.maximum.reduceat(box_hi[pos], offs, axis=0)
    return (t_lo, t_hi, first, last), order


def _segments(starts: np.ndarray, ends: np.ndarray):
    """For non-empty ranges [starts[k], ends[k]): (segment of each position, positions, offsets)."""
    lens = ends - starts
    offs = np.cumsum(lens) - lens
    seg = np.repeat(np.arange(len(lens)), lens)
    pos = starts[seg] + np.arange(int(lens.sum())) - offs[seg]
    return seg, pos, offs


def _fibonacci(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + 5.0 ** 0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@njit(**_NB)
def _support_points(pk, b, dirs):
    """(K, 3) body-frame support points of body b in the K directions ``dirs``."""
    out = np.empty((dirs.shape[0], 3))
    eye = np.eye(4)
    for i in range(dirs.shape[0]):
        out[i] = support_nb(pk, b, dirs[i], eye)
    return out


def body_boxes(pk, Bm: int, static_T: np.ndarray) -> np.ndarray:
    """Oriented bounding box of each body (exact extents from the support function).

    A body of one primitive gets the primitive's own box. Otherwise the axes
    are the principal axes of support points over many directions, unless the
    body-frame axes give a smaller box. Static bodies' boxes are moved to the world.
    """
    B = pk.body_radius.shape[0]
    out = np.zeros((B, 15))
    single = _primitive_boxes(pk, out)
    dirs = _fibonacci(200)
    eye = np.eye(4)
    for b in np.flatnonzero(~single):
        pts = _support_points(pk, b, dirs)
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
                hi[k] = support_nb(pk, b, ax, eye) @ ax
                lo[k] = support_nb(pk, b, -ax, eye) @ ax
            half = 0.5 * (hi - lo) + 1e-12
            vol = float(np.prod(half))
            if best is None or vol < best[0]:
                best = (vol, R, R @ (0.5 * (hi + lo)), half)
        _, R, ctr, half = best
        out[b, 0:9] = R.reshape(-1)
        out[b, 9:12] = ctr
        out[b, 12:15] = half
    Ts = static_T[:, :3, :3]
    R = out[Bm:, 0:9].reshape(-1, 3, 3)
    out[Bm:, 0:9] = np.einsum("bij,bjk->bik", Ts, R).reshape(-1, 9)
    out[Bm:, 9:12] = np.einsum("bij,bj->bi", Ts, out[Bm:, 9:12]) + static_T[:, :3, 3]
    return out


def _primitive_boxes(pk, out: np.ndarray) -> np.ndarray:
    """Fill ``out`` (B, 15) for bodies of exactly one primitive element; (B,) bool which."""
    start = np.asarray(pk.body_elem_start)
    e = start[:-1]
    kind = np.asarray(pk.elem_kind)[np.minimum(e, len(pk.elem_kind) - 1)]
    single = (np.diff(start) == 1) & (kind != ElementKind.POINTS)
    b = np.flatnonzero(single)
    e, kind = e[b], kind[b]
    T = np.asarray(pk.elem_T)[e]
    prm = np.asarray(pk.elem_params)[e]
    r, h = prm[:, 0], prm[:, 1]
    half = np.where(
        (kind == ElementKind.BOX)[:, None], prm,
        np.stack([r, r, np.select([kind == ElementKind.CYLINDER, kind == ElementKind.CAPSULE], [h, h + r], r)], 1),
    )
    out[b, 0:9] = T[:, :, :3].reshape(-1, 9)
    out[b, 9:12] = T[:, :, 3]
    out[b, 12:15] = half + 1e-12
    return single


#: Entries of the per-thread stack of a tree descent (depth-first: at most
#: one pending sibling per level, and a tree of 2**60 items has 60 levels).
TREE_STACK = 128


@njit(**_NBK)
def _box_gap2(lo, hi, i, x0, y0, z0, x1, y1, z1):
    """Squared gap between node i's box and the box (x0, y0, z0)-(x1, y1, z1); 0 if they overlap."""
    dx = max(0.0, max(lo[i, 0] - x1, x0 - hi[i, 0]))
    dy = max(0.0, max(lo[i, 1] - y1, y0 - hi[i, 1]))
    dz = max(0.0, max(lo[i, 2] - z1, z0 - hi[i, 2]))
    return dx * dx + dy * dy + dz * dz


@njit(**_NBK)
def _far(g2, thr):
    """Boxes ``sqrt(g2)`` apart hold bodies farther apart than thr (which may be < 0).

    Overlapping boxes (g2 = 0) bound nothing below 0 for penetrating bodies.
    """
    return g2 > 0.0 and (thr <= 0.0 or g2 > thr * thr)


@njit(**_NBK)
def _moving_box(ow, Tw, obb, m):
    """World AABB (x0, y0, z0, x1, y1, z1) of moving body m's oriented box."""
    _obb_world(ow, Tw, obb, m)
    ex = abs(ow[m, 0]) * ow[m, 12] + abs(ow[m, 1]) * ow[m, 13] + abs(ow[m, 2]) * ow[m, 14]
    ey = abs(ow[m, 3]) * ow[m, 12] + abs(ow[m, 4]) * ow[m, 13] + abs(ow[m, 5]) * ow[m, 14]
    ez = abs(ow[m, 6]) * ow[m, 12] + abs(ow[m, 7]) * ow[m, 13] + abs(ow[m, 8]) * ow[m, 14]
    return ow[m, 9] - ex, ow[m, 10] - ey, ow[m, 11] - ez, ow[m, 9] + ex, ow[m, 10] + ey, ow[m, 11] + ez


@njit(**_NBK)
def _sphere_box_gap(ow, m, cw, rad, s):
    """Lower bound [m] of the signed distance of body m (inside its world box) to static body s
    (inside its bounding sphere): the box's signed distance to the centre minus the radius."""
    dx = cw[s, 0] - ow[m, 9]
    dy = cw[s, 1] - ow[m, 10]
    dz = cw[s, 2] - ow[m, 11]
    dd = 0.0
    inside = np.inf
    for k in range(3):
        t = abs(dx * ow[m, k] + dy * ow[m, 3 + k] + dz * ow[m, 6 + k]) - ow[m, 12 + k]
        if t > 0.0:
            dd += t * t
        else:
            inside = min(inside, -t)
    if dd > 0.0:
        return math.sqrt(dd) - rad[s]
    return -inside - rad[s]


@njit(**_NBKI)
def _world_hit(pk, plan, margin, lim, Tw, cw, ow, ws, sc, stack):
    """True when some moving body is within ``margin`` of a static body it is paired with."""
    pairs = plan.pairs
    rad = pk.body_radius
    lo, hi, first, last, item_pair, item_body = (
        plan.t_lo, plan.t_hi, plan.t_first, plan.t_last, plan.t_pair, plan.t_body
    )
    obb = plan.obb
    thr = lim + OBB_SLACK
    for m in range(plan.m_world.shape[0] - 1, -1, -1):  # distal links first: they hit most
        if not plan.m_world[m]:
            continue
        r = rad[m]
        x, y, z = cw[m, 0], cw[m, 1], cw[m, 2]
        if _far(_box_gap2(lo, hi, 0, x - r, y - r, z - r, x + r, y + r, z + r), thr):
            continue
        x0, y0, z0, x1, y1, z1 = _moving_box(ow, Tw, obb, m)
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            i = stack[sp]
            if _far(_box_gap2(lo, hi, i, x0, y0, z0, x1, y1, z1), thr):
                continue
            if last[i] - first[i] > TREE_LEAF:
                stack[sp] = 2 * i + 1
                stack[sp + 1] = 2 * i + 2
                sp += 2
                continue
            for k in range(first[i], last[i]):
                p = item_pair[k, m]
                if p < 0:
                    continue
                s = item_body[k]
                if _lb2(rad, cw, m, s, thr):
                    continue
                if _sphere_box_gap(ow, m, cw, rad, s) > thr:
                    continue
                if _obb_pair_gap(ow, Tw, obb, m, s, thr, sc) > thr:
                    continue
                a = pairs[p, 0]
                b = pairs[p, 1]
                if _intersect(pk, a, Tw[a], b, Tw[b], margin, ws):
                    return True
    return False


@njit(**_NBKI)
def _try_pair(pk, pairs, obb, Tw, ow, ws, sc, p, rates, limit, signed, best, bi, dm, pa, pb):
    """Evaluate pair p if it may score below ``best``; the score is (d - limit) / rates[p].

    Returns (best, bi, dm, d, nx, ny, nz, h): the updated best score, its
    pair and the smallest distance evaluated exactly; d (inf when skipped)
    and, when the pair is separated, the plane n . x = h through body a's
    witness facing body b (h = inf otherwise). Witnesses of an improvement
    go to pa, pb (3,).
    """
    a = pairs[p, 0]
    b = pairs[p, 1]
    cutoff = limit + best * rates[p]
    if cutoff < np.inf and _obb_pair_gap(ow, Tw, obb, a, b, cutoff + OBB_SLACK, sc) - OBB_SLACK >= cutoff:
        return best, bi, dm, np.inf, 0.0, 0.0, 0.0, np.inf
    st, d, pax, pay, paz, pbx, pby, pbz = _distance(pk, a, Tw[a], b, Tw[b], signed, cutoff, ws)
    if st == _ABOVE:
        return best, bi, dm, np.inf, 0.0, 0.0, 0.0, np.inf
    dm = min(dm, d)
    score = (d - limit) / rates[p]
    if score < best:
        best = score
        bi = p
        pa[0], pa[1], pa[2], pb[0], pb[1], pb[2] = pax, pay, paz, pbx, pby, pbz
    if d > 0.0:
        nx, ny, nz = (pbx - pax) / d, (pby - pay) / d, (pbz - paz) / d
        return best, bi, dm, d, nx, ny, nz, nx * pax + ny * pay + nz * paz
    return best, bi, dm, d, 0.0, 0.0, 0.0, np.inf


@njit(**_NBKI)
def _world_best(pk, plan, Tw, cw, ow, ws, sc, stack, rates, rmax, limit, signed, stop,
                best, bi, dm, pa, pb):
    """:func:`_try_pair` over the world pairs that may score below ``best``, nearest tree nodes first.

    ``rmax`` (Bm,): largest rate of each moving body's world pairs (0: none).
    Besides the boxes, each separated result of moving body m gives a plane
    supporting m: nodes and bodies beyond it by the cutoff are skipped.
    Returns (best, bi, dm, hit); ``stop``: return at the first d <= limit (hit).
    """
    rad = pk.body_radius
    lo, hi, first, last, item_pair, item_body = (
        plan.t_lo, plan.t_hi, plan.t_first, plan.t_last, plan.t_pair, plan.t_body
    )
    obb = plan.obb
    pairs = plan.pairs
    for m in range(rmax.shape[0]):
        rm = rmax[m]
        if rm <= 0.0:
            continue
        r = rad[m]
        x, y, z = cw[m, 0], cw[m, 1], cw[m, 2]
        if _prunes(_box_gap2(lo, hi, 0, x - r, y - r, z - r, x + r, y + r, z + r), limit, best * rm):
            continue
        x0, y0, z0, x1, y1, z1 = _moving_box(ow, Tw, obb, m)
        nx = ny = nz = 0.0
        h = np.inf  # no plane yet
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            i = stack[sp]
            reach = limit + best * rm  # no pair of m under node i can score below best beyond this
            if _prunes(_box_gap2(lo, hi, i, x0, y0, z0, x1, y1, z1), limit, best * rm):
                continue
            if h < np.inf:
                lo_n = (nx * (lo[i, 0] + hi[i, 0]) + ny * (lo[i, 1] + hi[i, 1]) + nz * (lo[i, 2] + hi[i, 2])
                        - abs(nx) * (hi[i, 0] - lo[i, 0]) - abs(ny) * (hi[i, 1] - lo[i, 1])
                        - abs(nz) * (hi[i, 2] - lo[i, 2])) * 0.5
                if lo_n - h - OBB_SLACK >= reach:
                    continue
            if last[i] - first[i] > TREE_LEAF:
                c0 = 2 * i + 1
                c1 = c0 + 1
                if _box_gap2(lo, hi, c0, x0, y0, z0, x1, y1, z1) > _box_gap2(lo, hi, c1, x0, y0, z0, x1, y1, z1):
                    c0, c1 = c1, c0
                stack[sp] = c1  # the nearer child is popped first
                stack[sp + 1] = c0
                sp += 2
                continue
            for k in range(first[i], last[i]):
                p = item_pair[k, m]
                if p < 0:
                    continue
                s = item_body[k]
                # rm >= rates[p]: a bound at least reach cannot score below best
                reach = limit + best * rm
                if _lb(rad, cw, m, s) >= reach:
                    continue
                if h < np.inf and nx * cw[s, 0] + ny * cw[s, 1] + nz * cw[s, 2] - rad[s] - h - OBB_SLACK >= reach:
                    continue
                if _sphere_box_gap(ow, m, cw, rad, s) - OBB_SLACK >= reach:
                    continue
                best, bi, dm, d, px, py, pz, ph = _try_pair(
                    pk, pairs, obb, Tw, ow, ws, sc, p, rates, limit, signed, best, bi, dm, pa, pb
                )
                if stop and d <= limit:
                    return best, bi, dm, True
                if ph < np.inf:  # pairs are (moving, static): the plane supports m
                    nx, ny, nz, h = px, py, pz, ph
    return best, bi, dm, False


@njit(**_NBK)
def _prunes(g2, limit, reach):
    """Boxes sqrt(g2) apart hold only pairs with (d - limit) >= reach (which may be < 0)."""
    return g2 > 0.0 and math.sqrt(g2) - limit - OBB_SLACK >= reach


@njit(**_NBKI)
def _nearest(pk, plan, Tw, cw, ow, ws, sc, stack, rates, rmax, limit, signed, stop, key, cand, pa, pb):
    """Lowest score (d_p - limit) / rates_p of one configuration: (best, pair, smallest exact d).

    The self pair of lowest sphere bound is evaluated exactly, then the
    world pairs through the tree, then the other self pairs that may still
    beat it, by increasing bound (a min-heap). ``stop``: end at the first
    pair with d <= limit (a collision).
    """
    pairs = plan.pairs
    dyn = plan.dyn
    rad = pk.body_radius
    obb = plan.obb
    q0 = -1
    for k in range(dyn.shape[0]):
        p = dyn[k]
        key[p] = (_lb(rad, cw, pairs[p, 0], pairs[p, 1]) - limit) / rates[p]
        if q0 < 0 or key[p] < key[q0]:
            q0 = p
    best = np.inf
    bi = -1
    dm = np.inf
    if q0 >= 0:
        best, bi, dm, d, _, _, _, _ = _try_pair(pk, pairs, obb, Tw, ow, ws, sc, q0, rates, limit, signed,
                                                best, bi, dm, pa, pb)
        if stop and d <= limit:
            return best, bi, dm
    if plan.t_first.shape[0] > 0:
        best, bi, dm, hit = _world_best(pk, plan, Tw, cw, ow, ws, sc, stack, rates, rmax, limit,
                                        signed, stop, best, bi, dm, pa, pb)
        if hit:
            return best, bi, dm
    nc = 0
    for k in range(dyn.shape[0]):
        p = dyn[k]
        if p != q0 and key[p] < best:
            cand[nc] = p
            nc += 1
    for k in range(nc // 2 - 1, -1, -1):
        _sift_down(cand, key, nc, k)
    while nc > 0:
        p = cand[0]
        if key[p] >= best:
            break
        nc -= 1
        cand[0] = cand[nc]
        _sift_down(cand, key, nc, 0)
        best, bi, dm, d, _, _, _, _ = _try_pair(pk, pairs, obb, Tw, ow, ws, sc, p, rates, limit, signed,
                                                best, bi, dm, pa, pb)
        if stop and d <= limit:
            break
    return best, bi, dm


# ---------------------------------------------------------------------------
# Per-configuration setup
# ---------------------------------------------------------------------------


@njit(**_NBK)
def _fk_soa(kin, C, S, nch, Lt, Ls):
    """FK of a chunk of ``nch`` configurations, SIMD over configurations.

    ``C``/``S`` (L, TRIG_CHUNK) revolute cos/sin from :func:`~fieldplan.robot.kinematics.trig_chunk`;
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
                l00, l01, l02, l10, l11, l12, l20, l21, l22 = joint_rotation(
                    o00, o01, o02, o10, o11, o12, o20, o21, o22, ax, ay, az, C[i, n], S[i, n]
                )
                Lt[0, n] = l00
                Lt[1, n] = l01
                Lt[2, n] = l02
                Lt[3, n] = o03
                Lt[4, n] = l10
                Lt[5, n] = l11
                Lt[6, n] = l12
                Lt[7, n] = o13
                Lt[8, n] = l20
                Lt[9, n] = l21
                Lt[10, n] = l22
                Lt[11, n] = o23
        elif jt == JOINT_PRISMATIC:
            ax = axis[i, 0]
            ay = axis[i, 1]
            az = axis[i, 2]
            for n in range(nch):
                # the joint value is kept in S by trig_chunk for prismatic joints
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


@njit(**_NB)
def _rows(Q, bounds, claims):
    """One thread's view of a call's configurations: (Q (N, n_dof), bounds (2, n_dof), claims (2,) shared;
    Qt (n_dof, BLOCK), cursor (3,) = block start, block stop, next row: its own)."""
    return Q, bounds, claims, np.empty((Q.shape[1], BLOCK)), np.zeros(3, dtype=np.int64)


@njit(**_NBK)
def _next_chunk(rows, kin, C, S, L):
    """The thread's next chunk of configurations (c0, c1), c1 - c0 <= TRIG_CHUNK, with their link
    poses in L[0] (column n - c0); a new block is claimed (:func:`next_block`) when the last one is
    used up. c0 == c1 when no configuration is left."""
    Q, bounds, claims, Qt, cur = rows
    if cur[2] >= cur[1]:
        s, e = next_block(claims, Q, Qt, bounds)
        cur[0], cur[1], cur[2] = s, e, s
        if s >= e:
            return e, e
    c0 = cur[2]
    c1 = min(cur[1], c0 + TRIG_CHUNK)
    cur[2] = c1
    trig_chunk(Qt, c0 - cur[0], c1 - cur[0], kin.jtype, kin.qidx, kin.mult, kin.offset, C, S)
    _fk_soa(kin, C, S, c1 - c0, L[1], L[0])
    return c0, c1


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


#: Spare rows after each thread's slot, so that no 64-byte cache line holds data of two threads
#: (written per configuration; a shared line would bounce between the cores).
_GAP = 8


@njit(**_NB)
def _scratch(pk, plan, kin, slots):
    """Working buffers of ``slots`` threads, stacked on a leading axis (one slot per thread, see
    :func:`_slot`): C, S, Lb, Lt (link poses and FK scratch), tree-descent stack, Tw (static
    bodies' poses filled in), cw, ow (static boxes filled in), ws. Each slot ends in _GAP spare rows."""
    L = kin.order.shape[0]
    B = pk.body_radius.shape[0]
    Bm = plan.body_link.shape[0]
    g = _GAP
    C = np.ones((slots, L + 1, TRIG_CHUNK))
    S = np.zeros((slots, L + 1, TRIG_CHUNK))
    Lb = np.zeros((slots, L + 1, 12, TRIG_CHUNK))
    Lt = np.zeros((slots, 12 + 1, TRIG_CHUNK))
    stack = np.zeros((slots, TREE_STACK + g), dtype=np.int64)
    Tw = np.zeros((slots, B + 1, 4, 4))
    cw = np.zeros((slots, B + g, 3))
    ow = np.zeros((slots, B + 1, 16))  # world boxes: statics copied once, moving ones per configuration
    ws = np.zeros((slots, WS_SIZE + g))
    for t in range(slots):
        for k in range(B - Bm):
            Tw[t, Bm + k] = plan.static_T[k]
            cw[t, Bm + k] = plan.static_center[k]
        for b in range(Bm):
            Tw[t, b, 3, 3] = 1.0
        for b in range(Bm, B):
            for i in range(15):
                ow[t, b, i] = plan.obb[b, i]
    return C, S, Lb, Lt, stack, Tw, cw, ow, ws


@njit(**_NB)
def _slot(buf, t):
    """Thread ``t``'s buffers (views): C, S, L = (link poses, FK scratch, tree-descent stack), Tw, cw, ow, ws."""
    C, S, Lb, Lt, stack, Tw, cw, ow, ws = buf
    L = C.shape[1] - 1
    B = Tw.shape[1] - 1
    return (C[t, :L], S[t, :L], (Lb[t, :L], Lt[t, :12], stack[t, :TREE_STACK]), Tw[t, :B], cw[t, :B],
            ow[t, :B], ws[t, :WS_SIZE])


@njit(**_NBK)
def _lb2(rad, cw, a, b, lim):
    """True when the bounding spheres (centres cw, radii rad) of a and b are more than lim apart."""
    dx = cw[a, 0] - cw[b, 0]
    dy = cw[a, 1] - cw[b, 1]
    dz = cw[a, 2] - cw[b, 2]
    dd = dx * dx + dy * dy + dz * dz
    r = rad[a] + rad[b] + lim
    return dd > r * r


@njit(**_NBK)
def _lb(rad, cw, a, b):
    """Lower bound [m] of the signed distance of a and b from their bounding spheres."""
    dx = cw[a, 0] - cw[b, 0]
    dy = cw[a, 1] - cw[b, 1]
    dz = cw[a, 2] - cw[b, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) - rad[a] - rad[b]


@njit(**_NBK)
def _obb_world(ow, Tw, o, b):
    """Fill ow[b] (world box) from Tw[b] and the body-frame box o[b] if not done for this
    configuration (ow[b, 15] != 0; static bodies' boxes are filled once, with 0)."""
    if ow[b, 15] != 0.0:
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
def _obb_pair_gap(ow, Tw, obb, a, b, thr, sc):
    _obb_world(ow, Tw, obb, a)
    _obb_world(ow, Tw, obb, b)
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
def _any_range(rows, kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws):
    lim = margin + CONTACT_TOL
    pairs = plan.pairs
    dyn = plan.dyn
    rad = pk.body_radius
    obb = plan.obb
    sc = ws[_SC:]
    c0, c1 = _next_chunk(rows, kin, C, S, L)
    while c0 < c1:
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            hit = False
            for k in range(dyn.shape[0]):
                p = dyn[k]
                a = pairs[p, 0]
                b = pairs[p, 1]
                if _lb2(rad, cw, a, b, lim):
                    continue
                if _obb_pair_gap(ow, Tw, obb, a, b, lim + OBB_SLACK, sc) > lim + OBB_SLACK:
                    continue
                if _intersect(pk, a, Tw[a], b, Tw[b], margin, ws):
                    hit = True
                    break
            if not hit and plan.t_first.shape[0] > 0:
                hit = _world_hit(pk, plan, margin, lim, Tw, cw, ow, ws, sc, L[2])
            out[n] = hit
        c0, c1 = _next_chunk(rows, kin, C, S, L)


@njit(**_NB)
def any_collision_nb(Q, bounds, claims, kin, pk, plan, margin, buf):
    out = np.zeros(Q.shape[0], dtype=np.bool_)
    C, S, L, Tw, cw, ow, ws = _slot(buf, 0)
    _any_range(_rows(Q, bounds, claims), kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws)
    return out


@njit(**_NB)
def _thread_slot(pk, buf, t):
    """:func:`_slot` ``t`` for a thread of a parallel driver, its core's caches warmed first.

    The thread often starts on a core whose caches hold none of the ~100 KB
    of support table per hull it then reads at random; one streamed pass
    over the tables and hull vertices costs less than those misses (Panda
    check on 2 threads after a serial call: 1.48-1.61x -> 1.63-1.71x, beside
    a compute-only loop at 1.84-1.91x). The checksum goes to ``ws[0]`` (GJK
    scratch) so that the reads are kept.
    """
    slot = _slot(buf, t)
    d = pk.dir_vertex
    acc = 0.0
    for h in range(d.shape[0]):
        for i in range(0, d.shape[1], 16):  # 16 int32 = 64 bytes
            acc += d[h, i]
    v = pk.vertices
    for i in range(0, v.shape[0], 2):  # 2 rows = 48 bytes
        acc += v[i, 0]
    slot[6][0] = acc
    return slot


@njit(**_NB)
def _workers(N, nthreads):
    """Threads worth starting for N configurations: at most one per block (:mod:`fieldplan.collision.work_sharing`)."""
    return max(1, min(nthreads, (N + BLOCK - 1) // BLOCK))


@njit(**_NBP)
def any_collision_par_nb(Q, bounds, claims, kin, pk, plan, margin, nthreads, buf):
    out = np.zeros(Q.shape[0], dtype=np.bool_)
    for _t in prange(_workers(Q.shape[0], nthreads)):
        C, S, L, Tw, cw, ow, ws = _thread_slot(pk, buf, _t)
        _any_range(_rows(Q, bounds, claims), kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws)
    return out


@njit(**_NBK)
def _pairs_range(rows, kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws):
    lim = margin + CONTACT_TOL
    pairs = plan.pairs
    rad = pk.body_radius
    obb = plan.obb
    sc = ws[_SC:]
    c0, c1 = _next_chunk(rows, kin, C, S, L)
    while c0 < c1:
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            for p in range(pairs.shape[0]):
                a = pairs[p, 0]
                b = pairs[p, 1]
                if _lb2(rad, cw, a, b, lim) or _obb_pair_gap(ow, Tw, obb, a, b, lim + OBB_SLACK, sc) > lim + OBB_SLACK:
                    out[n, p] = False
                else:
                    out[n, p] = _intersect(pk, a, Tw[a], b, Tw[b], margin, ws)
        c0, c1 = _next_chunk(rows, kin, C, S, L)


@njit(**_NB)
def pair_collisions_nb(Q, bounds, claims, kin, pk, plan, margin, buf):
    out = np.zeros((Q.shape[0], plan.pairs.shape[0]), dtype=np.bool_)
    C, S, L, Tw, cw, ow, ws = _slot(buf, 0)
    _pairs_range(_rows(Q, bounds, claims), kin, pk, plan, margin, out, C, S, L, Tw, cw, ow, ws)
    return out


# ---------------------------------------------------------------------------
# Distances
# ---------------------------------------------------------------------------


@njit(**_NBK)
def _sift_down(heap, key, n, i):
    """Restore the min-heap order of heap[:n] (entries index ``key``) below position i."""
    while True:
        c = 2 * i + 1
        if c >= n:
            return
        if c + 1 < n and key[heap[c + 1]] < key[heap[c]]:
            c += 1
        if key[heap[c]] >= key[heap[i]]:
            return
        heap[i], heap[c] = heap[c], heap[i]
        i = c


@njit(**_NBK)
def _nearest_range(rows, kin, pk, plan, rates, rmax, limit, signed, stop, d_out, i_out, dm_out,
                   pa_out, pb_out, C, S, L, Tw, cw, ow, ws, key, cand):
    """:func:`_nearest` for the configurations claimed through ``rows`` (witnesses to pa_out[n], pb_out[n])."""
    sc = ws[_SC:]
    c0, c1 = _next_chunk(rows, kin, C, S, L)
    while c0 < c1:
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            pa = pa_out[n]
            pb = pb_out[n]
            best, bi, dm = _nearest(pk, plan, Tw, cw, ow, ws, sc, L[2], rates, rmax, limit, signed,
                                    stop, key, cand, pa, pb)
            d_out[n] = best
            i_out[n] = bi
            dm_out[n] = dm
            if bi < 0:
                for c in range(3):
                    pa[c] = np.nan
                    pb[c] = np.nan
        c0, c1 = _next_chunk(rows, kin, C, S, L)


@njit(**_NB)
def min_distance_nb(Q, bounds, claims, kin, pk, plan, buf):
    N, P = Q.shape[0], plan.pairs.shape[0]
    d, idx, dm = np.empty(N), np.empty(N, dtype=np.int64), np.empty(N)
    pa, pb = np.empty((N, 3)), np.empty((N, 3))
    C, S, L, Tw, cw, ow, ws = _slot(buf, 0)
    _nearest_range(_rows(Q, bounds, claims), kin, pk, plan, np.ones(P), plan.m_world * 1.0, 0.0, True, False,
                   d, idx, dm, pa, pb, C, S, L, Tw, cw, ow, ws, np.empty(P), np.empty(P, np.int64))
    return d, idx, pa, pb


@njit(**_NBP)
def min_distance_par_nb(Q, bounds, claims, kin, pk, plan, nthreads, buf):
    N, P = Q.shape[0], plan.pairs.shape[0]
    d, idx, dm = np.empty(N), np.empty(N, dtype=np.int64), np.empty(N)
    pa, pb = np.empty((N, 3)), np.empty((N, 3))
    rates = np.ones(P)
    rmax = plan.m_world * 1.0
    for _t in prange(_workers(N, nthreads)):
        C, S, L, Tw, cw, ow, ws = _thread_slot(pk, buf, _t)
        _nearest_range(_rows(Q, bounds, claims), kin, pk, plan, rates, rmax, 0.0, True, False,
                       d, idx, dm, pa, pb, C, S, L, Tw, cw, ow, ws, np.empty(P), np.empty(P, np.int64))
    return d, idx, pa, pb


@njit(**_NB)
def clearance_radius_nb(Q, bounds, claims, kin, pk, plan, rates, limit, buf):
    N = Q.shape[0]
    radius = np.empty(N)
    dmin = np.empty(N)
    rmax = np.zeros(plan.m_world.shape[0])
    for k in range(plan.t_pair.shape[0]):
        for m in range(rmax.shape[0]):
            p = plan.t_pair[k, m]
            if p >= 0:
                rmax[m] = max(rmax[m], rates[p])
    P = plan.pairs.shape[0]
    C, S, L, Tw, cw, ow, ws = _slot(buf, 0)
    _nearest_range(_rows(Q, bounds, claims), kin, pk, plan, rates, rmax, limit, False, True, radius,
                   np.empty(N, np.int64), dmin, np.empty((N, 3)), np.empty((N, 3)), C, S, L, Tw, cw, ow, ws,
                   np.empty(P), np.empty(P, np.int64))
    return radius, dmin


@njit(**_NBK)
def _all_range(rows, kin, pk, plan, cutoff, d, pa, pb, C, S, L, Tw, cw, ow, ws):
    """Signed distance of every pair whose bounding spheres are within cutoff[p] [m]
    (the others: inf, NaN witnesses), for the configurations claimed through ``rows``."""
    pairs = plan.pairs
    rad = pk.body_radius
    c0, c1 = _next_chunk(rows, kin, C, S, L)
    while c0 < c1:
        for n in range(c0, c1):
            _setup(n, n - c0, kin, C, S, L[0], pk, plan, Tw, cw, ow)
            for p in range(pairs.shape[0]):
                a = pairs[p, 0]
                b = pairs[p, 1]
                if cutoff[p] < np.inf and _lb2(rad, cw, a, b, cutoff[p]):
                    d[n, p] = np.inf
                    for c in range(3):
                        pa[n, p, c] = np.nan
                        pb[n, p, c] = np.nan
                    continue
                _st, dd, pax, pay, paz, pbx, pby, pbz = _distance_inline(
                    pk, a, Tw[a], b, Tw[b], True, np.inf, ws
                )
                d[n, p] = dd
                pa[n, p, 0], pa[n, p, 1], pa[n, p, 2] = pax, pay, paz
                pb[n, p, 0], pb[n, p, 1], pb[n, p, 2] = pbx, pby, pbz
        c0, c1 = _next_chunk(rows, kin, C, S, L)


@njit(**_NB)
def all_distances_nb(Q, bounds, claims, kin, pk, plan, cutoff, buf):
    N, P = Q.shape[0], plan.pairs.shape[0]
    d, pa, pb = np.empty((N, P)), np.empty((N, P, 3)), np.empty((N, P, 3))
    C, S, L, Tw, cw, ow, ws = _slot(buf, 0)
    _all_range(_rows(Q, bounds, claims), kin, pk, plan, cutoff, d, pa, pb, C, S, L, Tw, cw, ow, ws)
    return d, pa, pb


@njit(**_NBP)
def all_distances_par_nb(Q, bounds, claims, kin, pk, plan, cutoff, nthreads, buf):
    N, P = Q.shape[0], plan.pairs.shape[0]
    d, pa, pb = np.empty((N, P)), np.empty((N, P, 3)), np.empty((N, P, 3))
    for _t in prange(_workers(N, nthreads)):
        C, S, L, Tw, cw, ow, ws = _thread_slot(pk, buf, _t)
        _all_range(_rows(Q, bounds, claims), kin, pk, plan, cutoff, d, pa, pb, C, S, L, Tw, cw, ow, ws)
    return d, pa, pb


# ---------------------------------------------------------------------------
# Python entry points (Q must be (N, n_dof) C-contiguous float64)
#
# Every driver checks each configuration as it copies it in: a value that is
# not finite or lies outside ``bounds`` (2, n_dof) = (lowest, highest), or
# (-inf, inf) when None, skips its block and the call raises
# ConfigurationError. No separate pass over Q is made.
# ---------------------------------------------------------------------------


def buffers(kin_arrays, packed_arrays, plan: BatchPlan, threads: int = 1):
    """Working buffers of the drivers for ``plan``, for up to ``threads`` threads, static bodies filled in.

    Making them copies every static body's pose, centre and box once per
    thread (for a point cloud of 100,000 spheres, about 25 MB each), so a
    caller issuing many queries makes them once and passes them to every
    call (see :func:`ensure_buffers`). One set serves one call at a time.
    """
    return _scratch(packed_arrays, plan, kin_arrays, max(1, threads))


def slots(buf) -> int:
    """How many threads the buffers ``buf`` of :func:`buffers` serve."""
    return buf[0].shape[0]


def ensure_buffers(buf, threads: int, kin_arrays, packed_arrays, plan: BatchPlan):
    """``buf`` if it serves ``threads`` threads (None: no buffers yet), else new buffers that do."""
    if buf is not None and slots(buf) >= max(1, threads):
        return buf
    return buffers(kin_arrays, packed_arrays, plan, threads)


def threads_for(parallel: bool, n_configurations: int) -> int:
    """Threads of a driver call: numba's current count when ``parallel``, more than one, and the
    configurations fill more than one block; else 0 (the serial driver: one block leaves the
    other threads idle, and starting them costs ~30 µs)."""
    n = numba.get_num_threads() if parallel and n_configurations > BLOCK else 1
    return n if n > 1 else 0


def _run(serial, threaded, Q, kin_arrays, packed_arrays, plan, extra, parallel, buf, bounds):
    """One driver call: ``serial(Q, bounds, claims, kin, pk, plan, *extra, buf)``, or ``threaded``
    with the thread count before ``buf`` when :func:`threads_for` says so (None: serial only).

    ``bounds`` None checks finiteness only. Raises ConfigurationError when a
    driver refused a configuration.
    """
    n_dof = Q.shape[1]
    if bounds is None:
        bounds = np.array([np.full(n_dof, -np.inf), np.full(n_dof, np.inf)])
    claims = np.zeros(2, dtype=np.int64)  # next unclaimed row, refused-block flag (see next_block)
    threads = threads_for(parallel, Q.shape[0]) if threaded is not None else 0
    buf = ensure_buffers(buf, threads, kin_arrays, packed_arrays, plan)
    args = (Q, bounds, claims, kin_arrays, packed_arrays, plan, *extra)
    out = threaded(*args, threads, buf) if threads else serial(*args, buf)
    if claims[1]:
        raise ConfigurationError("a configuration is not finite or lies outside its joint bounds")
    return out


def any_collision(Q, kin_arrays, packed_arrays, plan: BatchPlan, margin: float, parallel=False, buf=None,
                  bounds=None):
    """(N,) bool: some pair within ``margin`` + CONTACT_TOL. ``buf``: from :func:`buffers` (or made here)."""
    return _run(any_collision_nb, any_collision_par_nb, Q, kin_arrays, packed_arrays, plan, (float(margin),),
                parallel, buf, bounds)


def pair_collisions(Q, kin_arrays, packed_arrays, plan: BatchPlan, margin: float, buf=None, bounds=None):
    """(N, P) bool per pair."""
    return _run(pair_collisions_nb, None, Q, kin_arrays, packed_arrays, plan, (float(margin),), False, buf, bounds)


def min_distance(Q, kin_arrays, packed_arrays, plan: BatchPlan, parallel=False, buf=None, bounds=None):
    """d (N,), pair index (N,), pA (N, 3), pB (N, 3)."""
    return _run(min_distance_nb, min_distance_par_nb, Q, kin_arrays, packed_arrays, plan, (), parallel, buf, bounds)


def clearance_radius(Q, kin_arrays, packed_arrays, plan: BatchPlan, rates, limit: float, buf=None, bounds=None):
    """radius (N,) = min_p (d_p - limit) / rates_p (<= 0: collision), dmin (N,) smallest exact distance.

    ``rates`` (P,) > 0 [m per unit of motion], one per pair of the plan.
    """
    return _run(clearance_radius_nb, None, Q, kin_arrays, packed_arrays, plan, (rates, float(limit)), False, buf,
                bounds)


def all_distances(Q, kin_arrays, packed_arrays, plan: BatchPlan, parallel=False, cutoff=None, buf=None,
                  bounds=None):
    """d (N, P), pA (N, P, 3), pB (N, P, 3).

    ``cutoff`` (P,) [m] or None (inf): a pair whose bounding spheres are
    farther apart than its cutoff in a configuration is not evaluated
    there: d = inf, witnesses NaN.
    """
    c = np.full(plan.pairs.shape[0], np.inf) if cutoff is None else np.array(cutoff, dtype=np.float64)  # own writable copy: one compiled signature
    return _run(all_distances_nb, all_distances_par_nb, Q, kin_arrays, packed_arrays, plan, (c,), parallel, buf,
                bounds)
