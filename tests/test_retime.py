"""retime and Trajectory: limits at every sample, exact stops, durations against toppra, files, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import need

from fieldplan import (
    ConfigurationError,
    KinematicLimitError,
    ParameterError,
    Scene,
    ShapeError,
    Sphere,
    Trajectory,
    UncertifiedPathError,
    load_robot,
    plan,
    retime,
)
from fieldplan.planning.blended_path import BlendedPath
from fieldplan.planning.motion import path_is_free
from fieldplan.planning.retime import DEFAULT_ACCELERATION

RATE = 1000.0  # [Hz] of the finite-difference checks
REL = 1e-6


@pytest.fixture(scope="module")
def zigzag(panda):
    """A free 5-waypoint path of the arm (fingers still), sharp and gentle corners."""
    q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8, 0.02])
    steps = np.array([[0.6, 0.2, 0.0, 0.3, 0.0, 0.0, 0.4, 0], [0.0, 0.3, 0.5, -0.2, 0.4, 0.2, 0.0, 0],
                      [-0.5, 0.1, 0.0, 0.3, 0.0, -0.3, 0.6, 0], [0.05, 0.0, 0.4, 0.0, 0.3, 0.0, 0.0, 0]])
    path = np.vstack([q0, q0 + np.cumsum(steps, axis=0)])
    assert path_is_free(panda, path).free
    return path


def assert_within_limits(traj: Trajectory, jerk: bool = False):
    """Finite differences at 1 kHz and the sampled states stay within the limits (1e-6 relative)."""
    t = np.arange(0.0, traj.duration, 1.0 / RATE)
    pts = traj.sample(t)
    dt = 1.0 / RATE
    q = pts.positions
    assert np.all(np.abs(np.diff(q, axis=0)) / dt <= traj.max_velocity * (1 + REL))
    assert np.all(np.abs(np.diff(q, 2, axis=0)) / dt**2 <= traj.max_acceleration * (1 + REL))
    assert np.all(np.abs(pts.velocities) <= traj.max_velocity * (1 + REL))
    assert np.all(np.abs(pts.accelerations) <= traj.max_acceleration * (1 + REL))
    if jerk:
        assert np.all(np.abs(np.diff(q, 3, axis=0)) / dt**3 <= traj.max_jerk * (1 + REL))
    assert np.all(q >= traj_limits(traj)[0] - 1e-12) and np.all(q <= traj_limits(traj)[1] + 1e-12)


def traj_limits(traj):
    P = traj.path.waypoints
    return P.min(axis=0), P.max(axis=0)


@pytest.mark.parametrize("mode", ["blend", "stop", "jerk"])
def test_limits_hold_at_every_sample(panda, zigzag, mode):
    kw = {"blend": {}, "stop": {"max_deviation": 0.0}, "jerk": {"max_jerk": 40.0}}[mode]
    traj = retime(zigzag, panda, max_acceleration=8.0, **kw)
    assert_within_limits(traj, jerk=mode == "jerk")
    # the limits are reached: the profile is not merely feasible
    if mode == "jerk":
        assert np.max(np.abs(6.0 * traj.coefficients[:, 3]) / traj.max_jerk) == pytest.approx(1.0)
    else:
        assert np.max(np.abs(traj.accelerations) / traj.max_acceleration) == pytest.approx(1.0)
    assert np.max(np.abs(traj.velocities) / traj.max_velocity) > 0.5


@pytest.mark.parametrize("mode", ["blend", "stop", "jerk"])
def test_positions_exact_at_stops_and_ends(panda, zigzag, mode):
    kw = {"blend": {}, "stop": {"max_deviation": 0.0}, "jerk": {"max_jerk": 40.0}}[mode]
    traj = retime(zigzag, panda, **kw)
    assert traj.stop_waypoints[0] == 0 and traj.stop_waypoints[-1] == len(zigzag) - 1
    if mode != "blend":
        assert list(traj.stop_waypoints) == list(range(len(zigzag)))
    pts = traj.sample(traj.stop_times)
    assert np.array_equal(pts.positions, zigzag[traj.stop_waypoints])
    assert np.all(pts.velocities == 0.0)
    assert np.array_equal(traj.sample([traj.duration, traj.duration + 1.0]).positions, zigzag[[-1, -1]])
    assert np.array_equal(traj.sample(-1.0).positions, zigzag[0])


def test_blends_shorten_the_trajectory_and_stay_certified(panda, zigzag):
    blended = retime(zigzag, panda)
    stopped = retime(zigzag, panda, max_deviation=0.0)
    assert (blended.path.blends[1:-1] > 0).all()
    assert blended.duration < 0.9 * stopped.duration
    assert blended.clearance > panda.padding
    dense = blended.sample(np.linspace(0.0, blended.duration, 4001)).positions
    assert not panda.check_batch(dense).any()
    # the curve is the blended path: its middle is within max_deviation of the waypoint
    mid = blended.path.evaluate(blended.path.breaks[:-1][blended.path.kinds == 1] + blended.path.blends[1:-1] * 1.0)
    assert np.all(np.linalg.norm(mid - zigzag[1:-1], axis=1) <= 0.1 + 1e-12)


def test_a_blend_that_cannot_be_certified_shrinks(panda, zigzag, monkeypatch):
    """Each failed chord certification halves the blend; one that never passes stops the corner.
    (That the certification itself is right is the dense coal re-check's business, below.)"""
    from fieldplan.planning import retime as module

    monkeypatch.setattr(module, "_certified_clearance", lambda checker, path: checker.padding + 2e-9)
    calls = []

    def chords_free(fails):
        def check(world, points, padding):
            calls.append(padding)
            return len(calls) > fails
        return check

    monkeypatch.setattr(module, "_chords_free", chords_free(0))
    full = retime(zigzag, panda).path.blends
    assert (full[1:-1] > 0).all()
    calls.clear()
    monkeypatch.setattr(module, "_chords_free", chords_free(2 * 2))  # two sizes, each at two levels
    shrunk = retime(zigzag, panda)
    assert shrunk.path.blends[1] == full[1] / 4 and np.array_equal(shrunk.path.blends[2:], full[2:])
    monkeypatch.setattr(module, "_chords_free", lambda world, points, padding: False)
    stopped = retime(zigzag, panda)
    assert np.all(stopped.path.blends == 0.0) and list(stopped.stop_waypoints) == list(range(len(zigzag)))
    assert stopped.duration == pytest.approx(retime(zigzag, panda, max_deviation=0.0).duration, rel=1e-12)


def test_robot_without_checker_stops_at_every_corner(panda, zigzag):
    traj = retime(zigzag, panda.robot)
    assert list(traj.stop_waypoints) == list(range(len(zigzag)))
    assert math.isnan(traj.clearance)
    assert traj.duration == pytest.approx(retime(zigzag, panda, max_deviation=0.0).duration, rel=1e-12)


def test_stopping_segment_is_the_closed_form(panda):
    """One straight segment from rest to rest: bang-coast-bang in the path speed."""
    q0 = np.zeros(panda.robot.n_dof)
    q0[3] = -1.5
    q1 = q0.copy()
    q1[0] = 2.0
    traj = retime(np.stack([q0, q1]), panda, max_velocity=1.0, max_acceleration=2.0)
    assert traj.duration == pytest.approx(2.0 / 1.0 + 1.0 / 2.0, rel=1e-12)  # L / v + v / a
    short = retime(np.stack([q0, q1]), panda, max_velocity=10.0, max_acceleration=2.0)
    assert short.duration == pytest.approx(2.0 * math.sqrt(2.0 / 2.0), rel=1e-12)  # 2 sqrt(L / a)


def test_limits_defaults_scales_and_dicts(panda, zigzag):
    traj = retime(zigzag, panda)
    urdf = [panda.robot.joint[n].limit.velocity for n in panda.robot.actuated_joint_names]
    assert np.array_equal(traj.max_velocity, urdf)
    assert np.all(traj.max_acceleration == DEFAULT_ACCELERATION)
    scaled = retime(zigzag, panda, velocity_scale=0.5, acceleration_scale=0.25)
    assert np.allclose(scaled.max_velocity, 0.5 * np.array(urdf))
    assert np.all(scaled.max_acceleration == 0.25 * DEFAULT_ACCELERATION)
    assert scaled.duration > traj.duration
    one = retime(zigzag, panda, max_acceleration={"panda_joint1": 5.0})
    assert one.max_acceleration[0] == 5.0 and np.all(one.max_acceleration[1:] == DEFAULT_ACCELERATION)
    assert retime(zigzag, panda, max_velocity=np.full(panda.robot.n_dof, 0.3)).duration > traj.duration


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_bad_limits_raise_naming_the_joint(panda, zigzag, bad):
    with pytest.raises(KinematicLimitError, match="panda_joint3"):
        retime(zigzag, panda, max_velocity={"panda_joint3": bad})
    with pytest.raises(KinematicLimitError, match="panda_joint4"):
        retime(zigzag, panda, max_acceleration={"panda_joint4": bad})
    with pytest.raises(KinematicLimitError, match="panda_joint1"):
        retime(zigzag, panda, max_jerk=np.full(panda.robot.n_dof, bad))


TWO_JOINTS = """<robot name="two">
  <link name="base"/><link name="a"/><link name="b"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="0"/></joint>
  <joint name="elbow" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1.5"/></joint>
</robot>"""


def test_missing_urdf_velocity_raises_naming_the_joint():
    robot = load_robot(TWO_JOINTS)
    path = np.array([[0.0, 0.0], [0.5, 0.2]])
    with pytest.raises(KinematicLimitError, match="'shoulder'.*URDF"):
        retime(path, robot)
    assert retime(path, robot, max_velocity={"shoulder": 1.0}).duration > 0  # overridden
    assert retime(np.array([[0.0, 0.0], [0.0, 0.2]]), robot).duration > 0  # the joint does not move


def test_bad_arguments_raise(panda, zigzag):
    with pytest.raises(ConfigurationError, match="panda_jointX"):
        retime(zigzag, panda, max_velocity={"panda_jointX": 1.0})
    for name in ("velocity_scale", "acceleration_scale"):
        for bad in (0.0, 1.5, math.nan):
            with pytest.raises(ParameterError, match=name):
                retime(zigzag, panda, **{name: bad})
    with pytest.raises(ShapeError):
        retime(zigzag[:, :3], panda)
    with pytest.raises(ConfigurationError, match="waypoint 2"):
        retime(np.where(np.arange(5)[:, None] == 2, np.nan, zigzag), panda)
    with pytest.raises(ParameterError, match="max_deviation"):
        retime(zigzag, panda, max_deviation=-0.1)
    with pytest.raises(ParameterError, match="CollisionChecker or a RobotModel"):
        retime(zigzag, "panda")


def test_a_path_in_collision_raises(panda):
    q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8, 0.02])
    q1 = q0 + np.array([0.0, 1.5, 0.0, 1.0, 0.0, 0.0, 0.0, 0])
    scene = Scene()
    scene.add("ball", Sphere(0.1), position=panda.robot.fk(0.5 * (q0 + q1))[panda.robot.link_index["panda_hand"], :3, 3])
    panda.set_scene(scene)
    try:
        with pytest.raises(UncertifiedPathError, match="segment 0"):
            retime(np.stack([q0, q1]), panda)
    finally:
        panda.set_scene(Scene())


