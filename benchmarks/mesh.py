"""Triangle-mesh obstacles: fieldplan's hierarchy vs pinocchio + coal ``BVHModelOBBRSS``.

The Panda (example-robot-data, SRDF pairs) against one closed torus in front of it, 10,000 and
100,000 triangles, world pairs only, the same configurations in this process, one thread:
batch check and batch distance, fieldplan and coal interleaved for three rounds (rates from the
median round, ratios the medians of the per-round ratios); then the hierarchy's build time
(best of 5) and memory beside the mesh's own arrays (float64 vertices, int32 faces).

Mesh against mesh: the Panda hand's collision mesh as triangles against the same tori at seeded
random poses (a uniform rotation, a translation in a cube around the ring), one pair query per
pose, contact test and signed distance, fieldplan's ``_core`` beside coal's BVHModel-vs-BVHModel
``collide`` / ``distance`` (both called from Python once per pose, interleaved rounds).

Convex decomposition (with ``--decompose``, needs the ``decompose`` extra): CoACD with its
default parameters on the Panda hand's mesh and on a 1,600-triangle ring, cold (an empty cache
directory) and then cached, two runs each:

    python benchmarks/mesh.py [--n 2000] [--pairs 1000] [--decompose]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
import trimesh
from common import random_configurations

from fieldplan import _core
from fieldplan.app.bench import interleaved_times, median_ratio
from fieldplan.app.peers import CoalPeer
from fieldplan.collision import CollisionChecker
from fieldplan.geometry.scene import Scene, TriangleMesh
from fieldplan.robot.example_robots import robot_files

#: (triangles, torus major sections, minor sections): 2 * major * minor triangles.
SIZES = ((10_000, 100, 50), (100_000, 250, 200))


def torus(major: int, minor: int) -> TriangleMesh:
    """A torus of radii 0.25 m and 0.06 m, axis along x: a ring the arm reaches into."""
    t = trimesh.creation.torus(0.25, 0.06, major_sections=major, minor_sections=minor)
    return TriangleMesh(t.vertices @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]]).T, t.faces)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="configurations")
    ap.add_argument("--pairs", type=int, default=1000, help="poses of the mesh-against-mesh pair")
    ap.add_argument("--decompose", action="store_true", help="also time CoACD cold and cached")
    args = ap.parse_args(argv)
    urdf, srdf = robot_files("panda")
    checker = CollisionChecker(urdf, srdf=srdf)
    Q = random_configurations(checker, args.n)
    print(f"Panda, {args.n} configurations, one thread, world pairs, torus at (0.45, 0, 0.45) m")
    print(f"{'triangles':>9} {'in coll.':>8} {'fp bool/s':>10} {'coal bool/s':>11} {'ratio':>6}"
          f" {'fp dist/s':>10} {'coal dist/s':>11} {'ratio':>6}")
    for n_tri, major, minor in SIZES:
        mesh = torus(major, minor)
        scene = Scene()
        scene.add("torus", mesh, position=(0.45, 0.0, 0.45))
        checker.set_scene(scene)
        frac = checker.check_batch(Q, scope="world").mean()
        peer = CoalPeer(checker, scope="world")
        Qp = [peer.configuration(q) for q in Q]
        calls = {
            "fb": lambda: checker.check_batch(Q, scope="world"),
            "fd": lambda: checker.distance_batch(Q, scope="world"),
            "cb": lambda: [peer.in_collision(q) for q in Qp],
            "cd": lambda: [peer.min_distance(q) for q in Qp],
        }
        t = interleaved_times(calls, 3)
        rate = {k: len(Q) / np.median(v) for k, v in t.items()}
        print(f"{len(mesh.faces):>9,} {frac:>8.1%} {rate['fb']:>10,.0f} {rate['cb']:>11,.0f} "
              f"{median_ratio(t['cb'], t['fb']):>5.1f}x {rate['fd']:>10,.0f} {rate['cd']:>11,.0f} "
              f"{median_ratio(t['cd'], t['fd']):>5.1f}x")
    print("hierarchy build (best of 5) and memory:")
    for n_tri, major, minor in SIZES:
        mesh = torus(major, minor)
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            bodies = _core.BodySet.triangle_mesh(mesh.vertices, mesh.faces, mesh.solid)
            best = min(best, time.perf_counter() - t0)
        own, tree = bodies.mesh_memory()
        arrays = mesh.vertices.nbytes + mesh.faces.nbytes
        print(f"  {len(mesh.faces):>7,} triangles: build {best * 1e3:6.1f} ms, hierarchy {tree / 1e6:5.2f} MB, "
              f"mesh arrays {arrays / 1e6:5.2f} MB (hierarchy / arrays {tree / arrays:.2f}; "
              f"with the core's copy of the arrays {(tree + own) / arrays:.2f})")
    mesh_against_mesh(checker, args.pairs)
    if args.decompose:
        decomposition_times(checker)
    return 0


def hand_mesh(checker) -> TriangleMesh:
    from fieldplan.geometry.link_meshes import link_triangles

    return TriangleMesh(*link_triangles(checker.robot.link["panda_hand"]))


def mesh_against_mesh(checker, n: int) -> None:
    """The hand's triangles against each torus at n seeded poses: fieldplan's pair queries beside
    coal's BVHModel pair, rates and ratios (medians over three interleaved rounds)."""
    import coal

    from fieldplan.app.peers import coal_mesh

    hand = hand_mesh(checker)
    sh = _core.BodySet.triangle_mesh(hand.vertices, hand.faces, hand.solid)
    ch = coal_mesh(hand)
    rng = np.random.default_rng(0)
    poses = []
    for _ in range(n):
        q = rng.normal(size=4)
        T = np.eye(4)
        T[:3, :3] = trimesh.transformations.quaternion_matrix(q / np.linalg.norm(q))[:3, :3]
        T[:3, 3] = rng.uniform((-0.1, -0.35, -0.35), (0.1, 0.35, 0.35))
        poses.append(T)
    cposes = [coal.Transform3s(T[:3, :3].copy(), T[:3, 3].copy()) for T in poses]
    print(f"mesh against mesh: the Panda hand ({len(hand.faces):,} triangles) against the torus, {n} poses, one thread")
    print(f"{'triangles':>9} {'in coll.':>8} {'fp bool/s':>10} {'coal bool/s':>11} {'ratio':>6}"
          f" {'fp dist/s':>10} {'coal dist/s':>11} {'ratio':>6}")
    eye = np.eye(4)
    for n_tri, major, minor in SIZES:
        torus_mesh = torus(major, minor)
        st = _core.BodySet.triangle_mesh(torus_mesh.vertices, torus_mesh.faces, torus_mesh.solid)
        ct, cid = coal_mesh(torus_mesh), coal.Transform3s()
        creq, dreq = coal.CollisionRequest(), coal.DistanceRequest()
        frac = np.mean([_core.intersect(sh, 0, T, st, 0, eye, 0.0) for T in poses])
        calls = {
            "fb": lambda: [_core.intersect(sh, 0, T, st, 0, eye, 0.0) for T in poses],
            "fd": lambda: [_core.signed_distance(sh, 0, T, st, 0, eye) for T in poses],
            "cb": lambda: [coal.collide(ch, T, ct, cid, creq, coal.CollisionResult()) for T in cposes],
            "cd": lambda: [coal.distance(ch, T, ct, cid, dreq, coal.DistanceResult()) for T in cposes],
        }
        t = interleaved_times(calls, 3)
        rate = {k: n / np.median(v) for k, v in t.items()}
        print(f"{n_tri:>9,} {frac:>8.1%} {rate['fb']:>10,.0f} {rate['cb']:>11,.0f} "
              f"{median_ratio(t['cb'], t['fb']):>5.1f}x {rate['fd']:>10,.0f} {rate['cd']:>11,.0f} "
              f"{median_ratio(t['cd'], t['fd']):>5.1f}x")


