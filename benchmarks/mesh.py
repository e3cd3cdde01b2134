"""Triangle-mesh obstacles: fieldplan's hierarchy vs pinocchio + coal ``BVHModelOBBRSS``.

The Panda (example-robot-data, SRDF pairs) against one closed torus in front of it, 10,000 and
100,000 triangles, world pairs only, the same configurations in this process, one thread:
batch check and batch distance, fieldplan and coal interleaved for three rounds (rates from the
median round, ratios the medians of the per-round ratios); then the hierarchy's build time
(best of 5) and memory beside the mesh's own arrays (float64 vertices, int32 faces):

    python benchmarks/mesh.py [--n 2000]
"""

from __future__ import annotations

import argparse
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
