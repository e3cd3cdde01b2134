"""Self-collision throughput: fieldplan vs pinocchio + coal (and PyBullet if installed).

Same robot (example-robot-data Panda with its SRDF), same hulls, same active
pairs and the same random configurations, all in this process:

    python benchmarks/self_collision.py [--n 10000] [--robot panda|ur5]

Prints configurations per second for each method and fieldplan's ratio to coal.
"""

from __future__ import annotations

import argparse
import sys

import numba
import numpy as np

from fieldplan.collision import CollisionChecker
from fieldplan.example_robots import ROBOTS, robot_files
from fieldplan.peers import CoalPeer

from common import best_of, random_configurations


def pybullet_rate(urdf: Path, Q: np.ndarray) -> float | None:
    """Configurations/s of PyBullet self-contact queries (its own hulls), or None."""
    try:
        import pybullet as pb
    except ImportError:
        return None
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(urdf), useFixedBase=True, flags=pb.URDF_USE_SELF_COLLISION, physicsClientId=cid)
        joints = [j for j in range(pb.getNumJoints(body, physicsClientId=cid))
                  if pb.getJointInfo(body, j, physicsClientId=cid)[2] != pb.JOINT_FIXED][: Q.shape[1]]
        n = min(len(Q), 2000)

        def run():
            for q in Q[:n]:
                for j, v in zip(joints, q):
                    pb.resetJointState(body, j, v, physicsClientId=cid)
                pb.performCollisionDetection(physicsClientId=cid)
                pb.getContactPoints(body, body, physicsClientId=cid)

        return n / best_of(run, 2)
    finally:
        pb.disconnect(cid)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="number of configurations")
    ap.add_argument("--robot", choices=sorted(ROBOTS), default="panda")
    args = ap.parse_args(argv)

    urdf, srdf = robot_files(args.robot)
    checker = CollisionChecker(urdf, srdf=srdf)
    peer = CoalPeer(checker, scope="self")
    Q = random_configurations(checker, args.n)
    Q_pin = [peer.configuration(q) for q in Q]
    print(f"{args.robot}: {len(checker.pairs('self'))} active pairs, {args.n} configurations, "
          f"{numba.config.NUMBA_NUM_THREADS} cores available")

    rates = {}
    rates["coal computeCollisions"] = args.n / best_of(lambda: [peer.in_collision(q) for q in Q_pin])
    rates["coal computeDistances"] = args.n / best_of(lambda: [peer.min_distance(q) for q in Q_pin])
    rb = pybullet_rate(urdf, Q)
    if rb is not None:
        rates["pybullet contacts (own hulls)"] = rb

    checker.check_batch(Q[:8]), checker.distance_batch(Q[:8]), checker.pair_distances(Q[:8])
    checker.check_batch(Q[:8], parallel=True), checker.distance_batch(Q[:8], parallel=True)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    rates["fieldplan check_batch, 1 thread"] = args.n / best_of(lambda: checker.check_batch(Q, scope="self"))
    rates["fieldplan distance_batch, 1 thread"] = args.n / best_of(lambda: checker.distance_batch(Q, scope="self"))
    rates["fieldplan pair_distances, 1 thread"] = args.n / best_of(lambda: checker.pair_distances(Q, scope="self"))
    numba.set_num_threads(threads)
    rates[f"fieldplan check_batch, {threads} threads"] = args.n / best_of(
        lambda: checker.check_batch(Q, scope="self", parallel=True))
    rates[f"fieldplan distance_batch, {threads} threads"] = args.n / best_of(
        lambda: checker.distance_batch(Q, scope="self", parallel=True))

    hit, coal_hit = checker.check_batch(Q, scope="self"), np.array([peer.in_collision(q) for q in Q_pin])
    print(f"verdicts agree on {np.mean(hit == coal_hit):.2%} of configurations "
          f"({hit.mean():.1%} in collision)")
    for name, r in rates.items():
        print(f"  {name:<40} {r:>12,.0f} configs/s")
    c_bool, c_dist = rates["coal computeCollisions"], rates["coal computeDistances"]
    print("ratios to coal (single thread):")
    print(f"  boolean        {rates['fieldplan check_batch, 1 thread'] / c_bool:6.1f}x  (target 20x)")
    print(f"  min distance   {rates['fieldplan distance_batch, 1 thread'] / c_dist:6.1f}x  (target 10x)")
    print(f"  all pairs      {rates['fieldplan pair_distances, 1 thread'] / c_dist:6.1f}x  (target 3x)")
    print(f"parallel speed-up: boolean "
          f"{rates[f'fieldplan check_batch, {threads} threads'] / rates['fieldplan check_batch, 1 thread']:.2f}x, "
          f"distance {rates[f'fieldplan distance_batch, {threads} threads'] / rates['fieldplan distance_batch, 1 thread']:.2f}x"
          " (target 1.7x on 2 cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
