"""``plan_many`` on all threads against one thread, beside the machine's own ceiling.

Per MotionBenchMaker family, the Panda in the scene of its first valid problem
plans ``--problems`` start/goal pairs drawn at random among collision-free
configurations (seeded). One thread and all threads run interleaved for
``--rounds`` rounds, each beside a compute-only loop as long as the serial run
split over the same threads (the machine ceiling: what the second core gives
right now). The parallel results must equal the serial ones.

Usage::

    python benchmarks/plan_many.py                      # box, table_pick, bookshelf_small
    python benchmarks/plan_many.py --families cage --problems 16
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from common import MBM_ARCHIVE
from mbm import panda_paths

from fieldplan import _core
from fieldplan.app.bench import _ceiling_calls, interleaved_times, median_ratio
from fieldplan.collision import CollisionChecker
from fieldplan.io.moveit import (
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)
from fieldplan.planning.planner import plan_many


def free_pairs(checker, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, n_dof) starts and goals, uniform among collision-free configurations."""
    rng = np.random.default_rng(seed)
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    free: list[np.ndarray] = []
    while len(free) < 2 * n:
        Q = rng.uniform(lo, hi, (256, checker.robot.n_dof))
        free.extend(Q[~checker.check_batch(Q)])
    Q = np.array(free[: 2 * n])
    return Q[:n], Q[n:]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--families", nargs="*", default=["box", "table_pick", "bookshelf_small"])
    p.add_argument("--problems", type=int, default=32)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--time-limit", type=float, default=2.0, help="budget per problem [s]")
    args = p.parse_args(argv)
    urdf, srdf = panda_paths()
    threads = _core.num_threads()
    print(f"plan_many, {args.problems} random problems per scene, {threads} threads vs 1, "
          f"{args.rounds} interleaved rounds (medians)")
    print(f"{'family':18s} {'1 thread s':>10s} {'threads s':>10s} {'speed-up':>9s} {'ceiling':>8s} "
          f"{'solved':>7s} {'same as serial':>14s}")
    with ThreadPoolExecutor(threads) as pool:
        for family in args.families:
            for pr in iter_mbm_problems(MBM_ARCHIVE, families=[family]):
                checker = CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(load_allowed_collision_matrix(pr.scene)))
                checker.set_scene(load_planning_scene(pr.scene))
                req = load_motion_request(pr.request, checker.robot, clamp=True)
                if not (checker.check_collision(req.start) or checker.check_collision(req.goal)):
                    break
            S, G = free_pairs(checker, args.problems, seed=1)
            kw = {"seed": 0, "time_limit": args.time_limit}
            serial = plan_many(checker, S, G, threads=1, **kw)
            parallel = plan_many(checker, S, G, threads=threads, **kw)
            same = all(np.array_equal(a.path, b.path) for a, b in zip(serial, parallel))
            t1 = interleaved_times({"one": lambda: plan_many(checker, S, G, threads=1, **kw)}, 1)["one"]
            calls = {"one": lambda: plan_many(checker, S, G, threads=1, **kw),
                     "all": lambda: plan_many(checker, S, G, threads=threads, **kw),
                     **_ceiling_calls(float(np.median(t1)), threads, pool)}
            times = interleaved_times(calls, args.rounds)
            solved = sum(r.success for r in serial)
            print(f"{family:18s} {np.median(times['one']):10.3f} {np.median(times['all']):10.3f} "
                  f"{median_ratio(times['one'], times['all']):8.2f}x "
                  f"{median_ratio(times['loop'], times['loop, threads']):7.2f}x "
                  f"{solved:3d}/{args.problems:<3d} {'yes' if same else 'NO':>14s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
