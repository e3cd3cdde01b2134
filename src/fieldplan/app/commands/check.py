"""``fieldplan check``: collision and distance at one configuration, or counts over a batch."""

from __future__ import annotations

import argparse
import time

import numpy as np

from ...errors import JointLimitError
from .common import (
    EXIT_NO,
    EXIT_OK,
    UsageError,
    add_robot_options,
    checker_from,
    configuration,
    existing,
    floats,
    joint_dict,
)
from .configs_file import load_configurations
from .output import fmt_dist, fmt_vec, print_json
from .progress import Progress


def add_parser(sub, parents: list[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("check", parents=parents, help="collision and distance at configurations",
                       description="Is a configuration in collision (self and scene), which pairs "
                                   "collide, and the minimum signed distance [m] with its pair and "
                                   "witness points (world frame, m). With --batch: counts and "
                                   "throughput over many configurations.",
                       epilog="Exit status: 0 no collision, 1 in collision (with --batch: at least "
                              "one configuration), 2 usage or input error.")
    add_robot_options(p)
    g = p.add_argument_group("configuration (one of)")
    g.add_argument("--q", nargs="+", metavar="V",
                   help="joint values in rad (prismatic: m) in actuated-joint order "
                        "('fieldplan info' lists it): '--q 0.1 0.2 ...' or '--q \"0.1,0.2,...\"'")
    g.add_argument("--q-dict", metavar="J=V,...",
                   help="joint values by name: 'joint1=0.1,joint2=-0.3,...' (every actuated joint)")
    g.add_argument("--batch", metavar="FILE",
                   help="(N, n_dof) configurations [rad], a .npy file or a CSV file (rows of n_dof "
                        "numbers, optionally under a line of joint names, like plan's path.csv): "
                        "counts and configs/s")
    p.add_argument("--scene", metavar="SCENE.yaml", help="MoveIt planning-scene YAML of obstacles, or an MJCF (its world-body geoms)")
    p.add_argument("--mesh-hulls", action="store_true",
                   help="check the scene's meshes as their convex hulls (faster) instead of their triangles")
    p.add_argument("--padding", type=float, default=0.0, metavar="M",
                   help="safety margin in m: closer than this counts as collision (default 0)")
    p.add_argument("--ignore-limits", action="store_true",
                   help="evaluate configurations outside the joint limits instead of failing")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    has_q = args.q is not None or args.q_dict is not None
    if has_q == (args.batch is not None):
        raise UsageError("give exactly one of --q / --q-dict (one configuration) or --batch FILE")
    if args.q is not None and args.q_dict is not None:
        raise UsageError("give --q or --q-dict, not both")
    values = floats(args.q, "--q")
    mapping = joint_dict(args.q_dict, "--q-dict") if args.q_dict is not None else None
    if args.batch is not None:
        existing(args.batch, "batch")  # before the robot is loaded
    checker = checker_from(args, args.scene, joint_limits="ignore" if args.ignore_limits else "raise")
    robot, scene = checker.robot, checker.scene
    Q = None if args.batch is None else load_configurations(args.batch, robot.actuated_joint_names)
    head = {
        "robot": robot.name,
        "joint_names": list(robot.actuated_joint_names),
        "scene": args.scene,
        "n_obstacles": 0 if scene is None else len(scene),
        "padding": checker.padding,
        "n_pairs": len(checker.pairs()),
    }
    try:
        if Q is None:
            return _check_one(args, checker, configuration(robot, values, mapping, "--q"), head)
        return _check_many(args, checker, Q, head)
    except JointLimitError as exc:  # the library's advice is for Python; here it is an option
        raise JointLimitError(exc.problem, "pass --ignore-limits to evaluate it anyway") from None


def _distance_doc(d) -> dict:
    return {
        "distance": d.distance,
        "pair": list(d.pair) if d.pair else None,
        "point_a": d.point_a,
        "point_b": d.point_b,
        "in_collision": d.in_collision,
    }


def _check_one(args, checker, q: np.ndarray, head: dict) -> int:
    hit = checker.check_collision(q)
    pairs = checker.colliding_pairs(q)
    d = checker.distance(q)
    doc = {**head, "q": q, "in_collision": hit, "colliding_pairs": [list(p) for p in pairs],
           "min_distance": _distance_doc(d)}
    status = EXIT_NO if hit else EXIT_OK
    if args.json:
        print_json(doc)
        return status
    scene = f"{head['n_obstacles']} obstacles from {head['scene']}" if head["scene"] else "no scene"
    print(f"robot {head['robot']!r}, {len(q)} joints, {scene}, padding {checker.padding:.4f} m, "
          f"{head['n_pairs']} pairs checked")
    print(f"q [rad] = {fmt_vec(q)}")
    print(f"in collision: {'YES' if hit else 'no'}")
    if pairs:
        print(f"colliding pairs ({len(pairs)}): " + ", ".join(f"{a} - {b}" for a, b in pairs))
    print(f"minimum distance: {fmt_dist(d.distance)}"
          + (f" between {d.pair[0]} and {d.pair[1]}" if d.pair else ""))
    if d.pair:
        print(f"  witness on {d.pair[0]}: {fmt_vec(d.point_a)} m (world)")
        print(f"  witness on {d.pair[1]}: {fmt_vec(d.point_b)} m (world)")
    return status


def _check_many(args, checker, Q: np.ndarray, head: dict) -> int:
    checker.check_batch(Q[:1])  # warm caches outside the timing
    checker.distance_batch(Q[:1])
    chunk = 2048
    starts = range(0, len(Q), chunk)
    hits = np.zeros(len(Q), dtype=bool)
    dists = np.full(len(Q), np.inf)
    t_check = t_dist = 0.0
    with Progress("check", total=len(Q)) as bar:
        for s in starts:
            part = Q[s : s + chunk]
            t0 = time.perf_counter()
            hits[s : s + len(part)] = checker.check_batch(part)
            t1 = time.perf_counter()
            dists[s : s + len(part)] = checker.distance_batch(part).distances
            t2 = time.perf_counter()
            t_check += t1 - t0
            t_dist += t2 - t1
            bar.update_to(s + len(part))
    n = len(Q)
    finite = dists[np.isfinite(dists)]
    doc = {
        **head,
        "batch": args.batch,
        "n_configs": n,
        "n_colliding": int(hits.sum()),
        "n_free": int(n - hits.sum()),
        "fraction_colliding": float(hits.mean()) if n else 0.0,
        "min_distance": float(finite.min()) if len(finite) else None,
        "median_distance": float(np.median(finite)) if len(finite) else None,
        "check_seconds": t_check,
        "distance_seconds": t_dist,
        "check_configs_per_s": n / t_check if t_check > 0 else None,
        "distance_configs_per_s": n / t_dist if t_dist > 0 else None,
        "colliding_indices": np.flatnonzero(hits)[:100],
    }
    status = EXIT_NO if hits.any() else EXIT_OK
    if args.json:
        print_json(doc)
        return status
    print(f"robot {head['robot']!r}, {n} configurations from {args.batch}, "
          f"{head['n_obstacles']} obstacles, padding {checker.padding:.4f} m, {head['n_pairs']} pairs")
    pct = 100.0 * doc["fraction_colliding"]
    print(f"in collision: {doc['n_colliding']} ({pct:.1f}%), free: {doc['n_free']}")
    if doc["min_distance"] is not None:
        print(f"minimum distance: {doc['min_distance']:.4f} m, median {doc['median_distance']:.4f} m")
    if doc["check_configs_per_s"]:
        print(f"throughput: check_batch {doc['check_configs_per_s']:,.0f} configs/s, "
              f"distance_batch {doc['distance_configs_per_s']:,.0f} configs/s")
    return status
