"""``fieldplan demo``: the bundled planning demo, or with ``--moving`` a moving-obstacle scenario."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np

from ..demo import LANDSCAPE_GRID, run_demo, run_moving_demo, scenario_summary
from ..scenarios import Scenario, scenarios
from .common import EXIT_NO, EXIT_OK, UsageError, seed
from .output import fmt_dist, print_json, yes
from .plan_report import (
    plan_doc,
    plan_succeeded,
    print_plan_summary,
    trajectory_doc,
    trajectory_line,
)
from .progress import Progress

#: Options of the planning demo and of ``demo --moving`` only (argparse dests); their
#: defaults are None so that giving one to the other kind of demo is a usage error.
_PLAN_DEMO_ONLY = ("seed", "time_limit", "grid")
_MOVING_DEMO_ONLY = ("scenario", "duration")
#: The ``demo --moving`` scenario by default: a ball keeps coming at the arm, which rises out of its
#: way, lets it pass below and reaches the goal.
DEFAULT_SCENARIO = "ball coming"


def add_parser(sub, parents: list[argparse.ArgumentParser]) -> None:
    names = [s.name for s in scenarios()]
    p = sub.add_parser("demo", parents=parents, help="plan the bundled demo and write pictures",
                       description="Plan the bundled 7-DOF arm from beside an open bin into it, "
                                   "certify the path and write path.npy, path.csv, landscape.png, "
                                   "joints.png, clearance.png, snapshot.png and viewer.html (after a "
                                   "failed plan only partial_path.npy and partial_path.csv). With "
                                   "--moving: run a moving-obstacle scenario with the reactive "
                                   "controller and write viewer.html, clearance.png and separation.png.",
                       epilog="Exit status: 0 a path was found (--moving: the arm is at the goal at "
                              "the end), 1 no path (--moving: not at the goal), 2 usage error.")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: ./fieldplan-demo, with --moving "
                        "./fieldplan-demo-moving)")
    p.add_argument("--frames", type=int, default=60, metavar="N",
                   help="most frames in viewer.html (default 60)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    g = p.add_argument_group("the planning demo (without --moving)")
    g.add_argument("--seed", type=seed, default=None, help="random seed of the planner (default 0)")
    g.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="planner time budget in seconds (default: the planner's)")
    g.add_argument("--grid", type=int, default=None, metavar="N",
                   help="landscape grid points per axis (default 60; N*N field evaluations)")
    g = p.add_argument_group("the moving-obstacle demo")
    g.add_argument("--moving", action="store_true",
                   help="run a moving-obstacle scenario in closed loop with the reactive controller "
                        "(200 Hz) and write viewer.html (arm and obstacles over time), "
                        "clearance.png (certified clearance [m] over time [s]) and separation.png "
                        "(separation from the moving obstacles beside the protective separation "
                        "distance, evading shaded)")
    g.add_argument("--scenario", metavar="NAME", choices=names, default=None,
                   help="the scenario, one of: " + ", ".join(repr(n) for n in names)
                        + f" (default {DEFAULT_SCENARIO!r})")
    g.add_argument("--duration", type=float, default=None, metavar="S",
                   help="closed-loop time in seconds (default: the scenario's own, 8 s or more)")
    p.set_defaults(func=run)


def run(args) -> int:
    others = _PLAN_DEMO_ONLY if args.moving else _MOVING_DEMO_ONLY
    given = [_option(d) for d in others if getattr(args, d) is not None]
    if given:
        kind = "the planning demo (without --moving)" if args.moving else "--moving"
        raise UsageError(f"{', '.join(given)} only applies to {kind}")
    return _moving_demo(args) if args.moving else _plan_demo(args)


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _plan_demo(args) -> int:
    grid = LANDSCAPE_GRID if args.grid is None else args.grid
    if grid < 2:
        raise UsageError(f"--grid must be at least 2, got {grid}")
    out = args.out or "fieldplan-demo"
    with Progress("demo", total=1.0) as bar:
        res = run_demo(out, seed=0 if args.seed is None else args.seed, grid=grid, max_frames=args.frames,
                       time_limit=args.time_limit, progress=bar.callback)
    result = res.plan
    ok = plan_succeeded(result)
    if args.json:
        doc = plan_doc(result, path=res.path)
        doc.update(
            certified=res.certified, certificate=res.certificate, files=res.files,
            timings=res.timings, demo_wall_time=res.wall_time, joint_names=list(res.joint_names),
            path_min_clearance=float(np.min(res.clearance)) if len(res.clearance) else None,
            trajectory=trajectory_doc(res.extra.get("trajectory")),
        )
        print_json(doc)
    else:
        print("fieldplan demo: 7-DOF arm, table and open bin; start beside the bin, goal inside it")
        if ok:
            extra = {"certified collision-free": yes(res.certified)}
            if res.extra.get("trajectory") is not None:
                extra["trajectory"] = trajectory_line(res.extra["trajectory"])
            print_plan_summary(result, extra)
        else:
            print_plan_summary(result)
            print("no path: the plan failed" + (", and partial_path.npy / partial_path.csv hold the "
                                                "explored path, which does not reach the goal" if res.files else ""))
        print(f"total demo time: {res.wall_time:.2f} s ("
              + ", ".join(f"{k} {v:.2f} s" for k, v in res.timings.items()) + ")")
        print(f"wrote {len(res.files)} files into {Path(out)}" + (f": {', '.join(sorted(res.files))}" if res.files else ""))
    return EXIT_OK if ok else EXIT_NO


def _scenario(name: str, duration: float | None) -> Scenario:
    """The scenario called ``name``, run for ``duration`` [s] when given."""
    sc = {s.name: s for s in scenarios()}[name]  # argparse checked the name
    if duration is None:
        return sc
    if not math.isfinite(duration) or duration < sc.dt:
        raise UsageError(f"--duration must be at least one control period ({sc.dt:g} s), got {duration:g}")
    return dataclasses.replace(sc, duration=duration)


def _goal_line(summary: dict) -> str:
    t, final = summary["time_to_goal"], summary["final_status"].replace("_", " ")
    if summary["reached"]:
        return f"goal reached: yes, first at {t:.2f} s"
    if math.isfinite(t):
        return f"goal reached: no (at the goal at {t:.2f} s, {final} at the end)"
    return f"goal reached: no ({final} at the end)"


def _clearance_line(summary: dict) -> str:
    line = (f"min certified clearance: {summary['min_clearance']:.4f} m at "
            f"{summary['min_clearance_time']:.2f} s ({summary['min_clearance_status'].replace('_', ' ')})")
    if summary["min_clearance_status"] == "blocked":
        # a blocked arm rests: its clearance shrinks only because an obstacle drives into it
        line += f"; over the ticks not blocked: {fmt_dist(summary['min_clearance_unblocked'])}"
    return line


def _separation_line(summary: dict) -> str:
    n = summary["evading_intervals"]
    evading = f"evading {summary['evading_time']:.2f} s in {n} interval{'s' if n != 1 else ''}"
    if not math.isfinite(summary["min_separation"]):
        return f"least separation from a moving obstacle: none within 2 m; {evading}"
    return (f"least separation from a moving obstacle: {summary['min_separation']:.4f} m at "
            f"{summary['min_separation_time']:.2f} s; {evading}")


def _moving_demo(args) -> int:
    scenario = _scenario(args.scenario or DEFAULT_SCENARIO, args.duration)
    out = args.out or "fieldplan-demo-moving"
    with Progress("demo --moving", total=1.0) as bar:
        res = run_moving_demo(out, scenario, max_frames=args.frames, progress=bar.callback)
    summary = scenario_summary(res.run)
    if args.json:
        print_json({**summary, "files": res.files, "viewer_frames": len(res.ticks),
                    "timings": res.timings, "demo_wall_time": res.wall_time})
    else:
        counts = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in summary["status_counts"].items())
        print(f"fieldplan demo --moving: scenario {scenario.name!r}: {scenario.description}")
        print(f"closed loop: {summary['duration']:.2f} s at {1 / scenario.dt:g} Hz, "
              f"{summary['n_ticks']} ticks ({counts})")
        print(_goal_line(summary))
        print(_clearance_line(summary))
        print(f"blocked ticks: {summary['blocked_ticks']} of {summary['n_ticks']}")
        print(_separation_line(summary))
        print(f"total demo time: {res.wall_time:.2f} s ("
              + ", ".join(f"{k} {v:.2f} s" for k, v in res.timings.items()) + ")")
        print(f"wrote {len(res.files)} files into {Path(out)}: {', '.join(sorted(res.files))} "
              f"({len(res.ticks)} viewer frames)")
    return EXIT_OK if summary["reached"] else EXIT_NO
