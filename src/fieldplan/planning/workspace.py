"""A joint-space potential whose repulsion comes from real workspace distances.

:class:`WorkspaceField` sums three terms over a configuration ``q`` (n_dof,)
[rad | m]:

* **attraction** to ``q_goal``: ``0.5 * xi * ||q - q_goal||^2`` (the
  attractive part of :class:`fieldplan.planning.fields.PotentialField`);
* **workspace repulsion** (Khatib 1986) over every checked pair of the
  collision checker (link-obstacle and active self pairs) whose clearance
  ``d = signed distance - padding`` [m] is below the pair's influence
  clearance ``rho_p`` [m]::

      U_p = 0.5 * eta * (1/d - 1/rho_p)^2            (eps_p < d < rho_p)
      U_p = f(eps_p) + f'(eps_p) (d - eps_p)         (d <= eps_p, linear extension)

  so the potential and its gradient stay finite in contact and in
  penetration (where the linear extension keeps pushing out);
* **joint-limit repulsion**: the same bump over the distance ``s`` [rad | m]
  to each finite joint limit within ``limit_margin``, with gain
  ``limit_gain``.

Gradient of a pair term: with witness points ``p_a`` on body ``a`` and
``p_b`` on body ``b`` (world frame), the distance changes with ``q`` as
``dd/dq = u . (J_b(p_b) - J_a(p_a))``, ``u`` the unit vector along which
moving ``b`` away from ``a`` increases ``d``: ``(p_b - p_a)/|p_b - p_a|`` when
the bodies are apart, the opposite when they overlap (negative signed
distance). ``J`` is the point Jacobian of the witness point held fixed in its
link frame; obstacles are static (``J = 0``). The evaluation runs in the
native core (``cpp/planning/field.cpp``), which the planner also uses.

Goal relief: a goal near an obstacle (or a joint limit) would otherwise sit
on a repulsive slope, shifting the minimum of the field away from it. Every
pair's influence clearance is therefore ``rho_p = min(rho0, d_p(q_goal))``
(likewise every joint-limit margin), so the goal itself feels no repulsion:
``U(q_goal) = 0`` is the global minimum and the gradient vanishes there,
while every configuration closer than the goal to an obstacle is still
repelled. A pair whose goal clearance is below ``distance_floor`` has its
repulsion switched off (the goal touches it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _core
from .._arrays import readonly_copy
from .._checks import finite_real
from .._native_defaults import native_defaults
from ..errors import ConfigurationError, ParameterError, ShapeError
from .motion import native_scope

__all__ = ["FieldEvaluation", "WorkspaceField"]


@dataclass(frozen=True, slots=True)
class FieldEvaluation:
    """Field values at N configurations: ``value`` (N,) potential; ``gradient`` (N, n_dof); read-only."""

    value: np.ndarray
    gradient: np.ndarray


#: The core's default gains (cpp/planning/field.hpp): the defaults of :class:`WorkspaceField`.
_NATIVE_DEFAULTS = native_defaults(_core.FieldGains)


class WorkspaceField:
    """Attraction to ``q_goal`` plus repulsion from workspace distances and joint limits.

    Parameters
    ----------
    checker:
        a :class:`~fieldplan.collision.CollisionChecker` (its pairs, scene and
        padding are used; distances are clearances ``d - padding``).
    q_goal:
        (n_dof,) goal [rad | m].
    attractive_gain:
        ``xi`` [1/rad^2] >= 0 (default 1.0).
    repulsive_gain:
        ``eta`` [m^2] >= 0 (default 1.0): a pair at clearance ``d`` adds
        ``0.5 eta (1/d - 1/rho)^2``.
    influence_clearance:
        ``rho0`` [m] > 0 (default 0.1): pairs farther apart do not repel.
        (``PotentialField``'s ``influence_distance`` is a joint-space distance.)
    limit_gain:
        ``kappa`` [rad^2] >= 0 (default 0.01) of the joint-limit bumps.
    limit_margin:
        [rad | m] > 0 (default 0.1): distance to a limit below which it repels.
    distance_floor:
        ``eps`` [m] > 0 (default ``0.05 * influence_clearance``): below this
        clearance the repulsion continues linearly (finite push in contact).
    goal_relief:
        True (default): per-pair influence clearances capped at the goal's own
        clearance (module docstring); False: plain ``rho0`` everywhere.
    scope:
        "all" (default), "self" or "world": which pairs repel.
    """

    def __init__(
        self,
        checker,
        q_goal,
        *,
        attractive_gain: float = _NATIVE_DEFAULTS.attractive,
        repulsive_gain: float = _NATIVE_DEFAULTS.repulsive,
        influence_clearance: float = _NATIVE_DEFAULTS.influence,
        limit_gain: float = _NATIVE_DEFAULTS.limit,
        limit_margin: float = _NATIVE_DEFAULTS.limit_margin,
        distance_floor: float | None = None,
        goal_relief: bool = _NATIVE_DEFAULTS.goal_relief,
        scope: str = "all",
    ):
        self.checker = checker
        self.kinematics = checker.kinematics
        self.n_dof = checker.robot.n_dof
        self.attractive_gain = finite_real(attractive_gain, "attractive_gain", nonneg=True)
        self.repulsive_gain = finite_real(repulsive_gain, "repulsive_gain", nonneg=True)
        self.influence_clearance = finite_real(influence_clearance, "influence_clearance [m]", positive=True)
        self.limit_gain = finite_real(limit_gain, "limit_gain", nonneg=True)
        self.limit_margin = finite_real(limit_margin, "limit_margin [rad]", positive=True)
        if distance_floor is None:
            distance_floor = 0.05 * self.influence_clearance
        self.distance_floor = finite_real(distance_floor, "distance_floor [m]", positive=True)
        if self.distance_floor >= self.influence_clearance:
            raise ParameterError(
                f"distance_floor ({self.distance_floor} m) must be below influence_clearance "
                f"({self.influence_clearance} m)"
            )
        self._scope = native_scope(scope)
        self.scope = scope
        self.goal_relief = bool(goal_relief)
        self.q_goal = self._config(q_goal, "q_goal")
        if self.q_goal.ndim != 1:
            raise ShapeError(f"q_goal must have shape ({self.n_dof},), got {self.q_goal.shape}")
        self.q_goal.setflags(write=False)
        self._build()

    def __repr__(self) -> str:
        return (
            f"WorkspaceField(n_dof={self.n_dof}, attractive_gain={self.attractive_gain}, "
            f"repulsive_gain={self.repulsive_gain}, influence_clearance={self.influence_clearance}, "
            f"limit_gain={self.limit_gain}, limit_margin={self.limit_margin}, "
            f"pairs={len(self.pairs)})"
        )

    def _config(self, q, name: str) -> np.ndarray:
        try:
            a = self.kinematics.as_configuration(q)
        except ConfigurationError as exc:
            raise type(exc)(f"{name}: {exc}") from exc
        return np.array(a, dtype=float)

    def _build(self) -> None:
        """The native field for the checker's current scene and pairs."""
        checker = self.checker
        world = checker.native_world()
        self.pairs = checker.pairs(self.scope)
        self._scene_version = checker.scene_version
        gains = _core.FieldGains()
        gains.attractive, gains.repulsive = self.attractive_gain, self.repulsive_gain
        gains.influence, gains.floor = self.influence_clearance, self.distance_floor
        gains.limit, gains.limit_margin, gains.goal_relief = self.limit_gain, self.limit_margin, self.goal_relief
        lo = np.asarray(checker.robot.lower_limits, dtype=float)
        hi = np.asarray(checker.robot.upper_limits, dtype=float)
        # the body centroids: the side a touching pair's repulsion pushes away from
        self._native = _core.Field(world, self._scope, checker.padding, np.ascontiguousarray(self.q_goal),
                                   gains, lo, hi, checker.body_centroids, np.zeros(0, np.int32))
        self.pair_influence = readonly_copy(self._native.influence)
        self.limit_margins = readonly_copy(np.stack([self._native.margin_lo, self._native.margin_hi]))

    def _refresh(self) -> None:
        if self.checker.scene_version != self._scene_version or self.checker.pairs(self.scope) != self.pairs:
            self._build()

    def _rows(self, q) -> tuple[np.ndarray, np.ndarray]:
        qa = self._config(q, "q")
        return np.ascontiguousarray(qa.reshape(-1, self.n_dof)), qa

    def evaluate(self, q) -> FieldEvaluation:
        """Value and gradient at ``q`` (n_dof,) or (N, n_dof), batched."""
        Q, _ = self._rows(q)
        self._refresh()
        value, grad = self._native.evaluate(Q)
        return FieldEvaluation(readonly_copy(value), readonly_copy(grad))

    def value(self, q):
        """Total potential: a float for ``q`` (n_dof,), else (N,)."""
        Q, qa = self._rows(q)
        v = self.evaluate(Q).value
        return float(v[0]) if qa.ndim == 1 else v.reshape(qa.shape[:-1])

    def gradient(self, q) -> np.ndarray:
        """Gradient of :meth:`value`, same shape as ``q``."""
        Q, qa = self._rows(q)
        return self.evaluate(Q).gradient.reshape(qa.shape)

    def repulsion_gradient(self, q) -> np.ndarray:
        """Gradient of the obstacle and self repulsion alone (no attraction, no limits)."""
        Q, qa = self._rows(q)
        self._refresh()
        return self._native.evaluate(Q, True)[1].reshape(qa.shape)
