"""Robot-vs-world throughput on MotionBenchMaker scenes: fieldplan vs pinocchio + coal.

Panda (example-robot-data, SRDF pairs) in one scene of each MBM family, the
full check (self + world), same shapes and configurations in this process,
single thread; then the cost as 1, 10 and 100 extra boxes are added, and
as a sensed point cloud (1 cm spheres on a 1 cm grid over the floor around
the robot, plus a wall in front of it) grows from 1,000 to 100,000 points
(with, for the cloud, fieldplan's speed-up on all threads).
Per scene, fieldplan and coal run interleaved for three rounds; rates are
from the median round and ratios are medians of the per-round ratios:

    python benchmarks/world_collision.py [--n 10000] [--archive PATH] [--no-clouds]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from common import MBM_ARCHIVE, best_of, random_configurations

from fieldplan import _core
from fieldplan.app.bench import interleaved_times, median_ratio
from fieldplan.app.peers import CoalPeer
from fieldplan.collision import CollisionChecker
from fieldplan.geometry.scene import Box, PointCloud, Scene
from fieldplan.io.moveit import iter_mbm_problems, load_planning_scene
from fieldplan.robot.example_robots import robot_files


def rates(checker, Q, with_coal=True, rounds=3):
    """Configurations/s of fieldplan's boolean and distance queries (``fb``, ``fd``) and,
    with coal, coal's (``cb``, ``cd``) and the ratios ``rb``, ``rd`` (medians over rounds)."""
    checker.check_batch(Q[:8]), checker.distance_batch(Q[:8])
    calls = {"fb": lambda: checker.check_batch(Q), "fd": lambda: checker.distance_batch(Q)}
    if with_coal:
        peer = CoalPeer(checker)
        Qp = [peer.configuration(q) for q in Q]
        calls["cb"] = lambda: [peer.in_collision(q) for q in Qp]
        calls["cd"] = lambda: [peer.min_distance(q) for q in Qp]
    times = interleaved_times(calls, rounds)
    out = {k: len(Q) / np.median(t) for k, t in times.items()}
    if with_coal:
        out["rb"] = median_ratio(times["cb"], times["fb"])
        out["rd"] = median_ratio(times["cd"], times["fd"])
    return out


