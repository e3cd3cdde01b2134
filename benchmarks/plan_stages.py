"""Where a plan's time goes: per MotionBenchMaker family, the CPU time of ``plan()`` and its stages.

For each valid problem (start and goal free under the exact hulls) and seed it plans once, timing
the call by the process's CPU time (a loaded machine inflates it far less than wall time, so two
builds run at once on a shared machine compare fairly), and reads ``PlanResult.stage_seconds``
(the planning thread's CPU time per stage of the core) and ``stage_queries`` when the build has
them. It prints, per family and overall, the median and 95th percentile CPU time per plan, how
many were solved and their median path length, then the mean and median CPU time [ms] of each
stage, the mean number of motion queries per stage, and how the plans were found.

Usage::

    python benchmarks/plan_stages.py --limit 12            # 12 problems per family, seed 0
    python benchmarks/plan_stages.py --limit 0             # all 700 problems
    python benchmarks/plan_stages.py --limit 12 --seeds 3 --plan-option clearance_tol=1e-2
"""

from __future__ import annotations

import argparse
import ast
import sys
import time
from collections import defaultdict

import numpy as np

from fieldplan.collision import CollisionChecker
from fieldplan.io.moveit import (
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)
from fieldplan.planning.planner import plan

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from mbm import DEFAULT_ARCHIVE, panda_paths  # noqa: E402

STAGES = ("ends", "straight", "descent", "sampling", "shortcut", "clearance")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--archive", default=DEFAULT_ARCHIVE)
    p.add_argument("--families", nargs="*", default=None)
    p.add_argument("--limit", type=int, default=12, help="problems per family (0: all)")
    p.add_argument("--seeds", type=int, default=1, help="seeds 0..N-1 per problem")
    p.add_argument("--plan-option", action="append", default=[], metavar="NAME=VALUE")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    options = {}
    for item in args.plan_option:
        name, _, value = item.partition("=")
        options[name] = ast.literal_eval(value)
    urdf, srdf = panda_paths()
    checkers: dict[frozenset, CollisionChecker] = {}
    rows: dict[str, list] = defaultdict(list)
    for pr in iter_mbm_problems(args.archive, families=args.families, limit=args.limit or None):
        acm = load_allowed_collision_matrix(pr.scene)
        checker = checkers.get(acm) or checkers.setdefault(
            acm, CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(acm)))
        checker.set_scene(load_planning_scene(pr.scene))
        req = load_motion_request(pr.request, checker.robot, clamp=True)
        if checker.check_collision(req.start) or checker.check_collision(req.goal):
            continue
        for seed in range(args.seeds):
            t0 = time.process_time()
            r = plan(checker, req.start, req.goal, seed=seed, **options)
            cpu = time.process_time() - t0
            how = "fail" if not r.success else r.message.split()[-1]
            rows[pr.family].append((getattr(r, "stage_seconds", {}), getattr(r, "stage_queries", {}), how, cpu,
                                    r.path_length if r.success else np.nan))
    rows["ALL"] = [x for fam in sorted(rows) for x in rows[fam]]
    print("per plan: process CPU time of the whole plan() call [ms] (median, p95), solved, median length [rad];")
    print("then (a build with PlanResult.stage_seconds) the core's stages: mean and median CPU ms, mean queries")
    print(f"{'family':17s} {'n':>4s} {'cpu med':>8s} {'cpu p95':>8s} {'solved':>7s} {'len':>6s}  "
          + " ".join(f"{s:>9s}" for s in STAGES))
    for fam, xs in rows.items():
        cpu = np.array([x[3] for x in xs]) * 1e3
        lengths = np.array([x[4] for x in xs])
        solved = int(np.isfinite(lengths).sum())
        line = (f"{fam:17s} {len(xs):4d} {np.median(cpu):8.2f} {np.percentile(cpu, 95):8.2f} {solved:7d} "
                f"{np.nanmedian(lengths):6.2f}  ")
        if not xs[0][0]:
            print(line)
            continue
        sec = np.array([[x[0].get(s, 0.0) for s in STAGES] for x in xs]) * 1e3
        qs = np.array([[x[1].get(s, 0) for s in STAGES] for x in xs])
        hows: dict[str, int] = defaultdict(int)
        for x in xs:
            hows[x[2]] += 1
        pad = " " * len(line)
        print(line + " ".join(f"{v:9.3f}" for v in sec.mean(axis=0)))
        print(pad[:-8] + "median  " + " ".join(f"{v:9.3f}" for v in np.median(sec, axis=0)))
        print(pad[:-8] + "queries " + " ".join(f"{v:9.0f}" for v in qs.mean(axis=0)) + "  " + repr(dict(hows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
