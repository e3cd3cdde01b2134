"""PotentialField: seed formulas, exact gradient, vectorisation and numerical guards."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from fieldplan.errors import ConfigurationError, ParameterError, ShapeError
from fieldplan.planning.fields import (
    MIN_INFLUENCE_DISTANCE,
    RHO_MIN_FRACTION,
    PotentialField,
    escape_direction,
)


def assert_finite_close(actual, expected, rtol=1e-12, atol=0.0):
    actual = np.asarray(actual, dtype=float)
    assert np.all(np.isfinite(actual)), actual
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=atol)


# --------------------------------------------------------------- exact values


def test_defaults_match_seed():
    f = PotentialField()
    assert (f.attractive_gain, f.repulsive_gain, f.influence_distance) == (1.0, 100.0, 0.5)


def test_attractive_potential_hand_value_is_float():
    f = PotentialField(attractive_gain=3.0)
    u = f.compute_attractive_potential([1.0, 2.0, 2.0], [0.0, 0.0, 0.0])
    assert type(u) is float
    assert u == pytest.approx(0.5 * 3.0 * 9.0)


def test_repulsive_potential_hand_value():
    # rho = 0.25, rho0 = 0.5: 10 * 2 * 100 * (4 - 2)^2 = 8000
    u = PotentialField().compute_repulsive_potential((0.0, 0.0), [(0.25, 0.0)])
    assert type(u) is float
    assert u == pytest.approx(8000.0, rel=1e-14)


def test_repulsive_potential_sums_obstacles_and_ignores_far_ones():
    f = PotentialField()
    obstacles = np.array([[0.25, 0.0], [0.0, -0.4], [3.0, 3.0]])
    expected = 20 * 100 * ((4 - 2) ** 2 + (2.5 - 2) ** 2)
    assert f.compute_repulsive_potential([0, 0], obstacles) == pytest.approx(expected)


def test_repulsive_cutoff_is_inclusive_and_zero_beyond():
    f = PotentialField(influence_distance=0.5)
    assert f.compute_repulsive_potential([0.0], [[0.5]]) == 0.0  # (1/rho0 - 1/rho0)^2 = 0
    assert f.compute_repulsive_potential([0.0], [[0.5000001]]) == 0.0
    g = f.compute_repulsive_gradient([0.0], [[0.5]])
    np.testing.assert_array_equal(g, [0.0])  # included, but the factor vanishes


def test_gradient_hand_value():
    # q - o = (-0.25, 0), rho = 0.25: -40 * 100 * (4 - 2) * (-0.25) / 0.25^3 = 128000
    g = PotentialField().compute_gradient([0.0, 0.0], [1.0, 1.0], [[0.25, 0.0]])
    assert_finite_close(g, [128000.0 - 1.0, -1.0])


def test_gradient_is_not_the_reference_page_formula():
    # The page's "+5 eta" expression would give 5*100*2*(-16) = -16000 in x.
    g = PotentialField().compute_repulsive_gradient([0.0, 0.0], [[0.25, 0.0]])
    assert g[0] == pytest.approx(128000.0)
    assert g[0] != pytest.approx(-16000.0)


def test_steepest_descent_moves_away_from_obstacle():
    f = PotentialField(attractive_gain=0.0)
    q = np.array([0.1, 0.0])
    g = f.compute_gradient(q, q, [[0.3, 0.0]])
    assert g[0] > 0.0  # -g points away from the obstacle at larger x


def test_no_obstacles_gives_zero_repulsion():
    f = PotentialField()
    for empty in (None, [], (), np.empty((0, 3)), np.empty(0)):
        assert f.compute_repulsive_potential([1.0, 2.0, 3.0], empty) == 0.0
        np.testing.assert_array_equal(f.compute_repulsive_gradient([1.0, 2.0, 3.0], empty), 0.0)
    g = f.compute_gradient([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], None)
    np.testing.assert_array_equal(g, [1.0, 2.0, 3.0])


def test_total_potential_is_the_sum():
    f = PotentialField(2.0, 5.0, 1.0)
    q, goal, obs = [0.2, 0.1], [1.0, -1.0], [[0.5, 0.3]]
    total = f.compute_potential(q, goal, obs)
    parts = f.compute_attractive_potential(q, goal) + f.compute_repulsive_potential(q, obs)
    assert total == pytest.approx(parts)


def test_one_dimensional_flat_obstacle_list():
    f = PotentialField()
    u = f.compute_repulsive_potential([0.0], [0.25, -0.25, 2.0])
    assert u == pytest.approx(2 * 8000.0)


# ---------------------------------------------------------- gradient by FD


def _fd_gradient(f, q, goal, obs, h):
    n = q.size
    g = np.empty(n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        up = f.compute_potential(q + e, goal, obs)
        dn = f.compute_potential(q - e, goal, obs)
        g[i] = (up - dn) / (2 * h)
    return g


finite = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)


@st.composite
def field_problems(draw):
    n = draw(st.integers(1, 8))
    xi = draw(st.floats(-10.0, 10.0))
    eta = draw(st.floats(-1000.0, 1000.0))
    rho0 = draw(st.floats(0.1, 2.0))
    q = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    goal = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    m = draw(st.integers(0, 6))
    obs = np.array(
        draw(st.lists(st.lists(finite, min_size=n, max_size=n), min_size=m, max_size=m))
    ).reshape(m, n)
    if m:
        # Offsets around q so that several obstacles fall inside the influence ball.
        obs = q + 0.5 * rho0 * obs
    return n, xi, eta, rho0, q, goal, obs


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(field_problems())
def test_gradient_matches_finite_differences(problem):
    _, xi, eta, rho0, q, goal, obs = problem
    if len(obs):
        rho = np.linalg.norm(q - obs, axis=1)
        assume(np.all(rho > 0.05 * rho0))  # away from the singular centre
        assume(np.all(np.abs(rho - rho0) > 1e-3 * rho0))  # away from the C1 kink at rho0
    f = PotentialField(xi, eta, rho0)
    g = f.compute_gradient(q, goal, obs)
    h = 1e-6 * rho0
    g_fd = _fd_gradient(f, q, goal, obs, h)
    scale = max(1.0, float(np.max(np.abs(g))))
    np.testing.assert_allclose(g, g_fd, rtol=0, atol=1e-5 * scale)


# ------------------------------------------------------------- vectorisation


@settings(max_examples=100, deadline=None)
@given(
    n=st.integers(1, 6),
    batch=st.integers(1, 7),
    m=st.integers(0, 5),
    seed=st.integers(0, 2**31 - 1),
)
def test_batched_equals_looped(n, batch, m, seed):
    rng = np.random.default_rng(seed)
    f = PotentialField(1.5, 80.0, 0.7)
    Q = rng.uniform(-1, 1, (batch, n))
    goal = rng.uniform(-1, 1, n)
    obs = rng.uniform(-1, 1, (m, n))
    if m and batch > 1:
        obs[0] = Q[1]  # one obstacle exactly at a configuration: floor path in the batch
    U_att = f.compute_attractive_potential(Q, goal)
    U_rep = f.compute_repulsive_potential(Q, obs)
    G = f.compute_gradient(Q, goal, obs)
    assert U_att.shape == (batch,) and U_rep.shape == (batch,) and G.shape == (batch, n)
    for k in range(batch):
        assert U_att[k] == pytest.approx(f.compute_attractive_potential(Q[k], goal), rel=1e-13)
        assert U_rep[k] == pytest.approx(f.compute_repulsive_potential(Q[k], obs), rel=1e-13)
        np.testing.assert_allclose(G[k], f.compute_gradient(Q[k], goal, obs), rtol=1e-13)


def test_leading_batch_axes_and_per_row_goal():
    rng = np.random.default_rng(0)
    f = PotentialField()
    Q = rng.uniform(-1, 1, (2, 3, 4))
    goals = rng.uniform(-1, 1, (2, 3, 4))
    obs = rng.uniform(-1, 1, (5, 4))
    G = f.compute_gradient(Q, goals, obs)
    U = f.compute_potential(Q, goals, obs)
    assert G.shape == (2, 3, 4) and U.shape == (2, 3)
    np.testing.assert_allclose(G[1, 2], f.compute_gradient(Q[1, 2], goals[1, 2], obs), rtol=1e-13)


def test_accepts_lists_tuples_and_arrays_alike():
    f = PotentialField()
    a = f.compute_gradient((0.1, 0.2), [0.0, 0.0], ((0.3, 0.2), (0.0, 0.5)))
    b = f.compute_gradient(np.array([0.1, 0.2]), np.zeros(2), np.array([[0.3, 0.2], [0.0, 0.5]]))
    np.testing.assert_array_equal(a, b)


# ------------------------------------------------------------- edge cases


def test_obstacle_exactly_at_q_is_finite_and_pushes_along_escape_direction():
    f = PotentialField(attractive_gain=0.0)
    for n in (1, 2, 5):
        q = np.linspace(-1, 1, n)
        u = f.compute_repulsive_potential(q, [q])
        g = f.compute_gradient(q, q, [q])
        assert math.isfinite(u) and u > 0
        assert np.all(np.isfinite(g))
        # descent direction -g is the fixed escape direction
        np.testing.assert_allclose(-g / np.linalg.norm(g), escape_direction(n), atol=1e-12)


def test_floor_distance_caps_magnitude_and_keeps_direction():
    f = PotentialField()
    rho_min = RHO_MIN_FRACTION * f.influence_distance
    assert f.rho_min == rho_min
    q = np.zeros(3)
    at_floor = f.compute_repulsive_gradient(q, [[rho_min, 0, 0]])
    for eps in (1e-12, 1e-30, 1e-300):
        o = np.array([[0.0, -eps, 0.0]])
        u = f.compute_repulsive_potential(q, o)
        g = f.compute_repulsive_gradient(q, o)
        assert np.isfinite(u) and np.all(np.isfinite(g))
        assert u == pytest.approx(20 * 100 * (1 / rho_min - 2) ** 2)
        # same magnitude as at the floor, true direction (obstacle below in y: push to +y)
        np.testing.assert_allclose(np.linalg.norm(g), np.linalg.norm(at_floor), rtol=1e-12)
        assert -g[1] > 0 and abs(g[0]) == 0 and abs(g[2]) == 0


def test_zero_influence_distance_disables_repulsion():
    f = PotentialField(influence_distance=0.0)
    q = [0.3, -0.2]
    assert f.compute_repulsive_potential(q, [q, [0.3, -0.1]]) == 0.0
    np.testing.assert_array_equal(f.compute_gradient(q, q, [q]), [0.0, 0.0])


def test_negative_gains_flip_signs():
    pos = PotentialField(2.0, 50.0, 0.5)
    neg = PotentialField(-2.0, -50.0, 0.5)
    q, goal, obs = [0.1, 0.0], [1.0, 1.0], [[0.3, 0.1]]
    assert neg.compute_potential(q, goal, obs) == pytest.approx(
        -pos.compute_potential(q, goal, obs)
    )
    np.testing.assert_allclose(
        neg.compute_gradient(q, goal, obs), -pos.compute_gradient(q, goal, obs)
    )


def test_invalid_parameters_raise():
    with pytest.raises(ParameterError, match="influence_distance"):
        PotentialField(influence_distance=-0.1)
    with pytest.raises(ParameterError, match="influence_distance"):
        PotentialField(influence_distance=MIN_INFLUENCE_DISTANCE / 10)
    with pytest.raises(ParameterError, match="repulsive_gain"):
        PotentialField(repulsive_gain=float("nan"))
    with pytest.raises(ParameterError, match="attractive_gain"):
        PotentialField(attractive_gain=float("inf"))
    with pytest.raises(ParameterError, match="attractive_gain"):
        PotentialField(attractive_gain="strong")


def test_mismatched_goal_raises_shape_error_naming_both_shapes():
    f = PotentialField()
    with pytest.raises(ShapeError, match=r"\(3,\).*\(2,\)"):
        f.compute_gradient([0.0, 0.0], [0.0, 0.0, 0.0], None)
    with pytest.raises(ShapeError):
        f.compute_attractive_potential([[0.0, 0.0]], np.zeros((3, 2)))


def test_mismatched_obstacles_raise_shape_error_naming_both_shapes():
    f = PotentialField()
    with pytest.raises(ShapeError, match=r"\(1, 3\).*\(2,\)"):
        f.compute_repulsive_potential([0.0, 0.0], [[1.0, 2.0, 3.0]])
    with pytest.raises(ShapeError, match=r"\(2,\).*\(2,\)"):
        f.compute_repulsive_potential([0.0, 0.0], [1.0, 2.0])  # flat list only for n == 1
    with pytest.raises(ShapeError):
        f.compute_repulsive_potential([0.0, 0.0], [[1.0, 2.0], [1.0]])  # ragged


def test_bad_configuration_shapes_raise():
    f = PotentialField()
    with pytest.raises(ShapeError, match="scalar"):
        f.compute_attractive_potential(1.0, 1.0)
    with pytest.raises(ShapeError, match="non-empty"):
        f.compute_attractive_potential([], [])


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_inputs_raise_configuration_error(bad):
    f = PotentialField()
    with pytest.raises(ConfigurationError, match="q "):
        f.compute_gradient([0.0, bad], [0.0, 0.0], None)
    with pytest.raises(ConfigurationError, match="q_goal"):
        f.compute_gradient([0.0, 0.0], [bad, 0.0], None)
    with pytest.raises(ConfigurationError, match="obstacles"):
        f.compute_repulsive_potential([0.0, 0.0], [[bad, 0.0]])
