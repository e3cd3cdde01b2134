"""``fieldplan plan``: plan a path with the potential-field planner and write its files."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from ...errors import FieldplanWarning, ParameterError, warn
from ...io.moveit import load_motion_request
from ...planning.groups import resolve_group
from ...planning.retime import retime
from ..demo import (
    TRAJECTORY_RATE,
    certify,
    run_planner,
    write_path_outputs,
    write_trajectory_outputs,
)
from .common import (
    EXIT_NO,
    EXIT_OK,
    UsageError,
    add_robot_options,
    checker_from,
    configuration,
    existing,
    floats,
    seed,
)
from .output import print_json, yes
from .plan_report import (
    plan_doc,
    plan_succeeded,
    print_plan_summary,
    trajectory_doc,
    trajectory_line,
)
from .progress import Progress

#: How far [rad or m] a request's start may lie outside the joint limits and be moved onto them
#: (MoveIt's start_state_max_bounds_error, whose FixStartStateBounds adapter does the same).
START_BOUNDS_ERROR = 0.05


def add_parser(sub, parents: list[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("plan", parents=parents, help="plan a path with the potential-field planner",
                       description="Plan a collision-free joint-space path, print the result and, "
                                   "when a path was found, write path.npy, path.csv, joints.png, "
                                   "clearance.png and viewer.html into --out (with --timed also "
                                   "trajectory.json, trajectory.csv and trajectory.png). A start or goal "
                                   "outside the joint limits gives the status out_of_joint_limits "
                                   "naming the joint.",
                       epilog="Exit status: 0 a path was found, 1 no path (the status says why; "
                              "nothing is written), 2 usage or input error.")
    add_robot_options(p)
    p.add_argument("--scene", metavar="SCENE.yaml", help="MoveIt planning-scene YAML of obstacles, or an MJCF (its world-body geoms)")
    p.add_argument("--mesh-hulls", action="store_true",
                   help="check the scene's meshes as their convex hulls (faster) instead of their triangles")
    p.add_argument("--start", nargs="+", metavar="V", help="start configuration [rad], like --q of check")
    p.add_argument("--goal", nargs="+", metavar="V", help="goal configuration [rad], like --q of check")
    p.add_argument("--request", metavar="REQUEST.yaml",
                   help="MoveIt motion-plan request YAML with start state and joint goal "
                        "(instead of --start/--goal)")
    p.add_argument("--group", metavar="NAME",
                   help="plan for this SRDF planning group, or these (comma-separated) joints, "
                        "holding the others at their start values (default: the request's "
                        "group_name, else every actuated joint)")
    p.add_argument("--clamp-limits", action="store_true",
                   help="move a start or goal that lies outside the joint limits onto the "
                        "nearest limit (a warning names each joint moved) instead of failing "
                        "with out_of_joint_limits; a path outside the limits is never planned")
    p.add_argument("--out", metavar="DIR", default="fieldplan-plan",
                   help="output folder (default: ./fieldplan-plan)")
    p.add_argument("--seed", type=seed, default=0, help="random seed of the planner (default 0)")
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="planner time budget in seconds (default: the planner's)")
    p.add_argument("--timed", action="store_true",
                   help="also time the path within the joint limits (corners blended and certified) "
                        "and write trajectory.json, trajectory.csv and trajectory.png")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help=f"samples per second in trajectory.csv (default {TRAJECTORY_RATE:g}; needs --timed)")
    p.add_argument("--velocity-scale", type=float, default=None, metavar="S",
                   help="fraction in (0, 1] of the URDF velocity limits (default 1; needs --timed)")
    p.add_argument("--acceleration-scale", type=float, default=None, metavar="S",
                   help="fraction in (0, 1] of the acceleration limits (default 1; needs --timed)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.request is not None and (args.start is not None or args.goal is not None):
        raise UsageError("give --request or --start/--goal, not both")
    if args.request is None and (args.start is None or args.goal is None):
        raise UsageError("give --start and --goal, or --request REQUEST.yaml")
    if args.time_limit is not None and not args.time_limit > 0:
        raise UsageError(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    timing = {"--rate": args.rate, "--velocity-scale": args.velocity_scale,
              "--acceleration-scale": args.acceleration_scale}
    given = [k for k, v in timing.items() if v is not None]
    if given and not args.timed:
        raise UsageError(f"{', '.join(given)} needs --timed")
    if args.rate is not None and not args.rate > 0:
        raise UsageError(f"--rate must be a positive number of samples per second, got {args.rate}")
    for name, value in list(timing.items())[1:]:
        if value is not None and not 0.0 < value <= 1.0:
            raise UsageError(f"{name} must be in (0, 1], got {value}")
    checker = checker_from(args, args.scene)
    robot = checker.robot
    start, goal, group = _endpoints(args, checker)
    out = Path(args.out)
    cert: dict | None = None
    files: dict[str, Path] = {}
    trajectory = None
    with Progress("plan", total=1.0) as bar:
        bar.update_to(0.0, "planning")
        result = run_planner(checker, start, goal, seed=args.seed, time_limit=args.time_limit, group=group)
        ok = plan_succeeded(result)
        path = np.atleast_2d(np.asarray(result.path, dtype=float))
        if ok:  # a failed plan's path is not a path to the goal: nothing is written
            bar.update_to(0.6, "certifying")
            cert = certify(checker, path)
            bar.update_to(0.7, "writing outputs")
            files = write_path_outputs(out, checker, path, title=f"fieldplan: {robot.name}",
                                       progress=lambda s, f: bar.update_to(0.7 + 0.25 * f, s))["files"]
            if args.timed:
                bar.update_to(0.95, "timing")
                trajectory = retime(result, checker, velocity_scale=args.velocity_scale or 1.0,
                                    acceleration_scale=args.acceleration_scale or 1.0)
                files.update(write_trajectory_outputs(out, checker, trajectory, rate_hz=args.rate or TRAJECTORY_RATE))
    if args.json:
        doc = plan_doc(result, path=path)
        doc.update(certified=None if cert is None else cert["collision_free"], certificate=cert,
                   files=files, start=start, goal=goal, joint_names=list(robot.actuated_joint_names),
                   trajectory=trajectory_doc(trajectory))
        print_json(doc)
    else:
        if cert is not None:
            extra = {"certified collision-free": yes(cert["collision_free"])}
            if trajectory is not None:
                extra["trajectory"] = trajectory_line(trajectory)
            print_plan_summary(result, extra)
            print(f"wrote {', '.join(sorted(files))} into {out}")
        else:
            print_plan_summary(result)
            print("no path files written (the plan failed)")
    return EXIT_OK if ok else EXIT_NO


def _endpoints(args, checker) -> tuple[np.ndarray, np.ndarray, str | list[str] | None]:
    """Start and goal (n_dof,) from --request or --start/--goal, clamped with --clamp-limits,
    and the planning group: --group (a name, or joint names with commas), else the request's,
    resolved against the SRDF (:func:`~fieldplan.planning.groups.resolve_group`)."""
    robot, srdf = checker.robot, checker.srdf
    group: str | list[str] | None = None
    where = "--group"
    if args.request is not None:
        req = load_motion_request(existing(args.request, "motion request"), robot)
        start, goal = _fixed_start_bounds(robot, req)
        moved = [n for n in robot.actuated_joint_names if n not in req.goal_from_start]  # the goal's joints
        group, where = req.group_name, f"the group_name of {args.request}"
        if group is not None and srdf is None:
            warnings.warn(f"the request's group {group!r} needs --srdf to be resolved; "
                          "planning with every actuated joint", FieldplanWarning, stacklevel=2)
            group = None
    else:
        start = configuration(robot, floats(args.start, "--start"), None, "--start")
        goal = configuration(robot, floats(args.goal, "--goal"), None, "--goal")
        moved = [n for n, a, b in zip(robot.actuated_joint_names, start, goal) if a != b]
    if args.group is not None:
        names = [n.strip() for n in args.group.split(",") if n.strip()]
        if not names:
            raise UsageError(f"--group needs a planning group name or joint names, got {args.group!r}")
        groups = {g.name for g in srdf.groups} if srdf is not None else set()
        one_joint = len(names) == 1 and names[0] not in groups and names[0] in robot.actuated_joint_names
        group, where = (names if "," in args.group or one_joint else names[0]), "--group"
    if isinstance(group, str) and srdf is not None:
        try:
            # the request's group maps as MoveIt users expect; a name given to --group must be right
            group = resolve_group(checker, group, moved, hint=lambda g: f"--group {g}",
                                  same_joints=where != "--group")
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
    if args.clamp_limits:
        start, goal = _clamped(robot, start, "start"), _clamped(robot, goal, "goal")
    return start, goal, group


def _fixed_start_bounds(robot, req) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal of a request, the start's values at most :data:`START_BOUNDS_ERROR` outside
    the joint limits moved onto them (with a warning), as MoveIt's FixStartStateBounds adapter
    does; goal joints the request leaves free follow the start."""
    start, goal = np.array(req.start), np.array(req.goal)
    lo, hi = robot.lower_limits, robot.upper_limits
    fixed = np.clip(start, lo, hi)
    near = (fixed != start) & (np.abs(fixed - start) <= START_BOUNDS_ERROR)
    if near.any():
        names = robot.actuated_joint_names
        warn(f"the request's start lies outside the joint limits by at most {START_BOUNDS_ERROR:g} (MoveIt's "
             "start_state_max_bounds_error), moved onto them as MoveIt's FixStartStateBounds does: "
             + ", ".join(f"{names[j]}: {start[j]:.6g} -> {fixed[j]:.6g}" for j in np.flatnonzero(near)))
        follow = np.isin(names, req.goal_from_start) & near
        start = np.where(near, fixed, start)
        goal = np.where(follow, start, goal)
    return start, goal


def _clamped(robot, q: np.ndarray, what: str) -> np.ndarray:
    """``q`` moved onto the joint limits it exceeds, with a warning naming each joint moved."""
    lo, hi = robot.lower_limits, robot.upper_limits
    out = np.clip(q, lo, hi)
    moved = [f"{n}: {a:.6g} -> {b:.6g}" for n, a, b in zip(robot.actuated_joint_names, q, out) if a != b]
    if moved:
        warn(f"{what} clamped onto the joint limits: {', '.join(moved)}")
    return out
