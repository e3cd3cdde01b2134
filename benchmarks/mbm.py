"""MotionBenchMaker Panda problems: fieldplan ``plan()`` against OMPL RRTConnect.

Both planners use the same :class:`~fieldplan.collision.CollisionChecker`
(exact hulls of the example-robot-data Panda, its SRDF plus each scene's
allowed-collision matrix), the same certified motion validator
(:func:`fieldplan.planning.motion.segment_is_free`), one thread, and the same time
budget. Every returned path of both planners is re-validated independently
with :func:`fieldplan.planning.motion.path_is_free` (certified, ``bounds="pair"``:
only the checker's public per-pair distances, independent of the compiled
weighted loop both planners use).

Usage::

    python benchmarks/mbm.py --limit 3                # 3 problems per family
    python benchmarks/mbm.py --families box cage --time-limit 5 --planners fieldplan

A problem whose start or goal collides with the exact hulls is *invalid*
(counted, not planned). Start/goal finger values are clamped to the URDF
limits (``load_motion_request(..., clamp=True)``).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import sys
import time
from pathlib import Path

import numpy as np

from fieldplan.collision import CollisionChecker
from fieldplan.io.moveit import (
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)
from fieldplan.planning.motion import path_is_free, segment_is_free
from fieldplan.planning.planner import path_length, plan

REPO = Path(__file__).resolve().parents[1]
DEFAULT_ARCHIVE = REPO.parent / "shared" / "benchmarks" / "mbm_panda" / "problems.tar.bz2"
PLANNERS = ("fieldplan", "ompl")


def panda_paths() -> tuple[Path, Path]:
    dist = importlib.metadata.distribution("example-robot-data")
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "panda_description" in parts and parts[-1] == "panda.urdf":
            urdf = Path(dist.locate_file(f)).resolve()
            srdf = urdf.parent.parent / "srdf" / "panda.srdf"
            return urdf, srdf
    raise SystemExit("example-robot-data has no panda_description/urdf/panda.urdf")


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--archive", type=Path, default=DEFAULT_ARCHIVE)
    p.add_argument("--families", nargs="*", default=None)
    p.add_argument("--limit", type=int, default=None, help="problems per family")
    p.add_argument("--time-limit", type=float, default=10.0, help="budget per problem [s]")
    p.add_argument("--planners", nargs="*", default=list(PLANNERS), choices=PLANNERS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--verbose", action="store_true", help="one line per problem and planner")
    return p.parse_args(argv)


# --------------------------------------------------------------------------- OMPL


def ompl_plan(checker, start, goal, time_limit: float, seed: int):
    """RRTConnect with our validity and certified motion checks; (path|None, raw, time)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) + 1)
    n = checker.robot.n_dof
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    def to_np(s):
        return np.array([s[i] for i in range(n)])

    def valid(s):
        return not checker.check_collision(to_np(s))

    class Certified(ob.MotionValidator):
        def checkMotion(self, s1, s2, *rest):
            return segment_is_free(checker, to_np(s1), to_np(s2)).free

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    mv = Certified(si)
    si.setMotionValidator(mv)
    a, b = space.allocState(), space.allocState()
    for i in range(n):
        a[i], b[i] = float(start[i]), float(goal[i])
    ss.setStartAndGoalStates(a, b)
    planner = og.RRTConnect(si)
    ss.setPlanner(planner)
    t0 = time.perf_counter()
    status = ss.solve(time_limit)
    solved = ss.haveExactSolutionPath()
    if not solved:
        return None, None, time.perf_counter() - t0, str(status)
    raw = ss.getSolutionPath()
    raw_path = np.array([to_np(raw.getState(k)) for k in range(raw.getStateCount())])
    remaining = max(0.0, time_limit - (time.perf_counter() - t0))
    ss.simplifySolution(min(1.0, remaining))
    p = ss.getSolutionPath()
    path = np.array([to_np(p.getState(k)) for k in range(p.getStateCount())])
    return path, raw_path, time.perf_counter() - t0, str(status)


# --------------------------------------------------------------------------- main


