"""MotionBenchMaker Panda problems: fieldplan ``plan()`` against OMPL RRTConnect.

Both planners see the same robot and scene (exact hulls of the
example-robot-data Panda, its SRDF plus each scene's allowed-collision
matrix), one thread and the same time budget. OMPL's validity checker is
fieldplan's native single-configuration check (``check_collision``), its
motion validator the certified ``segment_is_free``, and its path is
simplified by OMPL's simplifier inside the budget. ``--planners ompl-discrete``
adds OMPL with its own discrete motion validator (samples 1% of the space's
extent apart), the way OMPL is usually run. When ``vamp`` is importable (built by
``../shared/tools/build-vamp.sh``), the ``vamp`` column runs VAMP's RRTConnect and
simplifier on its sphere-model Panda, configured as VAMP's own ``evaluate_mbm.py``
does, on the same problems in the same process; its 7-joint paths get the fingers'
start values and are checked under exact hulls like every other planner's.

Every returned path of every planner is checked twice, independently of the
planner that made it:

* dense: pinocchio + coal on the same hulls, at configurations so close that
  neither any joint moves more than 1 mrad nor (by fieldplan's motion bound)
  any point of a link more than 1 mm between two of them;
* certified: fieldplan's ``path_is_free(..., bounds="pair")``, which uses only
  the checker's public per-pair distances.

Usage::

    python benchmarks/mbm.py --limit 3                # 3 problems per family
    python benchmarks/mbm.py                          # all 700
    python benchmarks/mbm.py --families box cage --planners fieldplan --verbose
    python benchmarks/mbm.py --planners fieldplan --plan-option escape_attempts=1
    python benchmarks/mbm.py --planners fieldplan vamp --throughput   # + problems/s on 1 and all threads

A problem whose start or goal collides with the exact hulls is *invalid*
(counted, not planned). Start/goal finger values are clamped to the URDF
limits (``load_motion_request(..., clamp=True)``).
"""

from __future__ import annotations

import argparse
import ast
import importlib.metadata
import importlib.util
import itertools
import math
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from fieldplan import _core
from fieldplan.app.bench import _ceiling_calls, interleaved_times, median_ratio
from fieldplan.app.peers import CoalPeer
from fieldplan.collision import CollisionChecker
from fieldplan.geometry.scene import Box, Cylinder, Scene, Sphere
from fieldplan.io.moveit import (
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)
from fieldplan.planning.motion import motion_bounds, path_is_free, segment_is_free
from fieldplan.planning.planner import path_length, plan

REPO = Path(__file__).resolve().parents[1]
DEFAULT_ARCHIVE = REPO.parent / "shared" / "benchmarks" / "mbm_panda" / "problems.tar.bz2"
PLANNERS = ("fieldplan", "ompl", "ompl-discrete", "vamp")
#: Dense re-validation: largest joint step [rad] and largest link displacement bound [m] between samples.
DENSE_JOINT_STEP = 1e-3
DENSE_LINK_STEP = 1e-3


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
    p.add_argument("--planners", nargs="*", default=None, choices=PLANNERS,
                   help="default: fieldplan, ompl, and vamp when it is importable")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-dense", action="store_true", help="skip the dense coal re-validation")
    p.add_argument("--verbose", action="store_true", help="one line per problem and planner")
    p.add_argument("--plan-option", action="append", default=[], metavar="NAME=VALUE",
                   help="an option of fieldplan's plan() (repeatable), e.g. escape_attempts=1")
    p.add_argument("--throughput", action="store_true",
                   help="then plan every valid problem again with fieldplan on 1 and on all threads")
    args = p.parse_args(argv)
    if args.planners is None:
        args.planners = ["fieldplan", "ompl"] + (["vamp"] if importlib.util.find_spec("vamp") else [])
    args.vamp = None
    args.plan_options = {}
    for item in args.plan_option:
        name, sep, value = item.partition("=")
        if not sep:
            p.error(f"--plan-option needs NAME=VALUE, got {item!r}")
        args.plan_options[name] = ast.literal_eval(value)
    return args


