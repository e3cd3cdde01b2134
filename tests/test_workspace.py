"""WorkspaceField: values, gradients (finite differences), goal relief, validation."""

from __future__ import annotations

import numpy as np
import pytest
from planning_worlds import WALL, world

from fieldplan.errors import ConfigurationError, ParameterError, ShapeError
from fieldplan.planning.workspace import WorkspaceField


@pytest.fixture(scope="module")
def wall2():
    return world(WALL, dof=2)


def fd_gradient(f, q, h=1e-6):
    g = np.zeros_like(q)
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        g[i] = (f.value(q + e) - f.value(q - e)) / (2 * h)
    return g


def test_attraction_only_far_from_obstacles(wall2):
    f = WorkspaceField(wall2, [0.5, 0.0], attractive_gain=2.0, limit_gain=0.0)
    q = np.array([-0.6, 0.2])  # 0.45 m from the wall: outside the 0.1 m influence
    assert f.value(q) == pytest.approx(0.5 * 2.0 * (1.1**2 + 0.2**2))
    np.testing.assert_allclose(f.gradient(q), 2.0 * (q - [0.5, 0.0]))


def test_repulsion_matches_closed_form(wall2):
    # sphere r = 0.05 at x = -0.15: clearance to the wall face x = -0.05 is 0.05 m
    eta, rho0 = 0.01, 0.1
    f = WorkspaceField(wall2, [-0.8, 0.0], repulsive_gain=eta, influence_clearance=rho0,
                       attractive_gain=0.0, limit_gain=0.0)
    q = np.array([-0.15, 0.1])
    d = 0.05
    assert f.value(q) == pytest.approx(0.5 * eta * (1 / d - 1 / rho0) ** 2)
    # dd/dx = -1 (moving +x approaches the wall), dU/dd = -eta (1/d - 1/rho0) / d^2
    dU_dd = -eta * (1 / d - 1 / rho0) / d**2
    np.testing.assert_allclose(f.gradient(q), [-dU_dd, 0.0], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    "q",
    [
        [-0.17, 0.1],  # in front of the wall
        [-0.12, 0.45],  # near the wall's corner region, face still closest
        [0.16, -0.3],  # other side
        [-0.08, 0.2],  # penetrating (linear extension)
        [-0.3, -0.93],  # near a joint limit
    ],
)
def test_gradient_matches_finite_differences_2d(wall2, q):
    f = WorkspaceField(wall2, [0.5, 0.0], repulsive_gain=0.01, influence_clearance=0.2,
                       limit_gain=0.01, limit_margin=0.1)
    q = np.array(q)
    np.testing.assert_allclose(f.gradient(q), fd_gradient(f, q), rtol=1e-5, atol=1e-5)


def test_gradient_matches_finite_differences_3d_two_obstacles():
    chk = world([("a", (0.2, 0.2, 0.2), (0.3, 0.0, 0.0)), ("b", (0.1, 0.4, 0.1), (-0.3, 0.2, 0.1))], dof=3)
    f = WorkspaceField(chk, [0.0, -0.6, 0.0], repulsive_gain=0.02, influence_clearance=0.25)
    rng = np.random.default_rng(3)
    tested = 0
    while tested < 6:
        q = rng.uniform(-0.6, 0.6, 3)
        pd = chk.pair_distances(q)
        d = np.sort(pd.distances)
        if d[0] < 0.02 or d[0] > 0.2 or d[1] - d[0] < 0.02:
            continue  # stay away from kinks (contact, two pairs equally close)
        np.testing.assert_allclose(f.gradient(q), fd_gradient(f, q), rtol=1e-5, atol=1e-6)
        tested += 1


def test_batched_equals_looped(wall2):
    f = WorkspaceField(wall2, [0.5, 0.0], repulsive_gain=0.01, influence_clearance=0.2)
    Q = np.random.default_rng(0).uniform(-0.9, 0.9, (7, 2))
    ev = f.evaluate(Q)
    for k, q in enumerate(Q):
        assert ev.value[k] == pytest.approx(f.value(q))
        np.testing.assert_allclose(ev.gradient[k], f.gradient(q))
    assert f.value(Q).shape == (7,)
    assert f.gradient(Q).shape == (7, 2)


def test_finite_in_contact_and_deep_penetration(wall2):
    f = WorkspaceField(wall2, [0.5, 0.0])
    for q in ([-0.1, 0.0], [0.0, 0.0], [-0.04, 0.3]):
        assert np.isfinite(f.value(q))
        g = f.gradient(q)
        assert np.isfinite(g).all()
    # inside the wall on its left half the push points out to -x
    assert f.repulsion_gradient([-0.06, 0.0])[0] > 0  # descent moves -x


def test_goal_next_to_obstacle_is_the_minimum(wall2):
    goal = np.array([0.11, 0.0])  # 1 cm clearance from the wall face at x = 0.05
    f = WorkspaceField(wall2, goal, repulsive_gain=0.01, influence_clearance=0.1)
    assert f.value(goal) == pytest.approx(0.0)
    np.testing.assert_allclose(f.gradient(goal), 0.0, atol=1e-12)
    # a configuration farther away but still in the influence region is not repelled past it
    q = goal + [0.03, 0.0]
    assert f.gradient(q)[0] > 0  # descent moves towards the goal (and the wall)
    # closer than the goal: repelled
    assert f.repulsion_gradient(goal - [0.005, 0.0])[0] < 0
    # without relief the goal sits on a slope
    plain = WorkspaceField(wall2, goal, repulsive_gain=0.01, influence_clearance=0.1, goal_relief=False)
    assert plain.gradient(goal)[0] < -1.0


def test_goal_at_joint_limit_is_not_repelled(wall2):
    goal = np.array([0.5, 1.0])
    f = WorkspaceField(wall2, goal, limit_gain=1.0, limit_margin=0.1)
    np.testing.assert_allclose(f.gradient(goal), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "kw",
    [
        {"influence_clearance": 0.0},
        {"influence_clearance": -1.0},
        {"limit_margin": 0.0},
        {"repulsive_gain": -1.0},
        {"attractive_gain": float("nan")},
        {"distance_floor": 0.5},
        {"scope": "everything"},
    ],
)
def test_invalid_parameters_raise_parameter_error(wall2, kw):
    with pytest.raises(ParameterError):
        WorkspaceField(wall2, [0.5, 0.0], **kw)


def test_bad_configurations_raise(wall2):
    with pytest.raises(ConfigurationError):
        WorkspaceField(wall2, [0.5, 0.0, 1.0])
    f = WorkspaceField(wall2, [0.5, 0.0])
    with pytest.raises(ConfigurationError):
        f.value([np.nan, 0.0])
    with pytest.raises(ShapeError):
        WorkspaceField(wall2, [[0.5, 0.0], [0.1, 0.1]])
