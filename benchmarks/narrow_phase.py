"""Narrow phase speed: fieldplan vs coal on the same random pairs, one call per pair from Python.

Run: python benchmarks/narrow_phase.py [--pairs 400] [--repeat 5]

Per shape pair, the time of a Python loop of single-pair calls: fieldplan's
public ``narrowphase.signed_distance`` / ``narrowphase.intersect`` (with
their argument checks) and the core's own entry points (``_core``), against
``coal.distance`` / ``coal.collide``. Whole-robot queries, where the
per-call overhead is paid once per batch:
benchmarks/self_collision.py and benchmarks/world_collision.py.
"""

from __future__ import annotations

import argparse
import time

import coal
import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from fieldplan import _core
from fieldplan.geometry import narrowphase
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
    s = pb.native
    loops = {
        "coal.distance": lambda: [coal.distance(ga, tA[i], gb, tB[i], dreq, coal.DistanceResult()) for i in range(n)],
        "coal.collide": lambda: [coal.collide(ga, tA[i], gb, tB[i], creq, coal.CollisionResult()) for i in range(n)],
        "distance": lambda: [narrowphase.signed_distance(pb, 0, TA[i], 1, TB[i]) for i in range(n)],
        "intersect": lambda: [narrowphase.intersect(pb, 0, TA[i], 1, TB[i]) for i in range(n)],
        "core distance": lambda: [_core.signed_distance(s, 0, TA[i], s, 1, TB[i]) for i in range(n)],
        "core intersect": lambda: [_core.intersect(s, 0, TA[i], s, 1, TB[i], 0.0) for i in range(n)],
    }
    for f in loops.values():
        f()
    return {k: timeit(f, repeat) / n for k, f in loops.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    kinds = ["box", "sphere", "cylinder", "capsule", "points"]
    print(f"{'pair':<20} {'coal dist':>10} {'ours':>7} {'core':>7} {'ratio':>6} |"
          f" {'coal coll':>10} {'ours':>7} {'core':>7} {'ratio':>6}   [us per call; ratio = coal / core]")
    for i, ka in enumerate(kinds):
        for kb in kinds[i:]:
            t = bench_kind(ka, kb, args.pairs, args.repeat, rng)
            us = {k: v * 1e6 for k, v in t.items()}
            print(
                f"{ka + '-' + kb:<20} {us['coal.distance']:10.2f} {us['distance']:7.2f} {us['core distance']:7.2f} "
                f"{t['coal.distance'] / t['core distance']:6.1f} | {us['coal.collide']:10.2f} {us['intersect']:7.2f} "
                f"{us['core intersect']:7.2f} {t['coal.collide'] / t['core intersect']:6.1f}"
            )


if __name__ == "__main__":
    main()