def decomposition_times(checker, runs: int = 2) -> None:
    """CoACD (default parameters) cold, into an empty cache, and then cached: on the Panda hand's
    mesh (nearly convex) and on a 1,600-triangle ring (a torus of radii 0.25 m and 0.06 m)."""
    from fieldplan.geometry.decomposition import decompose

    ring = trimesh.creation.torus(0.25, 0.06, major_sections=40, minor_sections=20)
    for name, (v, f) in (("the Panda hand", (hand_mesh(checker).vertices, hand_mesh(checker).faces)),
                         ("a ring", (ring.vertices, ring.faces))):
        cold, warm = [], []
        for _ in range(runs):
            with tempfile.TemporaryDirectory() as d:
                os.environ["FIELDPLAN_CACHE_DIR"] = d
                t0 = time.perf_counter()
                pieces = decompose(v, f)
                cold.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                decompose(v, f)
                warm.append(time.perf_counter() - t0)
        os.environ.pop("FIELDPLAN_CACHE_DIR")
        print(f"CoACD on {name} ({len(f):,} triangles, default parameters, {len(pieces)} pieces): "
              f"cold {min(cold):.2f}-{max(cold):.2f} s, cached {min(warm) * 1e3:.1f}-{max(warm) * 1e3:.1f} ms "
              f"({runs} runs)")


if __name__ == "__main__":
    raise SystemExit(main())