# --------------------------------------------------------------------------- OMPL


def ompl_plan(checker, start, goal, time_limit: float, seed: int, certified: bool = True):
    """RRTConnect with the native validity check and, when ``certified``, the certified motion
    check; (path | None, raw path, seconds, status)."""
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
    if certified:
        mv = Certified(si)
        si.setMotionValidator(mv)
    a, b = space.allocState(), space.allocState()
    for i in range(n):
        a[i], b[i] = float(start[i]), float(goal[i])
    ss.setStartAndGoalStates(a, b)
    ss.setPlanner(og.RRTConnect(si))
    t0 = time.perf_counter()
    status = ss.solve(time_limit)
    if not ss.haveExactSolutionPath():
        return None, None, time.perf_counter() - t0, str(status)
    raw = ss.getSolutionPath()
    raw_path = np.array([to_np(raw.getState(k)) for k in range(raw.getStateCount())])
    remaining = max(0.0, time_limit - (time.perf_counter() - t0))
    ss.simplifySolution(min(1.0, remaining))
    p = ss.getSolutionPath()
    path = np.array([to_np(p.getState(k)) for k in range(p.getStateCount())])
    return path, raw_path, time.perf_counter() - t0, str(status)


# --------------------------------------------------------------------------- VAMP

VAMP_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
#: Largest excursion [rad] past a joint limit taken as float32 rounding in VAMP's paths.
FLOAT32_SLACK = 1e-5


class VampPeer:
    """VAMP's RRTConnect and simplifier for its sphere-model Panda, with the settings and the
    Halton sampler its ``scripts/evaluate_mbm.py`` uses (reset before every problem)."""

    def __init__(self, robot):
        import vamp

        self.vamp = vamp
        self.module, self.rrtc, self.settings, self.simplify_settings = (
            vamp.configure_robot_and_planner_with_kwargs("panda", "rrtc"))
        self.sampler = self.module.halton()
        names = list(robot.actuated_joint_names)
        self.columns = [names.index(j) for j in VAMP_JOINTS]
        self.lower, self.upper = robot.lower_limits, robot.upper_limits

    def environment(self, family: str, scene: Scene):
        """VAMP's environment of the scene fieldplan loaded, made by VAMP's ``problem_dict_to_vamp``
        (which models cylinders as capsules, and for the box family as boxes around them)."""
        from vamp import transformations as tf

        problem: dict = {"problem": family, "sphere": [], "cylinder": [], "box": []}
        for ob in scene:
            obj = {"name": ob.name, "position": ob.pose[:3, 3].tolist(),
                   "orientation_euler_xyz": tf.euler_from_matrix(ob.pose)}
            shape = ob.shape
            if isinstance(shape, Sphere):
                problem["sphere"].append({**obj, "radius": shape.radius})
            elif isinstance(shape, Cylinder):
                problem["cylinder"].append({**obj, "length": shape.height, "radius": shape.radius})
            elif isinstance(shape, Box):
                problem["box"].append({**obj, "half_extents": [d / 2 for d in shape.size]})
            else:
                raise SystemExit(f"VAMP column: {type(shape).__name__} {ob.name!r} has no VAMP model")
        return self.vamp.problem_dict_to_vamp(problem)

    def plan(self, env, start: np.ndarray, goal: np.ndarray):
        """(path | None, raw path | None, seconds from Python, seconds inside VAMP, status): the
        path in the checker's joints, the other joints held at ``start``'s values."""
        self.sampler.reset()
        t0 = time.perf_counter()
        result = self.rrtc(start[self.columns], [goal[self.columns]], env, self.settings, self.sampler)
        if not result.solved:
            return None, None, time.perf_counter() - t0, 1e-9 * result.nanoseconds, "not solved"
        simple = self.module.simplify(result.path, env, self.simplify_settings, self.sampler)
        t = time.perf_counter() - t0
        inside = 1e-9 * (result.nanoseconds + simple.nanoseconds)
        path, raw = (self._full(p.numpy(), start) for p in (simple.path, result.path))
        if path is None or raw is None:
            return None, None, t, inside, "outside the joint limits"
        return path, raw, t, inside, "solved"

    def _full(self, path7: np.ndarray, start: np.ndarray) -> np.ndarray | None:
        """(K, n_dof) of a (K, 7) VAMP path; VAMP computes in float32, so waypoints up to
        FLOAT32_SLACK outside a joint limit are clipped onto it (None if any lies farther)."""
        full = np.repeat(start[None, :].astype(float), len(path7), axis=0)
        full[:, self.columns] = path7
        clipped = np.clip(full, self.lower, self.upper)
        return clipped if np.abs(clipped - full).max() <= FLOAT32_SLACK else None