def test_single_waypoint_and_repeats(panda, zigzag):
    one = retime(zigzag[:1], panda)
    assert one.duration == 0.0 and np.array_equal(one.sample([0.0, 1.0]).positions, zigzag[[0, 0]])
    doubled = retime(np.repeat(zigzag, 2, axis=0), panda)
    assert doubled.duration == pytest.approx(retime(zigzag, panda).duration, rel=1e-12)
    # a waypoint inside a straight run is not a corner
    mid = np.insert(zigzag, 1, 0.5 * (zigzag[0] + zigzag[1]), axis=0)
    assert retime(mid, panda, max_deviation=0.0).duration == pytest.approx(
        retime(zigzag, panda, max_deviation=0.0).duration, rel=1e-12)


def test_sample_is_vectorised_and_uniform(panda, zigzag):
    traj = retime(zigzag, panda)
    t = np.linspace(0.0, traj.duration, 12).reshape(3, 4)
    pts = traj.sample(t)
    assert pts.positions.shape == (3, 4, panda.robot.n_dof)
    looped = np.array([traj.sample(x).positions for x in t.ravel()])
    assert np.array_equal(pts.positions.reshape(12, -1), looped)
    u = traj.sample_uniform(50.0)
    assert u.times[0] == 0.0 and u.times[-1] == traj.duration
    assert np.allclose(np.diff(u.times)[:-1], 0.02)
    assert traj.positions.shape == (traj.times.size, panda.robot.n_dof)
    with pytest.raises(ParameterError, match="rate_hz"):
        traj.sample_uniform(0.0)


