"""Retiming MotionBenchMaker solutions: fieldplan ``retime`` against toppra, side by side.

Every valid MotionBenchMaker Panda problem is planned with fieldplan (seed 0,
the benchmark's options), and its path is timed in one process, one thread:

* fieldplan, corners blended and certified (``retime(result, checker)``) and
  stopping at every corner (``max_deviation=0``), each the median of
  ``--repeats`` calls (the certified clearance of the plan is reused, as
  ``plan(..., timed=True)`` does);
* toppra 0.6 on *the same path and limits*: the blended curve itself (cut into
  rest-to-rest sections at the corners fieldplan stops at), and the polyline
  cut at every corner (``fieldplan.app.retime_peers.toppra_duration``), one call each.

Limits: the URDF's velocity limits and ``--acceleration`` [rad/s^2] for every joint
(default 10; fieldplan's own default is 1). Durations are compared as ratios
fieldplan / toppra. ``--dense`` re-checks every blended trajectory with pinocchio +
coal at samples no joint turns more than 1 mrad and no link point moves more
than 1 mm apart.

Usage::

    python benchmarks/retime.py                       # all 700 problems
    python benchmarks/retime.py --limit 5 --dense     # 5 per family, with the coal re-check
    python benchmarks/retime.py --dense --families box cage --rows a.json   # in parts, then
    python benchmarks/retime.py --merge a.json b.json                      # one table of them
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import MBM_ARCHIVE  # noqa: E402
from mbm import panda_paths  # noqa: E402

from fieldplan.app.peers import CoalPeer  # noqa: E402
from fieldplan.app.retime_peers import dense_trajectory_samples, toppra_duration  # noqa: E402
from fieldplan.collision import CollisionChecker  # noqa: E402
from fieldplan.io.moveit import (  # noqa: E402
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)
from fieldplan.planning.planner import plan  # noqa: E402
from fieldplan.planning.retime import retime  # noqa: E402


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--archive", type=Path, default=MBM_ARCHIVE)
    p.add_argument("--families", nargs="*", default=None)
    p.add_argument("--limit", type=int, default=None, help="problems per family")
    p.add_argument("--acceleration", type=float, default=10.0, help="acceleration limit of every joint [rad/s^2]")
    p.add_argument("--repeats", type=int, default=5, help="fieldplan calls per path (median)")
    p.add_argument("--dense", action="store_true", help="re-check the blended trajectories with coal")
    p.add_argument("--rows", type=Path, default=None, metavar="FILE.json",
                   help="also write every path's row to FILE.json (for --merge)")
    p.add_argument("--merge", type=Path, nargs="+", default=None, metavar="FILE.json",
                   help="print the table of rows written by earlier runs (--rows) instead of running")
    return p.parse_args(argv)


def median_time(fn, repeats: int) -> tuple[float, object]:
    out = None
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.merge:
        rows = [r for f in args.merge for r in json.loads(f.read_text())]
        args.dense = all(r["dense"] > 0 for r in rows)
        report(rows, args)
        return 0
    if not args.archive.is_file():
        print(f"archive not found: {args.archive}", file=sys.stderr)
        return 2
    urdf, srdf = panda_paths()
    checkers: dict[frozenset, CollisionChecker] = {}
    rows = []
    for pr in iter_mbm_problems(args.archive, families=args.families, limit=args.limit):
        acm = load_allowed_collision_matrix(pr.scene)
        checker = checkers.get(acm)
        if checker is None:
            checker = checkers[acm] = CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(acm))
        checker.set_scene(load_planning_scene(pr.scene))
        req = load_motion_request(pr.request, checker.robot, clamp=True)
        if checker.check_collision(req.start) or checker.check_collision(req.goal):
            continue
        result = plan(checker, req.start, req.goal, seed=0, time_limit=10.0)
        if not result.success:
            continue
        limits = {"max_acceleration": args.acceleration}
        retime(result, checker, **limits)  # the checker's motion bounds are built once, as in a plan
        t_blend, blended = median_time(lambda: retime(result, checker, **limits), args.repeats)
        t_stop, stopped = median_time(lambda: retime(result, checker, max_deviation=0.0, **limits), args.repeats)
        t0 = time.perf_counter()
        toppra_blend = toppra_duration(blended.path, blended.max_velocity, blended.max_acceleration)
        t1 = time.perf_counter()
        toppra_stop = toppra_duration(stopped.path, stopped.max_velocity, stopped.max_acceleration)
        t2 = time.perf_counter()
        hits = n_dense = 0
        if args.dense:
            peer = CoalPeer(checker)
            Q = dense_trajectory_samples(checker, blended)
            n_dense, hits = len(Q), sum(peer.in_collision(peer.configuration(q)) for q in Q)
        blends = blended.path.blends[1:-1]
        rows.append({"family": pr.family, "waypoints": len(result.path), "t_blend": t_blend, "t_stop": t_stop,
                     "t_toppra_blend": t1 - t0, "t_toppra_stop": t2 - t1, "blend": blended.duration,
                     "stop": stopped.duration, "toppra_blend": toppra_blend, "toppra_stop": toppra_stop,
                     "blended": int((blends > 0).sum()), "corners": len(blends), "hits": hits, "dense": n_dense,
                     "clearance": blended.clearance, "plan_clearance": result.min_clearance})
    if args.rows is not None:
        args.rows.write_text(json.dumps(rows))
    report(rows, args)
    return 0


def report(rows, args) -> None:
    print(f"{'family':18s} {'paths':>5s} {'fp ms':>7s} {'fp stop ms':>10s} {'toppra ms':>9s} "
          f"{'blend s':>8s} {'toppra s':>8s} {'ratio':>6s} {'worst':>6s} {'stop s':>7s} {'toppra s':>8s} "
          f"{'ratio':>6s} {'worst':>6s} {'blended':>9s} {'dense hits':>10s}")
    families = sorted({r["family"] for r in rows})
    for fam in [*families, "ALL"]:
        sel = [r for r in rows if fam in ("ALL", r["family"])]
        if not sel:
            continue
        med = lambda key: statistics.median(r[key] for r in sel)  # noqa: E731
        rb = [r["blend"] / r["toppra_blend"] for r in sel]
        rs = [r["stop"] / r["toppra_stop"] for r in sel]
        blended = sum(r["blended"] for r in sel)
        corners = sum(r["corners"] for r in sel)
        hits = "-" if not args.dense else str(sum(1 for r in sel if r["hits"]))
        print(f"{fam:18s} {len(sel):5d} {1e3 * med('t_blend'):7.3f} {1e3 * med('t_stop'):10.3f} "
              f"{1e3 * med('t_toppra_blend'):9.1f} {med('blend'):8.3f} {med('toppra_blend'):8.3f} "
              f"{statistics.median(rb):6.3f} {max(rb):6.3f} {med('stop'):7.3f} {med('toppra_stop'):8.3f} "
              f"{statistics.median(rs):6.3f} {max(rs):6.3f} {f'{blended}/{corners}':>9s} {hits:>10s}")
    clear = [r["clearance"] for r in rows]
    print(f"fp ms: fieldplan retime with certified blends (median of {args.repeats} calls per path, median over "
          "paths); fp stop ms: stopping at every corner; toppra ms: toppra on the blended path; durations are "
          "medians; ratio / worst: fieldplan / toppra on the same path, median and largest; blended: corners "
          f"blended / corners; acceleration limit {args.acceleration} rad/s^2, URDF velocity limits")
    if args.dense:
        print(f"dense hits: blended trajectories with a configuration in collision for pinocchio + coal "
              f"({int(np.median([r['dense'] for r in rows]))} samples per trajectory, median)")
    if clear:
        print(f"certified clearance of the blended trajectories: median {1e3 * statistics.median(clear):.3f} mm "
              f"(their plans' {1e3 * statistics.median(r['plan_clearance'] for r in rows):.3f} mm), "
              f"least {1e3 * min(clear):.4f} mm; {sum(1 for c in clear if not math.isfinite(c))} not finite")


if __name__ == "__main__":
    raise SystemExit(main())