# --------------------------------------------------------------------------- validation


def dense_samples(checker, path: np.ndarray) -> np.ndarray:
    """(S, n_dof) configurations along ``path``: consecutive ones differ by at most
    DENSE_JOINT_STEP in every joint, and no link point moves more than DENSE_LINK_STEP
    (fieldplan's motion bound) between them; the waypoints are included."""
    rates = motion_bounds(checker).link_rates  # (n_dof, n_links)
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        dq = np.abs(b - a)
        reach = float((rates.T @ dq).max()) if rates.size else 0.0
        steps = max(1, math.ceil(max(dq.max() / DENSE_JOINT_STEP, reach / DENSE_LINK_STEP)))
        t = np.arange(1, steps + 1)[:, None] / steps
        out.append(a + t * (b - a))
    return np.concatenate(out)


def coal_collides(peer: CoalPeer, Q: np.ndarray) -> int:
    """How many configurations of Q pinocchio + coal find in collision."""
    return sum(peer.in_collision(peer.configuration(q)) for q in Q)


def validate(checker, peer, path, start, goal, dense: bool) -> dict:
    """Independent checks of a returned path: ends, certified (public pair distances), dense coal."""
    ends = bool(np.allclose(path[0], start) and np.allclose(path[-1], goal))
    certified = path_is_free(checker, path, bounds="pair").free
    n_dense = hits = 0
    if dense:
        Q = dense_samples(checker, path)
        n_dense, hits = len(Q), coal_collides(peer, Q)
    return {"ends": ends, "certified": certified, "dense_samples": n_dense, "dense_hits": hits}


# --------------------------------------------------------------------------- main


def _stats(values):
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(np.median(v)), float(np.percentile(v, 95))


