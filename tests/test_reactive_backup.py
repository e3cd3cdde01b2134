"""The backup rule of the reactive controller: the obstacle model (speed and acceleration bounds,
velocity from a tracker or from poses), the certified horizon, separation monitoring, and seeded
random crossings judged by coal against the ball's true trajectory."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import need
from planning_worlds import point_robot

from fieldplan import CollisionChecker, Scene, Sphere
from fieldplan.errors import ParameterError, SceneError
from fieldplan.planning.reactive import ReactiveController, ReactiveStatus

DT = 0.002


def _ball(**declared):
    """A point robot (a 5 cm ball at q) at the origin heading for (0.9, 0), and a 10 cm ball 0.6 m
    ahead of it (clearance 0.45 m)."""
    scene = Scene()
    scene.add("ball", Sphere(0.1), position=(0.6, 0.0, 0.0), **declared)
    return scene, CollisionChecker(point_robot(2, limit=1.0), scene=scene)


def _two_steps(scene, velocity, tracked, **options):
    """The controller's second step, the ball having moved at `velocity` for one tick in between
    (told to the scene when `tracked`)."""
    c = ReactiveController(scene_checker(scene), [0.9, 0.0], **options)
    c.step([0.0, 0.0], DT)
    scene.move("ball", position=(0.6 + velocity * DT, 0.0, 0.0),
               velocity=(velocity, 0.0, 0.0) if tracked else None)
    return c.step([0.0, 0.0], DT)


def scene_checker(scene):
    return CollisionChecker(point_robot(2, limit=1.0), scene=scene)


@pytest.mark.parametrize("tracked", [True, False])
def test_a_ball_moving_away_lets_the_arm_go_and_one_coming_makes_it_turn(tracked):
    """With an acceleration bound the reachable set follows the ball's estimated motion: moving
    away at 0.5 m/s it leaves the arm free for the whole horizon, holding included; coming at 0.5
    m/s along the point's line it reaches the point's path within the horizon (hold, the dashes and
    the retreat all keep to that line), and the step keeps a turn out of the ball's line instead,
    certified for the whole horizon."""
    scene, _ = _ball(max_speed=1.0, max_acceleration=0.1)
    away = _two_steps(scene, 0.5, tracked)
    assert away.status is ReactiveStatus.MOVING and away.horizon == 1.0 and away.backup == "hold"
    scene, _ = _ball(max_speed=1.0, max_acceleration=0.1)
    coming = _two_steps(scene, -0.5, tracked)
    assert coming.status is ReactiveStatus.MOVING and coming.horizon == 1.0 and coming.backup == "turn"


def test_unknown_bounds_stay_conservative():
    """Without an acceleration bound only the speed ball is known: a ball moving away at 0.5 m/s,
    declared at 1 m/s, may still close 0.45 m in 0.45 s; the first step (no pose history yet) knows
    no velocity either."""
    scene, _ = _ball(max_speed=1.0)
    s = _two_steps(scene, 0.5, tracked=False)
    assert s.status is ReactiveStatus.EVADING and s.horizon < 0.45 + 0.5 * DT
    scene, checker = _ball(max_speed=1.0, max_acceleration=0.1)
    first = ReactiveController(checker, [0.9, 0.0]).step([0.0, 0.0], DT)
    assert first.status is ReactiveStatus.EVADING and first.horizon < 0.45


def test_separation_monitoring_reports_the_distance_and_slows_the_arm_near_a_moving_obstacle():
    """The separation is the distance to the nearest moving obstacle; the protective distance of a
    command covers the obstacle's reach over the reaction and stop time; passing a ball declared
    able to move at 1 m/s, the arm is slowed (speed_scale < 1) and keeps the separation above it."""
    scene = Scene()
    scene.add("ball", Sphere(0.1), position=(0.45, 0.22, 0.0), max_speed=1.0, max_acceleration=0.1)
    checker = CollisionChecker(point_robot(2, limit=1.0), scene=scene)
    c = ReactiveController(checker, [0.9, 0.0])
    q, steps = np.array([0.0, 0.0]), []
    for _ in range(2000):
        s = c.step(q, DT)
        assert s.separation == pytest.approx(np.hypot(0.45 - q[0], 0.22 - q[1]) - 0.15, abs=1e-9)
        assert s.protective_distance >= 1.0 * DT
        steps.append(s)
        q = s.q
    assert min(s.speed_scale for s in steps) < 1.0
    assert np.abs(steps[-1].q - [0.9, 0.0]).max() < 0.01  # on to the goal
    scene.move("ball", position=(5.0, 0.0, 0.0))
    far = ReactiveController(checker, [0.9, 0.0]).step([0.0, 0.0], DT)
    assert far.separation == np.inf and far.speed_scale == 1.0 and far.horizon == 1.0


def test_a_point_waits_for_a_ball_crossing_its_path_and_then_goes():
    """A ball crossing the point's path at 0.5 m/s (declared 1 m/s, 1 m/s^2): the point evades
    (no step keeps a backup certified for the horizon while the ball is near), is never touched
    (exact geometry: two 5 cm balls), and reaches its goal once the ball has passed."""
    scene = Scene()
    scene.add("ball", Sphere(0.05), position=(0.0, 1.2, 0.0), max_speed=1.0, max_acceleration=1.0)
    checker = CollisionChecker(point_robot(2, limit=1.0), scene=scene)
    c = ReactiveController(checker, [0.9, 0.0], max_velocity=0.5, max_acceleration=2.0)
    q, statuses = np.array([-0.9, 0.0]), []
    for k in range(3000):
        ball = (0.0, 1.2 - 0.5 * (k + 1) * DT)
        scene.move("ball", position=(*ball, 0.0))
        s = c.step(q, DT)
        for t in np.linspace(0.0, 1.0, 5):  # the tick's motion against the ball's, sampled
            assert np.hypot(ball[0] - (q[0] + t * (s.q[0] - q[0])), ball[1] + 0.5 * t * DT - s.q[1]) > 0.1
        statuses.append(s.status)
        q = s.q
    assert ReactiveStatus.EVADING in statuses and np.abs(q - [0.9, 0.0]).max() < 0.02


def _chased(rule):
    """A point (max 0.5 m/s) heading along +x, caught up from behind by a faster ball (0.8 m/s, 20
    degrees off the point's line, crossing it at x = 0 at 2.2 s; it passes 0.21 m clear of both
    start and goal): the least clearance [m] over the run, the tick's motion sampled against the
    ball's, the backups the arm was committed to and the horizons [s] of the ticks."""
    v = 0.8 * np.array([np.cos(np.radians(20.0)), np.sin(np.radians(20.0))])
    ball = lambda t: -2.2 * v + t * v  # noqa: E731
    scene = Scene()
    scene.add("ball", Sphere(0.05), position=(*ball(0.0), 0.0), max_speed=1.0, max_acceleration=1.0)
    c = ReactiveController(scene_checker(scene), [0.9, 0.0], max_velocity=0.5, max_acceleration=2.0, rule=rule)
    q, least, backups, horizons = np.array([-0.9, 0.0]), np.inf, set(), []
    for k in range(1500):
        scene.move("ball", position=(*ball(k * DT), 0.0))
        s = c.step(q, DT)
        for t in np.linspace(0.0, 1.0, 5):
            least = min(least, np.linalg.norm(ball((k + t) * DT) - (q + t * (s.q - q))) - 0.1)
        backups.add(s.backup)
        horizons.append(s.horizon)
        q = s.q
    return least, backups, np.array(horizons)


