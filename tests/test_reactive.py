"""The reactive controller: limits, pose goals, obstacle growth, errors, and the scenario suite
re-checked densely with coal against the obstacles' true trajectories."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import need
from planning_worlds import point_robot

from fieldplan import CollisionChecker, Scene, Sphere
from fieldplan.app.scenarios import GOAL, START, demo_checker, run_scenario, scenarios
from fieldplan.errors import ConfigurationError, ParameterError, SceneError
from fieldplan.planning.poses import Pose, solve_pose
from fieldplan.planning.reactive import ReactiveController, ReactiveStatus, ReactiveStep

DT = 0.005


def _run(controller, q, ticks, dt=DT):
    steps = []
    for _ in range(ticks):
        s = controller.step(q, dt)
        steps.append(s)
        q = s.q
    return steps


def test_joint_goal_reached_within_every_limit():
    checker = demo_checker()
    vmax, amax = 0.8, 3.0
    c = ReactiveController(checker, GOAL, max_velocity=vmax, max_acceleration=amax)
    steps = _run(c, np.array(START), 1200)
    assert steps[-1].status is ReactiveStatus.REACHED
    assert np.abs(steps[-1].q - GOAL).max() <= 1e-3
    V = np.array([np.zeros(7)] + [s.velocity for s in steps])
    Q = np.array([s.q for s in steps])
    assert np.abs(V).max() <= vmax + 1e-12
    assert np.abs(np.diff(V, axis=0)).max() <= amax * DT + 1e-12
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    assert (Q >= lo).all() and (Q <= hi).all()
    # every step is certified: the bound it reports is positive and below the true distance
    free = np.array([checker.distance(s.q).distance for s in steps])
    clear = np.array([s.clearance for s in steps])
    assert (clear > 0).all() and (clear <= free + 1e-9).all()


def test_position_limit_is_approached_without_overshoot():
    robot = point_robot(2, limit=0.3)
    checker = CollisionChecker(robot)
    c = ReactiveController(checker, [0.3, 0.0], gain=20.0, max_velocity=1.0, max_acceleration=2.0)
    steps = _run(c, np.array([-0.3, 0.0]), 400)
    Q = np.array([s.q for s in steps])
    assert Q[:, 0].max() <= 0.3
    assert steps[-1].status is ReactiveStatus.REACHED


def test_pose_goal_reached_to_a_millimetre_checked_by_pinocchio():
    pin = need("pinocchio")
    checker = demo_checker()
    pose = Pose("tcp", (0.45, -0.2, 0.15), (1.0, 0.0, 0.0, 0.0))
    c = ReactiveController(checker, pose)
    steps = _run(c, np.array(START), 2000)
    assert steps[-1].status is ReactiveStatus.REACHED
    model = pin.buildModelFromUrdf(str(checker.robot.source))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(steps[-1].q))
    M = data.oMf[model.getFrameId("tcp")]
    assert np.linalg.norm(M.translation - pose.position) <= 1e-3 + 1e-6
    R_goal = pose.matrix[:3, :3]
    angle = np.arccos(np.clip((np.trace(R_goal.T @ M.rotation) - 1) / 2, -1, 1))
    assert angle <= 1e-2 + 1e-6


def test_solve_pose_finds_a_free_configuration_at_the_pose():
    checker = demo_checker()
    T = np.asarray(checker.kinematics.fk(GOAL))[checker.kinematics.link_indices("tcp")[0]]
    from scipy.spatial.transform import Rotation

    pose = Pose("tcp", T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat())
    q = solve_pose(checker, pose, START)
    assert q is not None and not checker.check_collision(q)
    Tq = np.asarray(checker.kinematics.fk(q))[checker.kinematics.link_indices("tcp")[0]]
    assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) <= 1e-3


def test_segment_horizon_grows_obstacles_by_speed_times_time():
    # point robot (q is the sphere centre, r 0.05) moving away from a sphere of r 0.1 at 0.5 m/s
    scene = Scene()
    scene.add("ball", Sphere(0.1), position=(0.0, 0.0, 0.0), max_speed=0.5)
    checker = CollisionChecker(point_robot(2, limit=1.0), scene=scene)
    a, b = np.array([0.3, 0.0]), np.array([0.3, 0.0])
    gap = 0.3 - 0.15  # clearance at a
    native = checker._native
    free = lambda horizon: native.segment(a, b, 0, 0.0, 4096, horizon)[0]  # noqa: E731
    assert free(0.99 * gap / 0.5) and not free(1.01 * gap / 0.5)
    # the growth ramps along the motion: moving away at 1 m/s outruns the obstacle's 0.5 m/s
    away = np.array([0.9, 0.0])
    assert native.segment(a, away, 0, 0.0, 4096, 2.0 * 0.6)[0]
    assert not native.segment(away, a, 0, 0.0, 4096, 2.0 * 0.6)[0]


def test_blocked_when_no_certified_step_exists():
    scene = Scene()
    scene.add("ball", Sphere(0.1), position=(0.0, 0.0, 0.0), max_speed=2.0)
    checker = CollisionChecker(point_robot(2, limit=1.0), scene=scene)
    c = ReactiveController(checker, [0.9, 0.0], max_velocity=0.1, max_acceleration=0.5, rule="stop")
    s = c.step([0.152, 0.0], 0.01)  # 2 mm clear, the obstacle could close 2 cm in one tick
    assert s.status is ReactiveStatus.BLOCKED
    assert np.array_equal(s.velocity, [0.0, 0.0]) and np.array_equal(s.q, [0.152, 0.0])
    # the backup rule evades instead, certified for as long as the speed ball leaves the point clear
    c = ReactiveController(checker, [0.9, 0.0], max_velocity=0.1, max_acceleration=0.5)
    s = c.step([0.152, 0.0], 0.01)
    assert s.status is ReactiveStatus.EVADING
    assert s.horizon == pytest.approx(0.002 / 2.0, abs=1e-5) and s.horizon < 0.002 / 2.0
    assert s.separation == pytest.approx(0.002, abs=1e-9)


def test_scene_moves_update_the_controller_in_place():
    scene = Scene()
    scene.add("ball", Sphere(0.05), position=(5.0, 0.0, 0.0), max_speed=0.2)
    checker = CollisionChecker(point_robot(2, limit=1.0), scene=scene)
    c = ReactiveController(checker, [0.9, 0.0])
    far = c.step([0.0, 0.0], DT)
    assert far.nearest_pair is None
    scene.move("ball", position=(0.2, 0.0, 0.0))
    near = c.step([0.0, 0.0], DT)
    assert near.nearest_pair == ("l1", "ball")
    assert near.distance == pytest.approx(0.1, abs=1e-9)


def test_a_step_is_a_frozen_dataclass_like_one_built_field_by_field():
    scene = Scene()
    scene.add("ball", Sphere(0.05), position=(0.2, 0.0, 0.0))
    step = ReactiveController(CollisionChecker(point_robot(2, limit=1.0), scene=scene), [0.9, 0.0]).step([0.0, 0.0], DT)
    fields = {f.name: getattr(step, f.name) for f in dataclasses.fields(step)}
    assert step == ReactiveStep(**fields) and repr(step) == repr(ReactiveStep(**fields))
    assert step.nearest_pair == ("l1", "ball")
    with pytest.raises(dataclasses.FrozenInstanceError):
        step.clearance = 1.0


def _ball_and_point(max_speed: float):
    scene = Scene()
    scene.add("ball", Sphere(0.1), position=(0.0, 0.0, 0.0), max_speed=max_speed)
    return scene, CollisionChecker(point_robot(2, limit=1.0), scene=scene)


#: Repulsion only (the point's goal is where it is), limits out of the way, no separation monitoring.
GIVE_WAY = dict(influence=0.3, safety_distance=0.05, approach_speed=0.5, anticipation=0.0,
                max_velocity=5.0, max_acceleration=1e3, rule="stop")


def test_the_arm_backs_off_as_fast_as_an_obstacle_comes():
    """At the safety distance the damper lets the pair close at 0: the point (r 0.05) backs off
    along the witness direction at the speed the ball (r 0.1) came over the last tick; nearer or
    farther, at the documented rate; motion across the witness direction is no approach."""
    dt, c = 0.01, 0.4
    for ds_offset in (0.0, 0.03, -0.02):
        scene, checker = _ball_and_point(max_speed=0.5)
        x = c * dt + 0.15 + 0.05 + ds_offset  # clearance after the ball's move: d_s + offset
        ctrl = ReactiveController(checker, [x, 0.0], **GIVE_WAY)
        first = ctrl.step([x, 0.0], dt)  # the ball not seen moving yet: pushed only below d_s
        assert first.velocity[0] == pytest.approx(max(0.0, -0.5 * (x - 0.15 - 0.05) / 0.25), abs=1e-12)
        scene.move("ball", position=(c * dt, 0.0, 0.0))
        s = ctrl.step([x, 0.0], dt)
        d = x - c * dt - 0.15
        expected = c - (0.5 + c) * (d - 0.05) / (0.3 - 0.05)
        assert s.velocity[0] == pytest.approx(expected, abs=1e-9) and s.velocity[1] == 0.0
        if ds_offset == 0.0:
            assert s.velocity[0] == pytest.approx(c, abs=1e-9)
    scene, checker = _ball_and_point(max_speed=0.5)
    ctrl = ReactiveController(checker, [0.2, 0.0], **GIVE_WAY)
    ctrl.step([0.2, 0.0], dt)
    scene.move("ball", position=(0.0, c * dt, 0.0))  # across the witness direction (and a little away)
    assert np.array_equal(ctrl.step([0.2, 0.0], dt).velocity, [0.0, 0.0])


def test_an_obstacle_at_rest_repels_as_a_static_one_and_reset_forgets_its_motion():
    """The declared speed bound enters the safety rule only: a ball at rest declared at 1 m/s gives
    the step a static ball gives; after reset() an earlier move is not taken for motion."""
    dt, q, goal = 0.001, [-0.3, 0.0], [0.9, 0.3]  # toward the ball; the goal far from it: no relief
    options = dict(GIVE_WAY, anticipation=0.25)
    steps = []
    for max_speed in (0.0, 1.0):
        scene, checker = _ball_and_point(max_speed)
        ctrl = ReactiveController(checker, goal, **options)
        ctrl.step(q, dt)
        ctrl.reset()
        steps.append(ctrl.step(q, dt))
    assert np.array_equal(steps[0].velocity, steps[1].velocity)
    scene, checker = _ball_and_point(1.0)
    ctrl = ReactiveController(checker, goal, **options)
    ctrl.step(q, dt)
    scene.move("ball", position=(-0.001, 0.0, 0.0))
    ctrl.reset()
    fresh = ReactiveController(checker, goal, **options).step(q, dt)
    assert np.array_equal(ctrl.step(q, dt).velocity, fresh.velocity)


@pytest.mark.parametrize("bad, error", [
    (dict(gain=0.0), ParameterError), (dict(max_velocity=-1.0), ParameterError),
    (dict(max_velocity=[1.0, 2.0]), ParameterError), (dict(max_samples=0), ParameterError),
    (dict(anticipation=float("nan")), ParameterError),
    (dict(max_acceleration=[1.0] * 6 + [np.nan]), ParameterError),
    (dict(safety_distance=0.2, influence=0.1), ParameterError),
    (dict(group="no_such_group"), ParameterError), (dict(rest=[0.0] * 3), ConfigurationError),
])
def test_bad_options_are_named(bad, error):
    with pytest.raises(error):
        ReactiveController(demo_checker(), GOAL, **bad)


def test_bad_goals_and_steps_are_named():
    checker = demo_checker()
    with pytest.raises(ParameterError, match="not a link"):
        ReactiveController(checker, Pose("hand", (0.5, 0.0, 0.2)))
    with pytest.raises(ConfigurationError):
        ReactiveController(checker, [0.0] * 3)
    c = ReactiveController(checker, GOAL)
    with pytest.raises(ParameterError, match="dt"):
        c.step(START, 0.0)
    with pytest.raises(ConfigurationError):
        c.step([0.0, 9.0, 0, 0, 0, 0, 0], DT)
    # float64 arrays go straight to the core, which refuses them; the error still names the value
    with pytest.raises(ConfigurationError, match="joint2"):
        c.step(np.array([0.0, 9.0, 0, 0, 0, 0, 0]), DT)
    with pytest.raises(ConfigurationError, match="NaN|finite"):
        c.step(np.array([np.nan, 0.0, 0, 0, 0, 0, 0]), DT)
    for dt in (0.0, -DT, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="dt"):
            c.step(np.array(START), dt)
    assert np.array_equal(c.velocity, np.zeros(7))  # refused steps leave the controller as it was
    with pytest.raises(SceneError, match="max_speed"):
        Scene().add("ball", Sphere(0.1), max_speed=-1.0)
    with pytest.raises(ParameterError, match="position_tolerance"):
        Pose("tcp", (0.5, 0.0, 0.2), position_tolerance=0.0)
    with pytest.raises(ParameterError, match="position"):
        Pose("tcp", (0.5, 0.0))
    with pytest.raises(ValueError, match="horizon"):
        checker._native.segment(np.array(START), np.array(GOAL), 0, 0.0, 64, -1.0)


def test_moves_keep_the_speed_bound():
    scene = Scene()
    scene.add("ball", Sphere(0.1), max_speed=0.7)
    assert scene.move("ball", position=(1.0, 0.0, 0.0)).max_speed == 0.7


def test_obstacles_added_after_the_goal_are_seen():
    # the goal relief is per pair: a scene whose pairs change under the controller gets new relief
    scene = Scene()
    checker = CollisionChecker(point_robot(2, limit=1.0), scene=scene)
    c = ReactiveController(checker, [0.9, 0.0])
    assert c.step([0.0, 0.0], DT).nearest_pair is None
    for i in range(3):
        scene.add(f"ball{i}", Sphere(0.05), position=(0.1 + 0.3 * i, 0.17, 0.0))
    s = c.step([0.0, 0.0], DT)
    assert s.nearest_pair == ("l1", "ball0")
    steps = _run(c, s.q, 800)
    assert steps[-1].status is ReactiveStatus.REACHED
    assert min(st.distance for st in steps) > 0


def test_set_goal_and_reset():
    checker = CollisionChecker(point_robot(2, limit=1.0))
    c = ReactiveController(checker, [0.5, 0.0], max_acceleration=1.0)
    s = _run(c, np.array([0.0, 0.0]), 50)[-1]
    assert s.velocity[0] > 0 and np.allclose(c.velocity, s.velocity)
    c.set_goal([-0.5, 0.0])
    assert np.allclose(c.goal, [-0.5, 0.0])
    nxt = c.step(s.q, DT)
    assert nxt.velocity[0] == pytest.approx(s.velocity[0] - 1.0 * DT)  # braking within the limit
    c.reset()
    assert np.array_equal(c.velocity, [0.0, 0.0])
    assert c.step(s.q, DT).velocity[0] == pytest.approx(-1.0 * DT)


def test_local_minimum_reported_and_escaped_by_planning():
    from planning_worlds import WALL, world

    checker = world(WALL)
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    stuck = ReactiveController(checker, goal, stall_time=0.2)
    steps = _run(stuck, start, 1500)
    assert steps[-1].status is ReactiveStatus.LOCAL_MINIMUM
    assert steps[-1].q[0] < 0
    c = ReactiveController(checker, goal, stall_time=0.2, escape=True, escape_options={"seed": 3})
    steps = _run(c, start, 4000)
    statuses = {s.status for s in steps}
    assert ReactiveStatus.ESCAPING in statuses
    assert steps[-1].status is ReactiveStatus.REACHED
    assert min(s.clearance for s in steps) > 0


@pytest.mark.parametrize("scenario", scenarios(), ids=lambda s: s.name)
def test_scenario_steps_are_free_against_the_true_trajectories(scenario):
    """coal, densely along every tick: a tick the controller took (not BLOCKED) never touches an
    obstacle; where it is BLOCKED the arm stands still."""
    need("pinocchio")
    from fieldplan.app.peers import CoalPeer, dense_trajectory_clearance

    run = run_scenario(scenario)
    peer = CoalPeer(demo_checker(scenario.obstacles))
    dense = dense_trajectory_clearance(peer, run)
    taken = np.array([s is not ReactiveStatus.BLOCKED for s in run.statuses])
    assert (dense[taken] > 0).all()
    still = ~taken
    assert np.array_equal(run.Q[1:][still], run.Q[:-1][still])
    # the reported clearance bounds the step with the obstacles where they were at its start
    held = dense_trajectory_clearance(peer, run, obstacles_held=True)
    assert (run.clearances <= held + 1e-6).all()


def test_coal_peer_moves_a_point_cloud_with_its_pose():
    """coal's spheres of a cloud follow ``CoalPeer.move``: after moving the person's cloud its
    pair distances are those of a peer built with the cloud there, and those of the checker, whose
    scene replaced the cloud by its points shifted (as the sensed scenario hands them)."""
    need("pinocchio")
    from fieldplan import PointCloud
    from fieldplan.app.peers import CoalPeer
    from fieldplan.app.scenarios import MovingObstacle, person_cloud

    cloud = person_cloud()
    here = MovingObstacle("person", cloud, (0.95, 0.6, 0.0), (0.0, -1.0, 0.0))
    peer = CoalPeer(demo_checker([here]), scope="world")
    there = np.eye(4)
    there[:3, 3] = (0.8, -0.1, 0.05)
    peer.move("person", there)
    moved = MovingObstacle("person", cloud, tuple(there[:3, 3]), (0.0, 0.0, 0.0))
    fresh = CoalPeer(demo_checker([moved]), scope="world")
    assert peer.pairs == fresh.pairs
    checker = demo_checker([here])
    checker.scene.replace("person", PointCloud(cloud.points + there[:3, 3] - here.start, cloud.radius))
    for q in (START, GOAL, np.add(START, GOAL) / 2):
        d = peer.pair_distances(peer.configuration(np.asarray(q)))
        assert np.allclose(d, fresh.pair_distances(fresh.configuration(np.asarray(q))), atol=1e-9)
        ours = checker.pair_distances(q, scope="world")
        index = {pair: k for k, pair in enumerate(ours.pairs)}
        mine = np.array([ours.distances[index[p]] for p in peer.pairs])
        exact = np.array([a not in peer.sampled_bodies for a, _ in peer.pairs])  # else coal's is an upper bound
        assert exact.any() and np.allclose(mine[exact], d[exact], atol=1e-5) and (mine <= d + 1e-5).all()
        assert d.min() < 0.3  # the cloud is near the arm, not out of the way


def test_only_a_point_cloud_can_be_sensed():
    from fieldplan.app.scenarios import MovingObstacle

    with pytest.raises(ParameterError, match="'ball': only a PointCloud can be sensed, got a Sphere"):
        MovingObstacle("ball", Sphere(0.1), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), sensed=True)


def test_plan_accepts_a_pose_goal():
    from fieldplan import PlanStatus, plan

    checker = demo_checker()
    pose = Pose("tcp", (0.45, -0.2, 0.15), (1.0, 0.0, 0.0, 0.0))
    result = plan(checker, START, pose, seed=1)
    assert result.status is PlanStatus.SUCCESS
    T = np.asarray(checker.kinematics.fk(result.path[-1]))[checker.kinematics.link_indices("tcp")[0]]
    assert np.linalg.norm(T[:3, 3] - pose.position) <= 1e-3
    with pytest.raises(ConfigurationError, match="no collision-free"):
        plan(checker, START, Pose("tcp", (5.0, 0.0, 0.0), None))


def test_a_replaced_cloud_steps_as_a_fresh_controller():
    """Scene.replace at every tick (a sensor's cloud): each step is the one a controller built on
    that scene takes from the same state, and the pair it names is the nearest of pairs()."""
    from fieldplan import PointCloud

    rng = np.random.default_rng(3)

    def cloud(n):
        return PointCloud(rng.uniform((0.25, -0.3, 0.0), (0.6, 0.3, 0.3), (n, 3)), 0.01)

    scene = Scene()
    scene.add("cloud", cloud(300))
    checker = demo_checker()
    checker.set_scene(scene)
    c = ReactiveController(checker, GOAL)
    q = np.array(START, dtype=float)
    named = []
    for n in (300, 2000, 0, 40, 900):
        scene.replace("cloud", cloud(n))
        c.reset()
        step = c.step(q, DT)
        fresh_checker = demo_checker()
        fresh_checker.set_scene(scene.copy())
        ref = ReactiveController(fresh_checker, GOAL).step(q, DT)
        np.testing.assert_array_equal(step.q, ref.q)
        np.testing.assert_array_equal(step.velocity, ref.velocity)
        assert (step.status, step.clearance, step.nearest_pair, step.distance) == (
            ref.status, ref.clearance, ref.nearest_pair, ref.distance)
        if step.nearest_pair is not None:
            assert step.nearest_pair in checker.pairs()
            named.append(step.nearest_pair[1])
        q = step.q
    assert any(name.startswith("cloud[") for name in named), named  # the cloud was near the arm


def test_a_body_replaced_in_place_is_measured_afresh_by_the_next_step():
    """Steps warm-start GJK from each pair's simplex of the step before; when the scene's bodies
    change (a box replaced by a ball inside it, same obstacle index), the next step measures the
    ball, not the box through its old simplex."""
    from fieldplan import Box

    scene = Scene()
    scene.add("block", Box((0.2, 0.2, 0.2)), position=(0.3, 0.0, 0.0))
    checker = CollisionChecker(point_robot(2, limit=1.0), scene=scene)  # l1: a ball of 5 cm
    c = ReactiveController(checker, [0.0, 0.9], influence=0.3)
    before = c.step([0.0, 0.0], DT)
    assert before.nearest_pair == ("l1", "block")
    assert before.distance == pytest.approx(0.15, abs=1e-9)  # the box's face at x = 0.2
    scene.replace("block", Sphere(0.05))
    after = c.step(before.q, DT)
    assert after.nearest_pair == ("l1", "block")
    assert after.distance == pytest.approx(np.hypot(0.3 - before.q[0], before.q[1]) - 0.1, abs=1e-9)
