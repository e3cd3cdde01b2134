"""plan(), shortcut_path() and repair_path() on worlds with known answers, plus a Panda smoke test."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import MBM_ARCHIVE, needs_mbm
from planning_worlds import PILLAR, U_TRAP, WALL, dense_path, exact_distances, world

from fieldplan.errors import ConfigurationError, ParameterError
from fieldplan.planning.motion import path_is_free, segment_is_free
from fieldplan.planning.planner import (
    PlanResult,
    PlanStatus,
    path_length,
    plan,
    repair_path,
    shortcut_path,
)


@pytest.fixture(scope="module")
def wall2():
    return world(WALL, dof=2)


@pytest.fixture(scope="module")
def trap2():
    return world(U_TRAP, dof=2)


def assert_valid(checker, res, start, goal):
    assert res.status is PlanStatus.SUCCESS, res.message
    np.testing.assert_allclose(res.path[0], start)
    np.testing.assert_allclose(res.path[-1], goal)
    assert path_is_free(checker, res.path).free
    assert path_is_free(checker, res.path, bounds="pair").free
    assert res.path_length == pytest.approx(path_length(res.path))
    assert res.path_length <= res.raw_path_length + 1e-9
    assert res.min_clearance > checker.padding
    assert res.n_distance_queries > 0
    # independent: closed-form distances every millimetre along the path (the joints are the
    # sphere's coordinates); the certified clearance lies below all of them, and within its
    # tolerance plus the sampling gap of their minimum
    d = exact_distances(checker, dense_path(res.path))
    assert d.min() > checker.padding
    assert res.min_clearance <= d.min() + 1e-9
    assert d.min() - res.min_clearance <= 5e-4 + 1e-3


def test_straight_line_when_free(wall2):
    res = plan(wall2, [-0.5, 0.7], [0.5, 0.7], seed=0)
    assert_valid(wall2, res, [-0.5, 0.7], [0.5, 0.7])
    assert len(res.path) == 2 and res.local_minima_met == 0
    assert res.path_length == pytest.approx(1.0)


@pytest.mark.parametrize("sampling", [True, False])
def test_wall_between_start_and_goal(wall2, sampling):
    start, goal = [-0.5, 0.0], [0.5, 0.0]
    res = plan(wall2, start, goal, seed=1, sampling=sampling, escape_attempts=30)
    assert_valid(wall2, res, start, goal)
    # the path has to go around the wall: past y = +-0.55
    assert np.abs(res.path[:, 1]).max() > 0.55
    # shortest way round: 2 * hypot(0.4, 0.55) ~ 1.36 (wall half-width + radius)
    assert res.path_length < 2.5


def test_u_trap_catches_descent_and_random_walks_escape(trap2):
    start, goal = [-0.2, 0.0], [0.5, 0.0]
    res = plan(trap2, start, goal, seed=2, sampling=False, escape_attempts=40)
    assert_valid(trap2, res, start, goal)
    assert res.local_minima_met >= 1
    assert res.local_minima_escaped >= 1
    assert not res.used_sampling


def test_u_trap_pure_descent_reports_local_minimum(trap2):
    res = plan(trap2, [-0.2, 0.0], [0.5, 0.0], seed=2, sampling=False, escape_attempts=0)
    assert res.status is PlanStatus.LOCAL_MINIMUM
    assert res.local_minima_met == 1
    # the explored path stays inside the cup and is free
    assert res.path.shape[1] == 2 and np.all(res.path[:, 0] < 0.0)
    assert path_is_free(trap2, res.path).free


def test_u_trap_hybrid_sampling(trap2):
    res = plan(trap2, [-0.2, 0.0], [0.5, 0.0], seed=3)
    assert_valid(trap2, res, [-0.2, 0.0], [0.5, 0.0])
    assert res.local_minima_met >= 1


def test_bridge_edges_through_thin_sheets_are_never_kept():
    # 2 mm sheets 0.1 apart with a 1 mm sphere: long bridge edges have free ends and middles but
    # cross a sheet, so the lazily screened edges fail certification and are cut; the path found
    # must go round the sheets' ends (|y| > 0.6)
    sheets = [(f"s{k}", (0.002, 1.2, 0.5), (0.1 * k, 0.0, 0.0)) for k in range(-3, 4)]
    chk = world(sheets, dof=2, radius=0.001)
    start, goal = [-0.45, 0.0], [0.45, 0.0]
    res = plan(chk, start, goal, seed=4, escape_attempts=0, rrt_range=0.25)
    assert_valid(chk, res, start, goal)
    assert res.used_sampling
    assert np.abs(res.path[:, 1]).max() > 0.6


def test_goal_next_to_obstacle_is_reached(wall2):
    start, goal = [0.6, 0.3], [0.102, 0.0]  # goal 2 mm from the wall face
    res = plan(wall2, start, goal, seed=0, smoothing=False, influence_clearance=0.1,
               repulsive_gain=0.01)
    assert_valid(wall2, res, start, goal)
    assert res.min_clearance <= 0.0021


def test_goal_next_to_obstacle_descent_only(wall2):
    # straight segment blocked by a second obstacle so the field has to do the work
    chk = world(WALL + [("post", (0.05, 0.05, 0.5), (0.35, 0.15, 0.0))], dof=2)
    start, goal = [0.6, 0.3], [0.102, 0.0]
    assert not segment_is_free(chk, start, goal).free
    res = plan(chk, start, goal, seed=0, sampling=False, escape_attempts=20,
               influence_clearance=0.1, repulsive_gain=0.001)
    assert_valid(chk, res, start, goal)


def test_3d_world_with_slot():
    # a plate at z = 0 with the sphere starting below and the goal above; open past x > 0.6
    chk = world([("plate", (1.2, 2.0, 0.05), (0.0, 0.0, 0.0))], dof=3)
    start, goal = [0.0, 0.0, -0.3], [0.0, 0.0, 0.3]
    res = plan(chk, start, goal, seed=4)
    assert_valid(chk, res, start, goal)
    assert res.path[:, 0].max() > 0.6 or res.path[:, 0].min() < -0.6


def test_start_in_collision(wall2):
    res = plan(wall2, [0.0, 0.0], [0.5, 0.0])
    assert res.status is PlanStatus.START_IN_COLLISION
    assert res.path.shape == (0, 2) and "wall" in res.message


def test_goal_in_collision(wall2):
    res = plan(wall2, [-0.5, 0.0], [0.08, 0.0])
    assert res.status is PlanStatus.GOAL_IN_COLLISION
    assert "goal" in res.message


def test_out_of_joint_limits(wall2):
    res = plan(wall2, [-0.5, 0.0], [1.5, 0.0])
    assert res.status is PlanStatus.OUT_OF_JOINT_LIMITS
    assert "j0" in res.message


def test_time_limit_is_respected(trap2):
    # a 0.1 ms limit stops at the first check
    res = plan(trap2, [-0.2, 0.0], [0.5, 0.0], time_limit=1e-4, seed=0, smoothing=False)
    assert res.wall_time < 0.5
    assert res.status is PlanStatus.BUDGET_EXHAUSTED
    assert "time limit" in res.message


def test_max_iterations_is_respected(trap2):
    res = plan(trap2, [-0.2, 0.0], [0.5, 0.0], max_iterations=5, seed=0)
    assert res.status is PlanStatus.BUDGET_EXHAUSTED
    assert res.iterations <= 5 and "max_iterations" in res.message
    # the explored path is not smoothed: its raw length is its length, a float like any other
    expected = float(np.linalg.norm(np.diff(res.path, axis=0), axis=1).sum())
    assert isinstance(res.raw_path_length, float)
    assert res.raw_path_length == res.path_length == pytest.approx(expected)


def test_same_seed_same_path(trap2):
    a = plan(trap2, [-0.2, 0.0], [0.5, 0.0], seed=11)
    b = plan(trap2, [-0.2, 0.0], [0.5, 0.0], seed=11)
    assert a.status is b.status is PlanStatus.SUCCESS
    np.testing.assert_array_equal(a.path, b.path)
    assert a.iterations == b.iterations


@pytest.mark.parametrize("descent", [True, False])
def test_wall_with_or_without_the_descent(wall2, descent):
    start, goal = [-0.5, 0.0], [0.5, 0.0]
    res = plan(wall2, start, goal, seed=1, descent=descent)
    assert_valid(wall2, res, start, goal)
    assert np.abs(res.path[:, 1]).max() > 0.55
    if not descent:  # nothing descended: the bridge found it, and the descent stage made no query
        assert res.used_sampling and res.local_minima_met == 0
        assert res.stage_queries["descent"] == 0


def test_stage_counts_add_up_to_the_plan_counts(wall2):
    # every query of the core is made in exactly one stage
    for seed in range(3):
        res = plan(wall2, [-0.5, 0.0], [0.5, 0.0], seed=seed)
        assert set(res.stage_seconds) == set(res.stage_queries) == {
            "ends", "straight", "descent", "sampling", "shortcut", "clearance"}
        assert sum(res.stage_queries.values()) == res.n_collision_queries + res.n_distance_queries
        assert all(t >= 0.0 for t in res.stage_seconds.values())
        assert res.stage_queries["ends"] == 2  # the start's and the goal's distance


def test_plan_result_is_frozen(wall2):
    res = plan(wall2, [-0.5, 0.7], [0.5, 0.7])
    assert isinstance(res, PlanResult)
    with pytest.raises(AttributeError):
        res.status = PlanStatus.LOCAL_MINIMUM


@pytest.mark.parametrize(
    "kw",
    [
        {"step_size": 0.0},
        {"step_size": -1.0},
        {"time_limit": 0.0},
        {"time_limit": float("inf")},
        {"max_iterations": 0},
        {"influence_clearance": 0.0},
        {"escape_attempts": -1},
        {"seed": 1.5},
        {"descent": 1},
        {"sampling": "yes"},
        {"descent": False, "sampling": False},
        {"not_an_option": 1},
    ],
)
def test_invalid_options_raise_parameter_error(wall2, kw):
    with pytest.raises(ParameterError):
        plan(wall2, [-0.5, 0.7], [0.5, 0.7], **kw)


def test_bad_configuration_raises(wall2):
    with pytest.raises(ConfigurationError):
        plan(wall2, [-0.5, 0.7, 0.0], [0.5, 0.7])
    with pytest.raises(ConfigurationError, match="not finite"):  # a float64 array, as most callers pass
        plan(wall2, np.array([-0.5, np.nan]), [0.5, 0.7])


def test_cached_options_tell_true_from_one(wall2):
    # validated options are cached by name, type and value: seed=True is refused after seed=1
    plan(wall2, [-0.5, 0.7], [0.5, 0.7], seed=1)
    with pytest.raises(ParameterError, match="seed"):
        plan(wall2, [-0.5, 0.7], [0.5, 0.7], seed=True)


def test_shortcut_path_shortens_and_stays_free(wall2):
    detour = np.array([[-0.5, 0.7], [-0.4, 0.75], [-0.2, 0.8], [0.0, 0.9], [0.3, 0.8], [0.5, 0.7]])
    out = shortcut_path(wall2, detour, rng=0)
    assert path_length(out) < path_length(detour)
    np.testing.assert_array_equal(out[0], detour[0])
    np.testing.assert_array_equal(out[-1], detour[-1])
    assert path_is_free(wall2, out).free


@pytest.fixture(scope="module")
def pillar2():
    return world(PILLAR, dof=2, radius=0.01)


def test_a_shortcut_between_probes_into_an_obstacle_gives_way_to_what_it_replaced(pillar2):
    # the greedy shortcut A -> B passes its boolean probes and is accepted lazily; certified at the
    # end it collides, and the detour it replaced comes back
    detour = np.array([[-0.8, 0.0], [0.05, 0.3], [0.8, 0.0]])
    straight = detour[[0, 2]]
    assert all(exact_distances(pillar2, straight[:1] + t * (straight[1:] - straight[:1])) > 0 for t in np.arange(1, 16) / 16)
    assert exact_distances(pillar2, dense_path(straight)).min() < 0
    out = shortcut_path(pillar2, detour, rng=0)
    np.testing.assert_array_equal(out, detour)
    assert path_is_free(pillar2, out).free


@pytest.mark.parametrize("seed", range(3))
def test_plan_past_a_pillar_between_probes_is_free(pillar2, seed):
    # smoothing's lazy shortcuts through the pillar fail in the clearance pass and are undone
    start, goal = [-0.8, 0.0], [0.8, 0.0]
    res = plan(pillar2, start, goal, seed=seed)
    assert_valid(pillar2, res, start, goal)
    assert len(res.path) > 2


def test_shortcut_min_gain_skips_small_gains(wall2):
    # round the wall's top end: no vertex shortcut is free, only corner cuts
    detour = np.array([[-0.5, 0.0], [-0.2, 0.7], [0.2, 0.7], [0.5, 0.0]])
    cut = shortcut_path(wall2, detour, rng=0, min_gain=0.0)
    assert path_length(cut) < path_length(detour) - 1e-3
    assert path_is_free(wall2, cut).free
    # no single cut gains 99% of the length: the path is returned unchanged
    np.testing.assert_array_equal(shortcut_path(wall2, detour, rng=0, min_gain=0.99), detour)
    with pytest.raises(ParameterError):
        shortcut_path(wall2, detour, min_gain=1.0)


def test_repair_path_pushes_waypoints_out(wall2):
    # the middle waypoint sits inside the wall's top end; the others are free
    path = np.array([[-0.5, 0.8], [0.0, 0.52], [0.5, 0.8]])
    assert not path_is_free(wall2, path).free
    rep = repair_path(wall2, path)
    assert rep.free, rep.message
    assert rep.moved == (1,)
    assert path_is_free(wall2, rep.path).free
    np.testing.assert_array_equal(rep.path[0], path[0])
    assert not wall2.check_collision(rep.path[1])


def test_repair_path_reports_failure(wall2):
    # a waypoint deep in the wall with too few push steps cannot be freed
    rep = repair_path(wall2, np.array([[-0.5, 0.0], [0.0, 0.0], [0.5, 0.0]]), max_push_steps=1,
                      max_subdivisions=0)
    assert not rep.free and rep.bad_segments


def test_repair_path_raises_on_bad_parameters(wall2):
    with pytest.raises(ParameterError):
        repair_path(wall2, np.zeros((2, 2)), step_size=0.0)


@needs_mbm
def test_panda_mbm_problem_smoke(erd_path):
    from fieldplan.collision import CollisionChecker
    from fieldplan.io.moveit import (
        iter_mbm_problems,
        load_allowed_collision_matrix,
        load_motion_request,
        load_planning_scene,
    )

    pr = next(iter_mbm_problems(MBM_ARCHIVE, families=["table_pick"], limit=1))
    chk = CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"),
        srdf=erd_path("panda_description/srdf/panda.srdf"),
        ignore_pairs=sorted(load_allowed_collision_matrix(pr.scene)),
        scene=load_planning_scene(pr.scene),
    )
    req = load_motion_request(pr.request, chk.robot, clamp=True)
    res = plan(chk, req.start, req.goal, seed=0, time_limit=20.0)
    assert res.status is PlanStatus.SUCCESS, res.message
    assert path_is_free(chk, res.path).free
    np.testing.assert_allclose(res.path[[0, -1]], [req.start, req.goal])


def test_closed_form_oracle_agrees_with_the_checker(trap2):
    Q = np.random.default_rng(0).uniform(-1.0, 1.0, (500, 2))
    np.testing.assert_allclose(exact_distances(trap2, Q), trap2.distance_batch(Q).distances, atol=1e-12)


# ------------------------------------------------------------------ groups and plan_many


@pytest.fixture(scope="module")
def demo():
    from fieldplan.collision import CollisionChecker
    from fieldplan.data import demo_request_path, demo_scene_path, demo_srdf_path, demo_urdf_path
    from fieldplan.io.moveit import load_motion_request, load_planning_scene

    chk = CollisionChecker(demo_urdf_path(), srdf=demo_srdf_path(), scene=load_planning_scene(demo_scene_path()))
    req = load_motion_request(demo_request_path(), chk.robot)
    return chk, np.array(req.start), np.array(req.goal)


def assert_dense_free_in_coal(checker, path):
    """pinocchio + coal find no collision at configurations 1 mrad apart along the path."""
    from fieldplan.app.peers import CoalPeer

    peer = CoalPeer(checker)
    Q = dense_path(np.asarray(path))
    assert not any(peer.in_collision(peer.configuration(q)) for q in Q)


def test_demo_plan_is_free_for_coal_densely(demo):
    chk, start, goal = demo
    res = plan(chk, start, goal, seed=0)
    assert res.success, res.message
    assert_dense_free_in_coal(chk, res.path)


def test_group_of_joint_names_holds_the_other_joints(demo):
    chk, start, goal = demo  # start and goal differ only in joint1
    res = plan(chk, start, goal, seed=0, group=["joint1", "joint2", "joint3"])
    assert res.success, res.message
    np.testing.assert_array_equal(res.path[:, 3:], np.broadcast_to(start[3:], res.path[:, 3:].shape))
    assert_dense_free_in_coal(chk, res.path)


def test_srdf_group_holds_the_panda_fingers(erd_path):
    from fieldplan.collision import CollisionChecker
    from fieldplan.geometry.scene import Box, Scene

    scene = Scene()
    scene.add("pillar", Box((0.1, 0.1, 1.0)), position=(0.45, 0.0, 0.5))
    chk = CollisionChecker(erd_path("panda_description/urdf/panda.urdf"),
                           srdf=erd_path("panda_description/srdf/panda.srdf"), scene=scene)
    names = chk.robot.actuated_joint_names
    fingers = [i for i, n in enumerate(names) if "finger" in n]
    start = np.array([0.8, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8, 0.02])[: len(names)]
    goal = start.copy()
    goal[0] = -0.8
    assert not segment_is_free(chk, start, goal).free  # the pillar is in the way
    res = plan(chk, start, goal, seed=1, group="arm")
    assert res.success, res.message
    assert fingers and np.all(res.path[:, fingers] == start[fingers])
    assert_dense_free_in_coal(chk, res.path)


def test_group_errors(demo):
    chk, start, goal = demo
    with pytest.raises(ConfigurationError, match="joint1"):
        plan(chk, start, goal, group=["joint2"])
    with pytest.raises(ParameterError, match="unknown planning group 'hand'"):
        plan(chk, start, goal, group="hand")


def test_plan_many_is_plan_one_by_one(demo):
    from fieldplan.planning.planner import plan_many

    chk, start, goal = demo
    outside = goal.copy()
    outside[1] = 10.0
    starts = np.array([start, goal, start, start])
    goals = np.array([goal, start, outside, start + 0.05])
    seeds = [3, 4, 5, 6]
    alone = [plan(chk, s, g, seed=k) for s, g, k in zip(starts, goals, seeds)]
    for threads in (1, 2):
        many = plan_many(chk, starts, goals, threads=threads, seeds=seeds)
        assert [r.status for r in many] == [r.status for r in alone]
        for a, b in zip(many, alone):
            np.testing.assert_array_equal(a.path, b.path)
            assert (a.iterations, a.n_collision_queries) == (b.iterations, b.n_collision_queries)
            assert a.min_clearance == b.min_clearance or (np.isnan(a.min_clearance) and np.isnan(b.min_clearance))
    assert alone[2].status is PlanStatus.OUT_OF_JOINT_LIMITS and "joint2" in alone[2].message
    assert alone[0].success and alone[1].success and alone[3].success


def test_plan_many_errors(demo):
    from fieldplan.errors import ShapeError
    from fieldplan.planning.planner import plan_many

    chk, start, goal = demo
    with pytest.raises(ParameterError, match="threads"):
        plan_many(chk, [start], [goal], threads=0)
    with pytest.raises(ShapeError, match="seeds"):
        plan_many(chk, [start, start], [goal, goal], seeds=[1])
    with pytest.raises(ShapeError):
        plan_many(chk, [start], [goal, goal])


def test_a_plan_after_a_body_is_replaced_in_place_is_a_fresh_checkers():
    """Plans warm-start GJK from each pair's last simplex; the table is cleared when a plan begins,
    so a plan after the scene changed (a box replaced by a ball inside it, same obstacle index) is
    the plan a fresh checker of that scene makes, whatever was planned before."""
    from fieldplan import Box, Scene, Sphere
    from fieldplan.app.scenarios import GOAL, START, demo_checker

    scene = Scene()
    scene.add("block", Box((0.2, 0.2, 0.2)), position=(0.45, 0.0, 0.3))
    checker = demo_checker()
    checker.set_scene(scene)
    assert plan(checker, START, GOAL, seed=1).success
    scene.replace("block", Sphere(0.05))
    again = plan(checker, START, GOAL, seed=1)
    fresh = demo_checker()
    fresh.set_scene(scene.copy())
    alone = plan(fresh, START, GOAL, seed=1)
    assert again.success and alone.success
    np.testing.assert_array_equal(again.path, alone.path)
    assert (again.iterations, again.n_collision_queries, again.n_distance_queries, again.min_clearance) == (
        alone.iterations, alone.n_collision_queries, alone.n_distance_queries, alone.min_clearance)


def test_plan_keywords_are_the_plan_options_with_their_defaults():
    import dataclasses
    import inspect

    from fieldplan.planning.planner import PlanOptions

    params = inspect.signature(plan).parameters
    keywords = {n: p.default for n, p in params.items() if p.kind is p.KEYWORD_ONLY}
    defaults = PlanOptions()
    assert keywords == {f.name: getattr(defaults, f.name) for f in dataclasses.fields(PlanOptions)}
    assert params["options"].default is None  # the options object, as before
    assert keywords["time_limit"] == 10.0 and keywords["seed"] is None


def test_plan_takes_an_options_object_or_keywords_not_both(wall2):
    from fieldplan.planning.planner import PlanOptions

    start, goal = [-0.5, 0.0], [0.5, 0.0]
    by_keywords = plan(wall2, start, goal, seed=3, step_size=0.2)
    by_object = plan(wall2, start, goal, PlanOptions(seed=3, step_size=0.2))
    by_dict = plan(wall2, start, goal, **{"seed": 3, "step_size": 0.2})
    for res in (by_object, by_dict):
        assert res.status is by_keywords.status
        np.testing.assert_array_equal(res.path, by_keywords.path)
    with pytest.raises(ParameterError, match="not both.*'seed'"):
        plan(wall2, start, goal, PlanOptions(seed=3), seed=4)
    with pytest.raises(ParameterError, match="options must be a PlanOptions"):
        plan(wall2, start, goal, {"seed": 3})
    with pytest.raises(ParameterError, match=r"unknown plan option\(s\) \['time_limt'\]; valid options: .*'time_limit'"):
        plan(wall2, start, goal, time_limt=1.0)


def test_plan_many_reports_progress_and_plans_the_same(demo):
    from fieldplan.planning.planner import PROGRESS_ROUND_PER_THREAD, plan_many

    chk, start, goal = demo
    M = 2 * PROGRESS_ROUND_PER_THREAD + 3
    starts = np.array([start] * M)
    goals = np.array([goal] * M)
    goals[1, 1] = 10.0  # refused at once: outside the limits
    calls = []
    many = plan_many(chk, starts, goals, threads=1, seed=7, progress=lambda done, total: calls.append((done, total)))
    plain = plan_many(chk, starts, goals, threads=1, seed=7)
    assert calls == [(1, M), (1 + PROGRESS_ROUND_PER_THREAD, M), (1 + 2 * PROGRESS_ROUND_PER_THREAD, M), (M, M)]
    for a, b in zip(many, plain):
        assert a.status is b.status
        np.testing.assert_array_equal(a.path, b.path)
    with pytest.raises(ParameterError, match="progress must be a callable"):
        plan_many(chk, starts[:1], goals[:1], progress=5)