def run_planner(name, checker, req, args, vamp_env=None):
    """(ok, path | None, raw length, seconds, why, seconds inside VAMP or nan) of one planner on one request."""
    inside = math.nan
    if name == "fieldplan":
        t0 = time.perf_counter()
        res = plan(checker, req.start, req.goal, time_limit=args.time_limit, seed=args.seed, **args.plan_options)
        t = time.perf_counter() - t0
        ok = res.success
        return ok, res.path if ok else None, res.raw_path_length if ok else math.nan, t, res.status.name, inside
    if name == "vamp":
        path, raw, t, inside, why = args.vamp.plan(vamp_env, req.start, req.goal)
    else:
        path, raw, t, why = ompl_plan(checker, req.start, req.goal, args.time_limit, args.seed,
                                      certified=name == "ompl")
    ok = path is not None
    return ok, path, path_length(raw) if ok else math.nan, t, why, inside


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
    jobs = []  # (acm, scene, start, goal) of every valid problem, for --throughput
    for pr in problems:
        acm = load_allowed_collision_matrix(pr.scene)
        checker = checkers.get(acm)
        if checker is None:
            checker = CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(acm))
            checkers[acm] = checker
        scene = load_planning_scene(pr.scene)
        checker.set_scene(scene)
        req = load_motion_request(pr.request, checker.robot, clamp=True)
        row = {"family": pr.family, "index": pr.index}
        if checker.check_collision(req.start) or checker.check_collision(req.goal):
            row["invalid"] = True
            rows.append(row)
            if bar:
                bar.update()
            continue
        row["invalid"] = False
        jobs.append((acm, scene, req.start, req.goal))
        peer = None if args.no_dense else CoalPeer(checker)
        if "vamp" in args.planners:
            args.vamp = args.vamp or VampPeer(checker.robot)
            vamp_env = args.vamp.environment(pr.family, scene)
        for name in args.planners:
            ok, path, raw_len, t, why, inside = run_planner(name, checker, req, args,
                                                            vamp_env if name == "vamp" else None)
            check = validate(checker, peer, path, req.start, req.goal, not args.no_dense) if ok else None
            row[name] = {"ok": ok, "time": t, "raw": raw_len, "length": path_length(path) if ok else math.nan,
                         "check": check, "why": why, "inside": inside}
            if args.verbose:
                print(f"{pr.family:18s} {pr.index:4d} {name:13s} {'ok ' if ok else 'FAIL'} {1e3 * t:9.2f} ms "
                      f"len {row[name]['length']:.2f} (raw {raw_len:.2f}) {check} {why}", file=sys.stderr, flush=True)
        rows.append(row)
        if bar:
            bar.update()
    if bar:
        bar.close()
    report(rows, args)
    if args.throughput:
        throughput(jobs, urdf, srdf, args)
    return 0


def throughput(jobs, urdf, srdf, args, rounds: int = 3) -> None:
    """Problems per second of fieldplan over every valid problem (``set_scene`` then ``plan``),
    on one thread and on all, interleaved for ``rounds`` rounds beside the machine's ceiling (a
    compute-only loop as long as the one-thread run, split over the same threads). Each thread
    owns its checkers and takes the next problem when done; every path must equal one thread's."""
    threads = _core.num_threads()
    acms = {job[0] for job in jobs}
    owned = [{acm: CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(acm)) for acm in acms}
             for _ in range(threads)]

    def run(n_threads: int) -> list:
        paths: list = [None] * len(jobs)
        taken = itertools.count()

        def worker(mine):
            while (k := next(taken)) < len(jobs):
                acm, scene, start, goal = jobs[k]
                checker = mine[acm]
                checker.set_scene(scene)
                res = plan(checker, start, goal, time_limit=args.time_limit, seed=args.seed, **args.plan_options)
                paths[k] = res.path if res.success else None

        workers = [threading.Thread(target=worker, args=(mine,)) for mine in owned[:n_threads]]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
        return paths

    t0 = time.perf_counter()
    serial = run(1)
    t_one = time.perf_counter() - t0
    same = all((a is None) == (b is None) and (a is None or np.array_equal(a, b))
               for a, b in zip(serial, run(threads)))
    with ThreadPoolExecutor(threads) as pool:
        calls = {"one": lambda: run(1), "all": lambda: run(threads), **_ceiling_calls(t_one, threads, pool)}
        times = interleaved_times(calls, rounds)
    one, many = len(jobs) / times["one"], len(jobs) / times["all"]
    speedup = times["one"] / times["all"]
    print(f"throughput, {len(jobs)} valid problems (set_scene + plan each), {rounds} interleaved rounds:")
    print(f"  1 thread {one.min():.0f}-{one.max():.0f} problems/s, {threads} threads {many.min():.0f}-{many.max():.0f} "
          f"problems/s: {speedup.min():.2f}-{speedup.max():.2f}x (median "
          f"{median_ratio(times['one'], times['all']):.2f}x) beside a machine ceiling of "
          f"{median_ratio(times['loop'], times['loop, threads']):.2f}x; paths equal to one thread's: {same}")