def test_a_point_chased_by_a_faster_ball_turns_aside():
    """Hold, the dashes and the retreat all keep the point in the ball's line; the turn steers it
    out of the line, and the backup rule is never touched."""
    least, backups, h = _chased("backup")
    assert least > 0.0 and "turn" in backups
    assert (h[1:] >= np.minimum(h[:-1] - DT, 0.5) - 1e-9).all()  # the guarantee, with the turn's tails


def test_the_plain_field_turns_aside_from_a_faster_ball_chasing_it():
    """The chase can be escaped: the plain field turns aside (the damper pushes it off the ball's
    line) and is never touched."""
    least, backups, _ = _chased("none")
    assert least > 0.0 and backups == {None}


@pytest.mark.parametrize("bad, error", [
    (dict(rule="maybe"), ParameterError), (dict(backup_horizon=0.0), ParameterError),
])
def test_bad_backup_options_are_named(bad, error):
    _, checker = _ball(max_speed=1.0)
    with pytest.raises(error):
        ReactiveController(checker, [0.9, 0.0], **bad)


def test_bad_obstacle_bounds_and_velocities_are_named():
    with pytest.raises(SceneError, match="max_acceleration"):
        Scene().add("ball", Sphere(0.1), max_speed=1.0, max_acceleration=-1.0)
    scene = Scene()
    scene.add("ball", Sphere(0.1), max_speed=1.0, max_acceleration=2.0)
    for bad in ((1.0, 0.0), (np.nan, 0.0, 0.0), "fast"):
        with pytest.raises(SceneError, match="velocity"):
            scene.move("ball", position=(1.0, 0.0, 0.0), velocity=bad)
    moved = scene.move("ball", position=(1.0, 0.0, 0.0), velocity=(0.5, 0.0, 0.0))
    assert moved.max_acceleration == 2.0 and np.array_equal(moved.velocity, [0.5, 0.0, 0.0])
    assert scene.move("ball", position=(1.1, 0.0, 0.0)).velocity is None


