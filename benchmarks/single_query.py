"""One configuration per call, from Python: fieldplan against pinocchio + coal on the same hulls.

How validity checkers (a user's loop, OMPL) call a collision library. Panda
with its SRDF (example-robot-data), the same active pairs and the same random
configurations for both; each round times a loop of single calls of every
engine in turn, and ratios are medians of the per-round ratios:

    python benchmarks/single_query.py [--n 2000] [--rounds 7]

fieldplan: ``check_collision(q)`` and ``distance(q)`` (a frozen
DistanceResult with the pair's names and world witness points); coal:
pinocchio ``computeCollisions(..., stop_at_first_collision=True)`` and
``computeDistances`` on a configuration already in pinocchio's layout.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from common import random_configurations

from fieldplan import CollisionChecker
from fieldplan.app.bench import median_ratio
from fieldplan.app.peers import CoalPeer
from fieldplan.robot.example_robots import robot_files


def per_call(fn, items) -> float:
    t = time.perf_counter()
    for x in items:
        fn(x)
    return (time.perf_counter() - t) / len(items)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="configurations per round")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    urdf, srdf = robot_files("panda")
    checker = CollisionChecker(urdf, srdf=srdf)
    peer = CoalPeer(checker, scope="self")
    Q = list(random_configurations(checker, args.n, seed=1))
    Qp = [peer.configuration(q) for q in Q]  # pinocchio's layout, made outside the timing
    calls = {
        "fieldplan check_collision": (lambda q: checker.check_collision(q, scope="self"), Q),
        "coal computeCollisions": (peer.in_collision, Qp),
        "fieldplan distance": (lambda q: checker.distance(q, scope="self"), Q),
        "coal computeDistances": (peer.min_distance, Qp),
    }
    agree = np.mean([checker.check_collision(q, scope="self") == peer.in_collision(p) for q, p in zip(Q, Qp)])
    for fn, items in calls.values():  # first touches outside the timing
        per_call(fn, items[:50])
    times = {name: np.empty(args.rounds) for name in calls}
    for r in range(args.rounds):
        for name, (fn, items) in calls.items():
            times[name][r] = per_call(fn, items)
    print(f"Panda + SRDF, {len(checker.pairs('self'))} pairs, {args.n} random configurations, "
          f"median of {args.rounds} rounds; verdicts agree on {100 * agree:.1f}%")
    for name, t in times.items():
        print(f"  {name:<28} {1e6 * np.median(t):7.2f} us per call")
    print(f"check:    fieldplan {median_ratio(times['coal computeCollisions'], times['fieldplan check_collision']):.1f}x "
          "faster than pinocchio + coal")
    print(f"distance: fieldplan {median_ratio(times['coal computeDistances'], times['fieldplan distance']):.1f}x "
          "faster than pinocchio + coal")
    print("targets: check_collision <= 3 us, distance <= 6 us per call (aim: >= 5x pinocchio + coal)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
