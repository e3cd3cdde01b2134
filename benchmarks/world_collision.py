"""Robot-vs-world throughput on MotionBenchMaker scenes: fieldplan vs pinocchio + coal.

Panda (example-robot-data, SRDF pairs) in one scene of each MBM family, the
full check (self + world), same shapes and configurations in this process,
single thread; then the cost as 1, 10 and 100 extra boxes are added:

    python benchmarks/world_collision.py [--n 10000] [--archive PATH]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numba
import numpy as np

from fieldplan.collision import CollisionChecker
from fieldplan.example_robots import robot_files
from fieldplan.moveit import iter_mbm_problems, load_planning_scene
from fieldplan.peers import CoalPeer
from fieldplan.scene import Box

from common import MBM_ARCHIVE, best_of, random_configurations


def rates(checker, Q, with_coal=True):
    """(fieldplan bool, fieldplan distance, coal bool, coal distance) configurations/s."""
    checker.check_batch(Q[:8]), checker.distance_batch(Q[:8])
    n = len(Q)
    fb = n / best_of(lambda: checker.check_batch(Q))
    fd = n / best_of(lambda: checker.distance_batch(Q))
    if not with_coal:
        return fb, fd, np.nan, np.nan
    peer = CoalPeer(checker)
    Qp = [peer.configuration(q) for q in Q]
    cb = n / best_of(lambda: [peer.in_collision(q) for q in Qp], 2)
    cd = n / best_of(lambda: [peer.min_distance(q) for q in Qp], 2)
    return fb, fd, cb, cd


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="configurations per scene")
    ap.add_argument("--archive", type=Path, default=MBM_ARCHIVE, help="MBM problems.tar.bz2")
    args = ap.parse_args(argv)
    numba.set_num_threads(1)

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
        fb, fd, cb, cd = rates(checker, Q)
        print(f"{problem.family:<18} {len(checker.pairs()):>5} {frac:>8.1%} {fb:>11,.0f} {cb:>11,.0f} "
              f"{fb / cb:>5.1f}x {fd:>10,.0f} {cd:>11,.0f} {fd / cd:>5.1f}x")

    print("cost as boxes are added far from the robot's reach boundary (first scene + k boxes):")
    rng = np.random.default_rng(1)
    for k in (0, 1, 10, 100):
        scene = first_scene.copy()
        for i in range(k):
            angle = rng.uniform(0, 2 * np.pi)
            r = rng.uniform(1.3, 2.5)
            scene.add(f"extra{i}", Box((0.1, 0.1, 0.1)), position=(r * np.cos(angle), r * np.sin(angle), rng.uniform(0, 1)))
        checker.set_scene(scene)
        fb, fd, cb, cd = rates(checker, Q[:2000], with_coal=k <= 10)
        print(f"  +{k:>3} boxes: fieldplan {1e6 / fb:6.2f} us/bool {1e6 / fd:6.2f} us/dist"
              + (f"   coal {1e6 / cb:6.2f} us/bool {1e6 / cd:6.2f} us/dist" if k <= 10 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