def test_save_load_and_joint_trajectory(panda, zigzag, tmp_path):
    traj = retime(zigzag, panda)
    for suffix in (".json", ".npz"):
        back = Trajectory.load(traj.save(tmp_path / f"t{suffix}"))
        assert back.joint_names == traj.joint_names
        assert np.array_equal(back.breaks, traj.breaks) and np.array_equal(back.coefficients, traj.coefficients)
        assert back.clearance == traj.clearance and np.array_equal(back.max_velocity, traj.max_velocity)
        assert np.array_equal(back.stop_times, traj.stop_times)
        assert np.array_equal(back.path.blends, traj.path.blends)
        assert np.array_equal(back.sample(traj.duration).positions, zigzag[-1])
    rows = (traj.save(tmp_path / "t.csv", rate_hz=100.0)).read_text().splitlines()
    assert rows[0].startswith("t,q[panda_joint1]") and rows[0].endswith("a[panda_finger_joint1]")
    assert len(rows) == 1 + traj.sample_uniform(100.0).times.size
    msg = traj.to_joint_trajectory()
    assert msg["joint_names"] == list(panda.robot.actuated_joint_names)
    last = msg["points"][-1]
    assert last["time_from_start"]["sec"] + 1e-9 * last["time_from_start"]["nanosec"] == pytest.approx(traj.duration, abs=1e-9)
    assert set(last) == {"positions", "velocities", "accelerations", "time_from_start"}
    json.dumps(msg)  # plain numbers
    with pytest.raises(ParameterError, match="suffix"):
        traj.save(tmp_path / "t.txt")
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ParameterError, match="not a fieldplan trajectory"):
        Trajectory.load(tmp_path / "bad.json")


