"""How far any point of a link's collision body can be from each joint origin above it.

``link_reach(...)[k, l]`` bounds the distance [m] from the origin of link
``k``'s joint (a point of its axis) to any point of link ``l``'s body, over
all configurations: the rigid offsets between consecutive joint origins from
``k`` down to ``l`` (prismatic joints on the way add their largest travel)
plus ``||c_l|| + R_l`` of the body's bounding sphere (centre ``c_l`` in the
link frame, radius ``R_l``). It is 0 unless ``k`` is ``l`` or one of its
ancestors, and inf past a prismatic joint without finite limits. The native
core turns it into the speed bounds of certified motion checks.
"""

from __future__ import annotations

import numpy as np

from ..robot.kinematics import JOINT_PRISMATIC

__all__ = ["link_reach", "prismatic_travel"]


def prismatic_travel(kin, robot) -> np.ndarray:
    """(n_links,) largest distance [m] each link's prismatic joint moves its origin (0 otherwise)."""
    lo, hi = robot.lower_limits, robot.upper_limits
    travel = np.zeros(kin.n_links)
    for k in range(kin.n_links):
        if kin.jtype[k] == JOINT_PRISMATIC:
            i = kin.qidx[k]
            travel[k] = max(abs(lo[i]), abs(hi[i])) * abs(kin.mult[k]) + abs(kin.offset[k])
    return travel


def link_reach(kin, robot, body_spheres: dict[str, tuple[np.ndarray, float]]) -> np.ndarray:
    """(n_links, n_links) reach table (see the module docstring) for the bodies of
    ``body_spheres`` (link name -> (centre (3,) [m] in the link frame, radius [m]))."""
    L = kin.n_links
    travel = prismatic_travel(kin, robot)
    hop = np.array([0.0 if kin.parent[k] < 0 else float(np.linalg.norm(kin.T_origin[k, :3, 3])) + travel[k]
                    for k in range(L)])
    reach = np.zeros((L, L))
    for name, (centre, radius) in body_spheres.items():
        link = robot.link_index.get(name)
        if link is None:
            continue
        dist, k = float(np.linalg.norm(centre)) + float(radius), link
        while k >= 0:  # dist bounds ||p - o_k|| for the current ancestor k
            reach[k, link] = dist
            dist += hop[k]
            k = kin.parent[k]
    return reach
