"""Self-collision throughput: fieldplan vs pinocchio + coal (same hulls) and PyBullet (its own shapes).

Same robot (example-robot-data Panda with its SRDF by default), same active
pairs, same random configurations, all in this process; fieldplan and coal
run interleaved, round by round. Prints configurations per second (median
round) and fieldplan's ratios to coal (median of the per-round ratios):

    python benchmarks/self_collision.py [--n 10000] [--robot panda|ur5|demo] [--rounds 5] [--thread-rounds 21]

The same runner backs ``fieldplan bench``.
"""

from __future__ import annotations

import argparse
import sys

from fieldplan.app.bench import format_table, robot_names, run_self_collision_bench


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="number of configurations")
    ap.add_argument("--robot", choices=robot_names(), default="panda")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved timing rounds")
    ap.add_argument("--thread-rounds", type=int, default=21, help="rounds of the all-threads speed-up")
    args = ap.parse_args(argv)
    print(format_table(run_self_collision_bench(robot=args.robot, n=args.n, rounds=args.rounds,
                                                thread_rounds=args.thread_rounds)))
    print("targets: check >= 30x coal (moonshot 50x), min distance >= 15x (moonshot 25x), all pairs >= 4x;"
          " all threads >= 1.8x on 2 cores where the machine ceiling allows")
    return 0


if __name__ == "__main__":
    sys.exit(main())
