"""Tiny robots whose joint space is their workspace, for planner tests with known answers.

``point_robot(dof)``: ``dof`` (2 or 3) prismatic joints along x, y (and z)
carrying one sphere of ``radius`` [m]: configuration ``q`` *is* the sphere
centre, so a scene box is a joint-space box grown by the radius.
"""

from __future__ import annotations

import numpy as np

from fieldplan.collision import CollisionChecker
from fieldplan.geometry.scene import Box, Scene
from fieldplan.robot.urdf import load_robot

AXES = ("1 0 0", "0 1 0", "0 0 1")


def point_robot(dof: int = 2, radius: float = 0.05, limit: float = 1.0):
    links = ['<link name="base"/>']
    joints = []
    parent = "base"
    for i in range(dof):
        geom = (
            f'<collision><geometry><sphere radius="{radius}"/></geometry></collision>'
            if i == dof - 1
            else ""
        )
        links.append(f'<link name="l{i}">{geom}</link>')
        joints.append(
            f'<joint name="j{i}" type="prismatic"><parent link="{parent}"/><child link="l{i}"/>'
            f'<axis xyz="{AXES[i]}"/><limit lower="{-limit}" upper="{limit}" effort="1" velocity="1"/>'
            "</joint>"
        )
        parent = f"l{i}"
    return load_robot(f'<robot name="point{dof}">{"".join(links)}{"".join(joints)}</robot>')


def world(boxes, dof: int = 2, radius: float = 0.05, **checker_kw) -> CollisionChecker:
    """Checker for ``point_robot(dof)`` among ``boxes``: (name, size (3,), centre (3,))."""
    scene = Scene()
    for name, size, centre in boxes:
        scene.add(name, Box(tuple(size)), position=tuple(centre))
    return CollisionChecker(point_robot(dof, radius), scene=scene, **checker_kw)


#: A wall x in [-0.05, 0.05], y in [-0.5, 0.5] between start (-0.5, 0) and goal (0.5, 0).
WALL = [("wall", (0.1, 1.0, 0.5), (0.0, 0.0, 0.0))]

#: A U-shaped cup open towards -x around (-0.2, 0): pure descent towards (0.5, 0) is caught.
U_TRAP = [
    ("back", (0.05, 0.8, 0.5), (0.0, 0.0, 0.0)),
    ("top", (0.5, 0.05, 0.5), (-0.225, 0.4, 0.0)),
    ("bottom", (0.5, 0.05, 0.5), (-0.225, -0.4, 0.0)),
]

#: A pillar x in [0.03, 0.07], y in [-0.1, 0.1]: for a sphere of radius 0.01 the straight segment
#: (-0.8, 0) -> (0.8, 0) collides only for x in (0.02, 0.08), between its boolean probes every 0.1.
PILLAR = [("pillar", (0.04, 0.2, 0.5), (0.05, 0.0, 0.0))]


def exact_distances(checker, Q) -> np.ndarray:
    """(N,) signed distance [m] of the point robot's sphere at each row of Q (N, dof) to the
    nearest box of the scene, in closed form (boxes of ``world`` are axis-aligned): an oracle
    independent of the checker's geometry code."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    (_, radius), = checker.body_spheres().values()
    p = np.zeros((len(Q), 3))
    p[:, : Q.shape[1]] = Q
    best = np.full(len(Q), np.inf)
    for ob in checker.scene:
        half = np.asarray(ob.shape.size) / 2
        d = np.abs(p - ob.pose[:3, 3]) - half
        outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
        inside = np.minimum(d.max(axis=1), 0.0)
        best = np.minimum(best, outside + inside - radius)
    return best


def dense_path(path, step: float = 1e-3) -> np.ndarray:
    """Configurations along ``path`` (K, dof), at most ``step`` apart in every joint."""
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / step)))
        out.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return np.concatenate(out)
