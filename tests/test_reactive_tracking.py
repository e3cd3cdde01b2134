"""The reactive controller tracking a timed trajectory (issue 33): exact where nothing threatens,
waiting for a crossing ball and resuming, judged by the trajectory's own samples and by coal."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from conftest import need

import fieldplan as fp
from fieldplan.app.scenarios import GOAL, START, demo_checker, run_scenario
from fieldplan.errors import FieldplanWarning, ParameterError

DT = 0.002  # [s] 500 Hz


@pytest.fixture(scope="module")
def checker():
    return demo_checker()


def timed(checker, path):
    """``path`` retimed within the limits a default controller keeps (so it can follow it exactly)."""
    limits = fp.ReactiveController(checker, path[-1])
    return fp.retime(path, checker, max_velocity=limits.max_velocity, max_acceleration=limits.max_acceleration)


def planned_trajectories(checker, count=3, seed=33):
    """Plans from START to goals drawn uniformly within the joint limits (±2 rad), kept when free."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(checker.robot.lower_limits, -2.0), np.minimum(checker.robot.upper_limits, 2.0)
    out = []
    while len(out) < count:
        goal = rng.uniform(lo, hi)
        if checker.check_collision(goal):
            continue
        result = fp.plan(checker, START, goal, seed=int(rng.integers(1 << 31)))
        if result.status is fp.PlanStatus.SUCCESS:
            out.append(timed(checker, result.path))
    return out


def test_follows_a_planned_trajectory_sample_by_sample(checker):
    for traj in planned_trajectories(checker):
        controller = fp.ReactiveController(checker, traj)
        q = np.array(START, dtype=float)
        ticks = int(np.ceil(traj.duration / DT)) + 1
        for k in range(ticks):
            step = controller.step(q, DT)
            q = step.q
            assert controller.trajectory_time == pytest.approx(min(traj.duration, (k + 1) * DT), abs=1e-12)
            np.testing.assert_allclose(q, traj.sample((k + 1) * DT).positions, atol=1e-9)
            if step.status is fp.ReactiveStatus.REACHED:
                break
            assert step.status is fp.ReactiveStatus.MOVING
        assert step.status is fp.ReactiveStatus.REACHED
        assert k * DT <= traj.duration + DT
        np.testing.assert_allclose(q, traj.end_position, atol=1e-9)


def test_waits_for_crossing_balls_and_resumes():
    need("coal")
    need("pinocchio")
    from fieldplan.app.crossings import judge, random_crossings

    traj = timed(demo_checker(), [START, GOAL])
    tolerance = 0.05
    waited = 0
    for crossing in random_crossings(seed=33, count=6):
        run = run_scenario(dataclasses.replace(crossing.scenario, goal=traj), escape=False,
                           tracking_tolerance=tolerance)
        verdict = judge(run)
        assert not verdict.contact, crossing.scenario.name
        assert verdict.reached, crossing.scenario.name
        np.testing.assert_allclose(run.Q[-1], traj.end_position, atol=2e-3)
        # the clock ran only over ticks that started within the tolerance of the reference
        clock = np.concatenate(([0.0], run.trajectory_times))
        ran = np.flatnonzero(np.diff(clock) > 0)
        lag = np.abs(run.Q[ran] - traj.sample(clock[ran]).positions).max(axis=1)
        assert (lag <= tolerance + 1e-12).all(), crossing.scenario.name
        waited += verdict.time_to_goal > traj.duration + 0.1
    assert waited >= 1


def test_bad_trajectory_goals_raise(checker):
    traj = planned_trajectories(checker, count=1)[0]
    reversed_names = fp.Trajectory(traj.joint_names[::-1], traj.breaks, traj.coefficients)
    with pytest.raises(ParameterError, match="joints"):
        fp.ReactiveController(checker, reversed_names)
    with pytest.raises(ParameterError, match="escape"):
        fp.ReactiveController(checker, traj, escape=True)
    moved = np.flatnonzero(np.ptp(traj.sample(traj.breaks).positions, axis=0) > 0)
    held = [traj.joint_names[i] for i in range(traj.n_dof) if i != moved[0]]
    with pytest.raises(ParameterError, match=repr(traj.joint_names[moved[0]])):
        fp.ReactiveController(checker, traj, group=held)
    with pytest.raises(ParameterError, match="tracking_tolerance"):
        fp.ReactiveController(checker, traj, tracking_tolerance=0.0)


def test_set_goal_restarts_the_clock(checker):
    traj = planned_trajectories(checker, count=1)[0]
    controller = fp.ReactiveController(checker, GOAL)
    assert controller.trajectory_time == 0.0
    controller.set_goal(traj)
    q = np.array(START, dtype=float)
    for _ in range(10):
        q = controller.step(q, DT).q
    assert controller.trajectory_time == pytest.approx(10 * DT)
    controller.set_goal(traj)
    assert controller.trajectory_time == 0.0
    assert controller.goal is traj


def test_a_trajectory_timed_beyond_the_controllers_limits_warns(checker):
    fast = fp.retime([START, GOAL], checker, max_acceleration=2 * fp.planning.reactive.DEFAULT_MAX_ACCELERATION)
    with pytest.warns(FieldplanWarning, match="joint1.*acceleration 10, above the controller's limit 5"):
        fp.ReactiveController(checker, fast)
    default = fp.plan(checker, START, GOAL, seed=0, timed=True).trajectory  # within the controller's defaults
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fp.ReactiveController(checker, default)