#: The crossings the suite runs: seed 1's first twelve (the old rule is hit in two of them).
CROSSING_SEED, CROSSINGS = 1, 12


@pytest.fixture(scope="module")
def crossings():
    need("pinocchio")
    from fieldplan.app.crossings import random_crossings

    return random_crossings(CROSSING_SEED, CROSSINGS)


def test_random_crossings_are_fair_and_drawn_by_the_rule(crossings):
    from fieldplan.app.crossings import DECLARED_ACCELERATION, DECLARED_SPEED, _peer, held_clearance
    from fieldplan.app.scenarios import GOAL, START

    for c in crossings:
        (ball,) = c.scenario.obstacles
        assert 0.05 <= ball.shape.radius <= 0.08 and 0.2 <= np.linalg.norm(ball.velocity) <= 1.0
        assert (ball.max_speed, ball.max_acceleration) == (DECLARED_SPEED, DECLARED_ACCELERATION)
        assert c.scenario.dt == 0.002 and ball.t_stop == np.inf
        peer = _peer(c.scenario)
        assert held_clearance(peer, START, c.scenario) > 0 and held_clearance(peer, GOAL, c.scenario) > 0


def test_random_crossings_never_touch_the_arm_under_the_backup_rule_and_do_without_it(crossings):
    """coal, every tick and sub-tick against the ball's true trajectory: the backup rule is never
    touched and reaches the goal; with the escape check off (the rule before it, which rests when
    blocked) some crossing ends in contact."""
    from fieldplan.app.crossings import judge
    from fieldplan.app.scenarios import run_scenario

    runs = [run_scenario(c.scenario, escape=False) for c in crossings]
    backup = [judge(run) for run in runs]
    assert not any(j.contact for j in backup), [j.min_separation for j in backup]
    for run in runs:  # the committed backup's tail keeps its certificate (docs/reactive.md)
        h, dt = run.horizons, run.scenario.dt
        assert (h[1:] >= np.minimum(h[:-1] - dt, 0.5) - 1e-9).all()  # 0.5: half the horizon
    assert sum(j.reached for j in backup) >= CROSSINGS - 1
    assert all(j.min_separation > 0 for j in backup)
    stop = [judge(run_scenario(c.scenario, escape=False, rule="stop")) for c in crossings]
    assert any(j.contact for j in stop)