def thread_speedups(checker, Q, rounds=7) -> tuple[float, float]:
    """All threads against one for the boolean and the distance query: medians of per-round
    ratios, each round a serial call then a parallel one."""
    calls = {
        "b1": lambda: checker.check_batch(Q), "bN": lambda: checker.check_batch(Q, parallel=True),
        "d1": lambda: checker.distance_batch(Q), "dN": lambda: checker.distance_batch(Q, parallel=True),
    }
    for fn in calls.values():
        fn()
    t = interleaved_times(calls, rounds)
    return median_ratio(t["b1"], t["bN"]), median_ratio(t["d1"], t["dN"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="configurations per scene")
    ap.add_argument("--archive", type=Path, default=MBM_ARCHIVE, help="MBM problems.tar.bz2")
    ap.add_argument("--no-clouds", action="store_true", help="skip the point-cloud part")
    args = ap.parse_args(argv)

    urdf, srdf = robot_files("panda")
    checker = CollisionChecker(urdf, srdf=srdf)
    Q = random_configurations(checker, args.n)
    print(f"Panda, {args.n} configurations per scene, single thread, self + world pairs")
    print(f"{'family':<18} {'pairs':>5} {'in coll.':>8} {'fp bool/s':>11} {'coal bool/s':>11} {'ratio':>6}"
          f" {'fp dist/s':>10} {'coal dist/s':>11} {'ratio':>6}")
    first_scene = None
    for problem in iter_mbm_problems(args.archive, limit=1):
        scene = load_planning_scene(problem.scene)
        first_scene = first_scene or scene
        checker.set_scene(scene)
        frac = checker.check_batch(Q).mean()
        r = rates(checker, Q)
        print(f"{problem.family:<18} {len(checker.pairs()):>5} {frac:>8.1%} {r['fb']:>11,.0f} {r['cb']:>11,.0f} "
              f"{r['rb']:>5.1f}x {r['fd']:>10,.0f} {r['cd']:>11,.0f} {r['rd']:>5.1f}x")

    print("cost as boxes are added far from the robot's reach boundary (first scene + k boxes):")
    rng = np.random.default_rng(1)
    for k in (0, 1, 10, 100):
        scene = first_scene.copy()
        for i in range(k):
            angle = rng.uniform(0, 2 * np.pi)
            r = rng.uniform(1.3, 2.5)
            scene.add(f"extra{i}", Box((0.1, 0.1, 0.1)), position=(r * np.cos(angle), r * np.sin(angle), rng.uniform(0, 1)))
        checker.set_scene(scene)
        r = rates(checker, Q[:2000], with_coal=k <= 10)
        print(f"  +{k:>3} boxes: fieldplan {1e6 / r['fb']:6.2f} us/bool {1e6 / r['fd']:6.2f} us/dist"
              + (f"   coal {1e6 / r['cb']:6.2f} us/bool {1e6 / r['cd']:6.2f} us/dist" if k <= 10 else ""))
    if not args.no_clouds:
        clouds(checker, Q)
    return 0


def floor_and_wall(n: int) -> np.ndarray:
    """About n points (n, 3) [m] 1 cm apart: a floor square around the robot and a wall at x = 0.6 m."""
    rng = np.random.default_rng(n)
    side = int(np.sqrt(0.8 * n))
    g = (np.arange(side) - side / 2) * 0.01
    floor = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    floor = np.c_[floor, np.full(len(floor), -0.02)]
    m = n - len(floor)
    wall = np.c_[np.full(m, 0.6), rng.uniform(-0.5, 0.5, m), rng.uniform(0.0, 0.8, m)]
    return np.concatenate([floor, wall]) + rng.normal(0, 1e-3, (n, 3))


class CoalCloudPeer:
    """pinocchio + coal the way one would check a cloud with them: self pairs through
    pinocchio, each link against a coal ``DynamicAABBTreeCollisionManager`` of the
    cloud's spheres (built once)."""

    def __init__(self, self_peer: CoalPeer, checker, points: np.ndarray, radius: float):
        import coal

        self.coal = coal
        self.peer = self_peer  # a CoalPeer(scope="self") made before the cloud was added
        g = self.peer.geom
        self.links = [(g.getGeometryId(n), coal.CollisionObject(g.geometryObjects[g.getGeometryId(n)].geometry))
                      for n in checker.body_links]
        self.manager = coal.DynamicAABBTreeCollisionManager()
        self._spheres = [coal.CollisionObject(coal.Sphere(radius), coal.Transform3s(np.eye(3), p)) for p in points]
        for o in self._spheres:
            self.manager.registerObject(o)
        self.manager.setup()

    def _place(self):
        for gid, obj in self.links:
            obj.setTransform(self.peer.geom_data.oMg[gid])
            obj.computeAABB()

    def in_collision(self, q_pin) -> bool:
        if self.peer.in_collision(q_pin):
            return True
        self.peer.pin.updateGeometryPlacements(self.peer.model, self.peer.data, self.peer.geom,
                                               self.peer.geom_data, q_pin)
        self._place()
        for _, obj in self.links:
            cb = self.coal.CollisionCallBackDefault()
            self.manager.collide(obj, cb)
            if cb.data.result.isCollision():
                return True
        return False

    def min_distance(self, q_pin) -> float:
        d = self.peer.min_distance(q_pin)[0]  # also places the geometry
        self._place()
        for _, obj in self.links:
            cb = self.coal.DistanceCallBackDefault()
            self.manager.distance(obj, cb)
            d = min(d, cb.data.result.min_distance)
        return d


def clouds(checker, Q) -> None:
    """Cost of self + world queries as the cloud grows, against coal's broad-phase tree."""
    checker.set_scene(None)
    self_peer = CoalPeer(checker, scope="self")
    print(f"point cloud (1 cm spheres, 1 cm apart; floor square around the robot + a wall), {len(Q):,} "
          "configurations (coal: 500 for bool, 50 for distance):", flush=True)
    for n in (1_000, 10_000, 100_000):
        points = floor_and_wall(n)
        scene = Scene()
        scene.add("cloud", PointCloud(points, 0.01))
        t = time.perf_counter()
        checker.set_scene(scene)
        setup = time.perf_counter() - t
        r = rates(checker, Q, with_coal=False)
        fb, fd = r["fb"], r["fd"]
        one = best_of(lambda: [checker.check_collision(q) for q in Q[:200]]) / 200  # one configuration per call
        tb, td = thread_speedups(checker, Q)
        t = time.perf_counter()
        peer = CoalCloudPeer(self_peer, checker, points, 0.01)
        coal_setup = time.perf_counter() - t
        Qp = [peer.peer.configuration(q) for q in Q[:500]]
        hit = [peer.in_collision(q) for q in Qp]
        agree = np.mean(np.array(hit) == checker.check_batch(Q[:500]))
        cb = len(Qp) / best_of(lambda p=peer, qs=Qp: [p.in_collision(q) for q in qs], 1)
        cd = 50 / best_of(lambda p=peer, qs=Qp[:50]: [p.min_distance(q) for q in qs], 1)  # coal's tree distance is slow
        print(f"  {n:>7,} points: setup fieldplan {setup:5.2f} s, coal {coal_setup:5.2f} s, verdicts agree {agree:.1%} | "
              f"bool fieldplan {1e6 / fb:6.2f} us, coal {1e6 / cb:7.1f} us, {fb / cb:4.0f}x | "
              f"dist fieldplan {1e6 / fd:6.2f} us, coal {1e6 / cd:7.1f} us, {fd / cd:4.0f}x | "
              f"check_collision(q) {1e6 * one:6.1f} us per call | "
              f"{_core.num_threads()} threads vs 1: bool {tb:.2f}x, dist {td:.2f}x", flush=True)


if __name__ == "__main__":
    sys.exit(main())
