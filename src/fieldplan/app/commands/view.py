"""``fieldplan view``: the offline 3-D viewer of a robot, a scene and configurations, before any planning."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .common import EXIT_OK, add_robot_options, checker_from, configuration, floats

#: The viewer file ``fieldplan view`` writes into ``--out``.
VIEWER_FILE = "viewer.html"


def add_parser(sub, parents: list[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("view", parents=parents, help="offline 3-D viewer of a robot, a scene and configurations",
                       description="Write a self-contained 3-D viewer (viewer.html, works offline) of the "
                                   "robot's link hulls, as the checker tests them, at each --q "
                                   "configuration (one frame each; default: every joint at 0, moved "
                                   "into its limits), over the obstacles of --scene. Prints whether "
                                   "each configuration collides.")
    add_robot_options(p)
    p.add_argument("--scene", metavar="SCENE.yaml", help="MoveIt planning-scene YAML of obstacles, or an MJCF (its world-body geoms)")
    p.add_argument("--mesh-hulls", action="store_true",
                   help="check the scene's meshes as their convex hulls (faster) instead of their triangles")
    p.add_argument("--q", nargs="+", action="append", metavar="V",
                   help="one configuration in rad (prismatic: m), actuated-joint order; repeat "
                        "--q for more frames")
    p.add_argument("--ignore-limits", action="store_true",
                   help="show configurations outside the joint limits instead of failing")
    p.add_argument("--out", default="fieldplan-view", metavar="DIR",
                   help=f"folder to write {VIEWER_FILE} into (default ./fieldplan-view/)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..demo import NEAR_DISTANCE, link_meshes, near_links, obstacle_meshes, unresolved_visuals
    from ..viewer import write_viewer

    checker = checker_from(args, args.scene, joint_limits="ignore" if args.ignore_limits else "raise")
    robot = checker.robot
    if args.q:
        Q = np.array([configuration(robot, floats(q, "--q"), None, f"--q number {k + 1}")
                      for k, q in enumerate(args.q)])
    else:
        Q = np.clip(np.zeros(robot.n_dof), robot.lower_limits, robot.upper_limits)[None]
    Q = checker.configurations(Q)
    notes = [f"red: a link closer than {NEAR_DISTANCE * 1000:.0f} mm to an obstacle, or to a non-adjacent "
             "link closer than in the first frame",
             "links are drawn as the convex hulls the checker uses (from their collision geometry)"]
    no_visual = unresolved_visuals(robot)
    if no_visual:
        notes.append(f"visual mesh not found for {', '.join(no_visual)}: collision geometry shown")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = write_viewer(out / VIEWER_FILE, link_meshes(checker, Q), title=f"fieldplan view: {robot.name}",
                        obstacles=obstacle_meshes(checker.scene), highlight=near_links(checker, Q),
                        notes=notes, frame_labels=[f"q {k + 1}" for k in range(len(Q))])
    print(f"robot {robot.name!r}, {len(Q)} configuration(s), "
          f"{0 if checker.scene is None else len(checker.scene)} obstacles")
    for k, q in enumerate(Q):
        pairs = checker.colliding_pairs(q)
        state = (f"in collision: {', '.join(f'{a} - {b}' for a, b in pairs)}" if pairs
                 else f"free, minimum distance {checker.distance(q).distance:.4f} m")
        print(f"  q {k + 1}: {state}")
    print(f"wrote {path.name} into {out}")
    return EXIT_OK
