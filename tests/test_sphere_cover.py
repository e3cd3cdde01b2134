"""The robot bodies' sphere covers (cpp/collision/sphere_cover.hpp) against the hulls they cover.

Rule, fixed before the code: for every body of each robot, every vertex of the link's convex hull
(scipy's, from the checker's meshes), 2,000 points inside it (Dirichlet weights over 4 random hull
vertices, seed 7) and 2,000 points on its facets (random barycentric points, seed 8) must lie in
some cover sphere of that body; on the Panda the covers must be tighter than the bounding sphere on most links.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MBM_ARCHIVE, erd_path, need, needs_mbm

from fieldplan.collision import CollisionChecker
from fieldplan.io.moveit import (
    iter_mbm_problems,
    load_allowed_collision_matrix,
    load_motion_request,
    load_planning_scene,
)
from fieldplan.planning.motion import motion_bounds
from fieldplan.planning.planner import plan

ROBOTS = [
    ("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf"),
    ("ur_description/urdf/ur5_robot.urdf", None),
]


@pytest.fixture(scope="module", params=ROBOTS, ids=lambda r: r[0].split("/")[0])
def checker(request):
    urdf, srdf = request.param
    return CollisionChecker(erd_path(urdf), srdf=erd_path(srdf) if srdf else None)


def covered(points, centres, radii, slack=1e-9):
    """Is each point (N, 3) inside some sphere?"""
    d = np.linalg.norm(points[:, None, :] - centres[None, :, :], axis=2)
    return (d <= radii[None, :] + slack).any(axis=1)


def test_covers_contain_hulls(checker):
    begin, centres, radii = checker.native_world().sphere_covers()
    assert len(begin) == len(checker.body_links) + 1
    rng_in, rng_on = np.random.default_rng(7), np.random.default_rng(8)
    checked = 0
    for b, link in enumerate(checker.body_links):
        hull = checker.convex_hulls.get(link)
        if hull is None:
            continue
        c, r = centres[begin[b]:begin[b + 1]], radii[begin[b]:begin[b + 1]]
        V = hull.points[hull.vertices]
        inside = np.einsum("nk,nkd->nd", rng_in.dirichlet(np.ones(4), 2000),
                           V[rng_in.integers(0, len(V), (2000, 4))])
        tri = hull.points[hull.simplices[rng_on.integers(0, len(hull.simplices), 2000)]]  # (2000, 3, 3)
        on = np.einsum("nk,nkd->nd", rng_on.dirichlet(np.ones(3), 2000), tri)
        for name, pts in (("vertex", V), ("interior point", inside), ("facet point", on)):
            ok = covered(pts, c, r)
            assert ok.all(), f"{link}: {name} {pts[~ok][0]} outside every cover sphere"
        checked += 1
    assert checked >= 6


def test_covers_are_tighter_than_bounding_spheres():
    checker = CollisionChecker(erd_path(ROBOTS[0][0]), srdf=erd_path(ROBOTS[0][1]))  # the Panda's long links
    begin, _, radii = checker.native_world().sphere_covers()
    spheres = checker.body_spheres()
    tighter = sum(radii[begin[b]:begin[b + 1]].max() < 0.9 * spheres[link][1]
                  for b, link in enumerate(checker.body_links))
    assert tighter >= len(checker.body_links) // 2


# Plans that the covers once broke (a cover bound cut short at the first sphere under the cutoff was
# taken for a lower bound): MotionBenchMaker box problems, seed 0, checked densely by coal.
BROKEN_ONCE = (5, 56, 75)


def dense(checker, path, joint_step=1e-3, link_step=1e-3):
    """(S, n_dof) samples along ``path``: no joint moves more than joint_step [rad] and, by the
    motion bound, no link point more than link_step [m] between two of them."""
    rates = motion_bounds(checker).link_rates
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        dq = np.abs(b - a)
        steps = max(1, int(np.ceil(max(dq.max() / joint_step, float((rates.T @ dq).max()) / link_step))))
        out.append(a + (np.arange(1, steps + 1)[:, None] / steps) * (b - a))
    return np.concatenate(out)


@needs_mbm
def test_planned_paths_stay_free_under_coal():
    need("coal")
    from fieldplan.app.peers import CoalPeer

    urdf, srdf = erd_path("panda_description/urdf/panda.urdf"), erd_path("panda_description/srdf/panda.srdf")
    problems = [p for p in iter_mbm_problems(MBM_ARCHIVE, families=["box"]) if p.index in BROKEN_ONCE]
    assert len(problems) == len(BROKEN_ONCE)
    for pr in problems:
        checker = CollisionChecker(urdf, srdf=srdf, ignore_pairs=sorted(load_allowed_collision_matrix(pr.scene)))
        checker.set_scene(load_planning_scene(pr.scene))
        req = load_motion_request(pr.request, checker.robot, clamp=True)
        res = plan(checker, req.start, req.goal, seed=0)
        assert res.success, (pr.index, res.message)
        peer = CoalPeer(checker)
        Q = dense(checker, res.path)
        hits = [k for k, q in enumerate(Q) if peer.in_collision(peer.configuration(q))]
        assert not hits, f"box problem {pr.index}: {len(hits)} of {len(Q)} dense samples collide under coal"