def _stats(values):
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(np.median(v)), float(np.percentile(v, 95))


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if not args.archive.is_file():
        print(f"archive not found: {args.archive}", file=sys.stderr)
        return 2
    urdf, srdf = panda_paths()
    problems = list(iter_mbm_problems(args.archive, families=args.families, limit=args.limit))
    try:
        from tqdm import tqdm

        bar = tqdm(total=len(problems), file=sys.stderr, disable=not sys.stderr.isatty())
    except ImportError:
        bar = None
    checkers: dict[frozenset, CollisionChecker] = {}
    rows = []
    for pr in problems:
        acm = load_allowed_collision_matrix(pr.scene)
        checker = checkers.get(acm)
        if checker is None:
            checker = CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(acm))
            checkers[acm] = checker
        checker.set_scene(load_planning_scene(pr.scene))
        req = load_motion_request(pr.request, checker.robot, clamp=True)
        row = {"family": pr.family, "index": pr.index}
        if checker.check_collision(req.start) or checker.check_collision(req.goal):
            row["invalid"] = True
            rows.append(row)
            if bar:
                bar.update()
            continue
        row["invalid"] = False
        for name in args.planners:
            if name == "fieldplan":
                res = plan(checker, req.start, req.goal, time_limit=args.time_limit, seed=args.seed)
                ok = res.success
                path = res.path if ok else None
                raw_len = res.raw_path_length
                t = res.wall_time
                why = res.status.name
            else:
                path, raw, t, why = ompl_plan(checker, req.start, req.goal, args.time_limit, args.seed)
                ok = path is not None
                raw_len = path_length(raw) if ok else math.nan
            valid = None
            if ok:
                valid = path_is_free(checker, path, bounds="pair").free
                ends = np.allclose(path[0], req.start) and np.allclose(path[-1], req.goal)
                valid = valid and ends
            row[name] = {
                "ok": ok, "time": t, "raw": raw_len, "length": path_length(path) if ok else math.nan,
                "valid": valid, "why": why,
            }
            if args.verbose:
                print(
                    f"{pr.family:18s} {pr.index:4d} {name:9s} {'ok ' if ok else 'FAIL'} "
                    f"{t:7.3f}s len {row[name]['length']:.2f} (raw {raw_len:.2f}) "
                    f"valid={valid} {why}",
                    file=sys.stderr,
                    flush=True,
                )
        rows.append(row)
        if bar:
            bar.update()
    if bar:
        bar.close()
    report(rows, args)
    return 0


def report(rows, args) -> None:
    families = sorted({r["family"] for r in rows})
    print(
        f"MotionBenchMaker Panda: {len(rows)} problems, time limit {args.time_limit} s, "
        f"seed {args.seed}, exact hulls, certified motion checks"
    )
    header = (
        f"{'family':18s} {'planner':9s} {'invalid':>7s} {'solved':>9s} {'rate':>6s} "
        f"{'median s':>9s} {'p95 s':>8s} {'raw len':>8s} {'len':>7s} {'colliding':>9s}"
    )
    print(header)
    for fam in families + ["ALL"]:
        sub = [r for r in rows if fam == "ALL" or r["family"] == fam]
        valid = [r for r in sub if not r["invalid"]]
        invalid = len(sub) - len(valid)
        for name in args.planners:
            res = [r[name] for r in valid]
            solved = [x for x in res if x["ok"]]
            med, p95 = _stats([x["time"] for x in res])
            raw = np.nanmedian([x["raw"] for x in solved]) if solved else math.nan
            ln = np.nanmedian([x["length"] for x in solved]) if solved else math.nan
            bad = sum(1 for x in solved if not x["valid"])
            rate = 100.0 * len(solved) / len(valid) if valid else math.nan
            print(
                f"{fam:18s} {name:9s} {invalid:7d} {len(solved):4d}/{len(valid):<4d} {rate:5.1f}% "
                f"{med:9.3f} {p95:8.3f} {raw:8.2f} {ln:7.2f} {bad:9d}"
            )
    print("times: wall clock per problem including smoothing; failures count at their full time.")
    print("len: median joint-space path length [rad] of solved problems (raw: before smoothing).")


if __name__ == "__main__":
    raise SystemExit(main())
