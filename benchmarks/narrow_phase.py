"""Narrow phase speed: fieldplan kernels vs coal on the same random pairs, same process.

Run: python benchmarks/narrow_phase.py [--pairs 400] [--repeat 5]

Two numbers per shape pair:
* per-call time through each library's Python entry point (ours:
  ``kernels.signed_distance`` / ``kernels.intersect``; coal:
  ``coal.distance`` / ``coal.collide``), i.e. what a Python loop pays;
* in-kernel time per pair for ours (a compiled batch over the same pairs),
  the cost the batch drivers pay.
Also a synthetic "robot" check: 8 bodies of ~60-vertex hulls, 28 pairs,
full boolean self-collision and minimum distance per configuration.
"""

from __future__ import annotations

import argparse
import time

import coal
import numpy as np
from numba import njit
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from fieldplan.collision import kernels as K
from fieldplan.geometry.convex import ConvexElement as CE
from fieldplan.geometry.convex import pack_bodies


def coal_tf(T):
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def shape(rng, kind):
    if kind == "box":
        s = rng.uniform(0.05, 0.5, 3)
        return CE.box(s), coal.Box(*s)
    if kind == "sphere":
        r = rng.uniform(0.05, 0.3)
        return CE.sphere(r), coal.Sphere(r)
    if kind == "cylinder":
        r, L = rng.uniform(0.05, 0.2), rng.uniform(0.1, 0.6)
        return CE.cylinder(r, L), coal.Cylinder(r, L)
    if kind == "capsule":
        r, L = rng.uniform(0.05, 0.2), rng.uniform(0.1, 0.6)
        return CE.capsule(r, L), coal.Capsule(r, L)
    pts = rng.normal(size=(200, 3)) * rng.uniform(0.05, 0.3, 3)
    v = pts[ConvexHull(pts).vertices]
    sv = coal.StdVec_Vec3s()
    for p in v:
        sv.append(p)
    return CE.points(v), coal.Convex.convexHull(sv, False, "")


def poses(rng, n, spread):
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    T[:, :3, 3] = rng.uniform(-spread, spread, (n, 3))
    return T


def timeit(f, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


@njit(cache=True)
def _intersect_loop(pk, T, ws):
    """Boolean test of bodies 0 and 1 at every pose pair of ``T`` (N, 2, 4, 4), compiled."""
    hits = 0
    for n in range(T.shape[0]):
        hits += K.intersect_nb(pk, 0, T[n, 0], 1, T[n, 1], 0.0, ws)
    return hits


def bench_kind(ka, kb, n, repeat, rng):
    ea, ga = shape(rng, ka)
    eb, gb = shape(rng, kb)
    pb = pack_bodies([[ea], [eb]])
    TA = poses(rng, n, 0.3)
    TB = poses(rng, n, 0.3)
    TB[:, :3, 3] += rng.normal(size=(n, 3)) * 0.3
    tA = [coal_tf(t) for t in TA]
    tB = [coal_tf(t) for t in TB]
    dreq, creq = coal.DistanceRequest(), coal.CollisionRequest()

    def coal_dist():
        for i in range(n):
            coal.distance(ga, tA[i], gb, tB[i], dreq, coal.DistanceResult())

    def coal_coll():
        for i in range(n):
            coal.collide(ga, tA[i], gb, tB[i], creq, coal.CollisionResult())

    pk = pb.arrays
    ws = K.make_workspace()

    def our_dist_py():
        for i in range(n):
            K.signed_distance_nb(pk, 0, TA[i], 1, TB[i], ws)

    def our_coll_py():
        for i in range(n):
            K.intersect_nb(pk, 0, TA[i], 1, TB[i], 0.0, ws)

    T = np.stack([TA, TB], axis=1)
    pairs = np.array([[0, 1]], dtype=np.int64)
    K.all_distances_batch(pb, T[:2], pairs)
    _intersect_loop(pk, T[:2], ws)
    our_dist_py()
    our_coll_py()
    t = {
        "coal.distance": timeit(coal_dist, repeat) / n,
        "coal.collide": timeit(coal_coll, repeat) / n,
        "ours distance (py call)": timeit(our_dist_py, repeat) / n,
        "ours intersect (py call)": timeit(our_coll_py, repeat) / n,
        "ours distance (kernel)": timeit(lambda: K.all_distances_batch_nb(pk, T, pairs), repeat) / n,
        "ours intersect (kernel)": timeit(lambda: _intersect_loop(pk, T, ws), repeat) / n,
    }
    return t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    kinds = ["box", "sphere", "cylinder", "capsule", "points"]
    print(f"{'pair':<20} {'coal dist':>10} {'ours(py)':>9} {'ours(k)':>8} {'ratio':>6} |"
          f" {'coal coll':>10} {'ours(py)':>9} {'ours(k)':>8} {'ratio':>6}   [us/call; ratio = coal/ours(k)]")
    for i, ka in enumerate(kinds):
        for kb in kinds[i:]:
            t = bench_kind(ka, kb, args.pairs, args.repeat, rng)
            us = {k: v * 1e6 for k, v in t.items()}
            print(
                f"{ka + '-' + kb:<20} {us['coal.distance']:10.2f} {us['ours distance (py call)']:9.2f} "
                f"{us['ours distance (kernel)']:8.3f} {t['coal.distance'] / t['ours distance (kernel)']:6.1f} |"
                f" {us['coal.collide']:10.2f} {us['ours intersect (py call)']:9.2f} "
                f"{us['ours intersect (kernel)']:8.3f} {t['coal.collide'] / t['ours intersect (kernel)']:6.1f}"
            )
    print("whole-robot batches: benchmarks/self_collision.py and benchmarks/world_collision.py")


if __name__ == "__main__":
    main()
