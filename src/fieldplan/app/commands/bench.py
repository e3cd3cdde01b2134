"""``fieldplan bench``: the self-collision benchmark against the installed peers."""

from __future__ import annotations

import argparse

from ..bench import format_table, robot_names, run_self_collision_bench
from .common import EXIT_OK, UsageError, existing, seed
from .output import print_json
from .progress import Progress


def add_parser(sub, parents: list[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("bench", parents=parents, help="self-collision benchmark against peers",
                       description="Time fieldplan check_batch and distance_batch on N random "
                                   "configurations (one thread) against the installed peers on the "
                                   "same configurations and hulls: coal + pinocchio, pybullet. "
                                   "Prints configs/s, ratios and agreement.")
    p.add_argument("--n", type=int, default=2000, metavar="N",
                   help="random configurations within the joint limits (default 2000)")
    p.add_argument("--robot", default="demo", metavar="NAME|URDF",
                   help=f"one of {', '.join(robot_names())} (demo: the bundled arm, the default; "
                        "panda, ur5: from example-robot-data, with their SRDF), or a URDF file of "
                        "your own (with --srdf and --package-dir)")
    p.add_argument("--srdf", metavar="FILE",
                   help="SRDF whose <disable_collisions> pairs are not checked (default: the "
                        "named robot's own; none for a URDF file)")
    p.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                   help="folder holding ROS packages for package:// mesh URIs; repeat for several")
    p.add_argument("--peers", nargs="*", choices=("coal", "pybullet"), default=None,
                   help="peers to run (default: every installed one)")
    p.add_argument("--seed", type=seed, default=0, help="random seed of the configurations")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.n < 1:
        raise UsageError(f"--n must be a positive number of configurations, got {args.n}")
    with Progress("bench", total=1.0) as bar:
        res = run_self_collision_bench(robot=args.robot, srdf=args.srdf and existing(args.srdf, "SRDF"),
                                       package_dirs=args.package_dir, n=args.n, seed=args.seed,
                                       peers=args.peers, progress=bar.callback)
    if args.json:
        print_json(res)
    else:
        print(format_table(res))
    return EXIT_OK