def report(rows, args) -> None:
    families = sorted({r["family"] for r in rows})
    options = "".join(f", {k}={v!r}" for k, v in args.plan_options.items())
    print(f"MotionBenchMaker Panda: {len(rows)} problems, time limit {args.time_limit} s, seed {args.seed}, "
          f"exact hulls, one thread{options}")
    print(f"{'family':18s} {'planner':13s} {'invalid':>7s} {'solved':>9s} {'rate':>6s} {'median ms':>10s} "
          f"{'p95 ms':>9s} {'>1 s':>5s} {'raw len':>8s} {'len':>6s} {'bad ends':>8s} {'uncertified':>11s} "
          f"{'dense hits':>10s}")
    for fam in families + ["ALL"]:
        sub = [r for r in rows if fam == "ALL" or r["family"] == fam]
        valid = [r for r in sub if not r["invalid"]]
        for name in args.planners:
            res = [r[name] for r in valid]
            solved = [x for x in res if x["ok"]]
            med, p95 = _stats([x["time"] for x in res])
            slow = sum(1 for x in res if x["time"] > 1.0)
            raw = np.nanmedian([x["raw"] for x in solved]) if solved else math.nan
            ln = np.nanmedian([x["length"] for x in solved]) if solved else math.nan
            ends = sum(1 for x in solved if not x["check"]["ends"])
            uncert = sum(1 for x in solved if not x["check"]["certified"])
            hits = sum(1 for x in solved if x["check"]["dense_hits"] > 0)
            rate = 100.0 * len(solved) / len(valid) if valid else math.nan
            dense = "-" if args.no_dense else str(hits)
            print(f"{fam:18s} {name:13s} {len(sub) - len(valid):7d} {len(solved):4d}/{len(valid):<4d} {rate:5.1f}% "
                  f"{1e3 * med:10.2f} {1e3 * p95:9.1f} {slow:5d} {raw:8.2f} {ln:6.2f} {ends:8d} {uncert:11d} "
                  f"{dense:>10s}")
    peers = [n for n in args.planners if n != "fieldplan"] if "fieldplan" in args.planners else []
    if peers:
        print("fieldplan against each peer on the problems both solved (time: fieldplan / peer, "
              "below 1 is fieldplan faster; len: fieldplan / peer):")
        print(f"{'family':18s} {'peer':13s} {'median time':>11s} {'p95 time':>9s} {'median len':>10s}")
    for name in peers:
        for fam in families + ["ALL"]:
            both = [r for r in rows if not r["invalid"] and (fam == "ALL" or r["family"] == fam)
                    and r["fieldplan"]["ok"] and r[name]["ok"]]
            if not both:
                continue
            ours, theirs = (_stats([r[n]["time"] for r in both]) for n in ("fieldplan", name))
            lengths = [np.median([r[n]["length"] for r in both]) for n in ("fieldplan", name)]
            print(f"{fam:18s} {name:13s} {ours[0] / theirs[0]:10.2f}x {ours[1] / theirs[1]:8.2f}x "
                  f"{lengths[0] / lengths[1]:9.3f}x")
    if "vamp" in args.planners:
        inside = [r["vamp"]["inside"] for r in rows if not r["invalid"] and r["vamp"]["ok"]]
        med, p95 = _stats(inside)
        print(f"vamp: times are from Python; inside its C++ (planning + simplification) median {1e3 * med:.3f} ms, "
              f"p95 {1e3 * p95:.3f} ms. Its paths are checked under the exact hulls like the others.")
    samples = [x["check"]["dense_samples"] for r in rows if not r["invalid"] for n in args.planners
               for x in [r[n]] if x["ok"]]
    print("times: wall clock of the whole call per problem, smoothing included; failures count at their full time.")
    print("len: median joint-space path length [rad] of solved problems (raw: before smoothing).")
    print("uncertified: solved paths path_is_free(bounds='pair') rejects; dense hits: solved paths with a")
    print(f"configuration in collision for pinocchio + coal ({int(np.median(samples)) if samples else 0} dense "
          f"samples per path, median).")


if __name__ == "__main__":
    raise SystemExit(main())