def test_plan_timed_carries_the_trajectory(panda):
    q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8, 0.02])
    q1 = q0 + np.array([1.0, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0])
    result = plan(panda, q0, q1, seed=0, timed=True)
    assert result.success and isinstance(result.trajectory, Trajectory)
    assert np.array_equal(result.trajectory.sample(result.trajectory.duration).positions, q1)
    assert plan(panda, q0, q1, seed=0).trajectory is None
    with pytest.raises(ParameterError, match="timed"):
        plan(panda, q0, q1, timed=1)


def test_blended_path_rejects_bad_blends():
    with pytest.raises(ParameterError, match="overlap"):
        BlendedPath(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]]), np.array([0.0, 0.6, 0.6, 0.0]))
    with pytest.raises(ParameterError):
        BlendedPath(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.1, 0.0]))


# ------------------------------------------------------------------ toppra


def test_durations_match_toppra_on_the_same_path(panda, zigzag):
    need("toppra")
    from fieldplan.app.retime_peers import toppra_duration

    for acc in (1.0, 8.0):
        blended = retime(zigzag, panda, max_acceleration=acc)
        stopped = retime(zigzag, panda, max_acceleration=acc, max_deviation=0.0)
        # stopping at the corners: exactly time-optimal, toppra within its discretisation
        assert stopped.duration == pytest.approx(toppra_duration(stopped.path, stopped.max_velocity,
                                                                 stopped.max_acceleration), rel=2e-3)
        reference = toppra_duration(blended.path, blended.max_velocity, blended.max_acceleration)
        assert 0.97 * reference <= blended.duration <= 1.05 * reference
