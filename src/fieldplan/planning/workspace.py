"""A joint-space potential whose repulsion comes from real workspace distances.

:class:`WorkspaceField` sums three terms over a configuration ``q`` (n_dof,)
[rad | m]:

* **attraction** to ``q_goal``: ``0.5 * xi * ||q - q_goal||^2`` (the
  attractive part of :class:`fieldplan.planning.fields.PotentialField`);
* **workspace repulsion** (Khatib 1986) over every checked pair of the
  collision checker (link-obstacle and active self pairs) whose clearance
  ``d = signed distance - padding`` [m] is below the pair's influence
  distance ``rho_p``::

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
separated, the opposite when penetrating. ``J`` is the point Jacobian of the
witness point held fixed in its link frame; obstacles are static (``J = 0``).

Goal relief: a goal near an obstacle (or a joint limit) would otherwise sit
on a repulsive slope, shifting the minimum of the field away from it. Every
pair's influence distance is therefore ``rho_p = min(rho0, d_p(q_goal))``
(likewise every joint-limit margin), so the goal itself feels no repulsion:
``U(q_goal) = 0`` is the global minimum and the gradient vanishes there,
while every configuration closer than the goal to an obstacle is still
repelled. A pair whose goal clearance is below ``distance_floor`` has its
repulsion switched off (the goal touches it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigurationError, ParameterError, ShapeError
from .fields import PotentialField

__all__ = ["FieldEvaluation", "WorkspaceField"]

#: Witness points closer than this [m] count as touching (direction from link a's centre).
TOUCH_TOL = 1e-9


@dataclass(frozen=True)
class FieldEvaluation:
    """Field values at N configurations.

    ``value`` (N,) potential; ``gradient`` (N, n_dof).
    """

    value: np.ndarray
    gradient: np.ndarray


def _real(value, name: str, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {v}")
    if positive and v <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {v}")
    if nonneg and v < 0.0:
        raise ParameterError(f"{name} must be >= 0, got {v}")
    return v


def _bump(d: np.ndarray, rho: np.ndarray, eps: np.ndarray, gain: float):
    """Potential and derivative dU/dd of ``0.5 gain (1/d - 1/rho)^2`` for ``d < rho``.

    Below ``eps`` the bump continues linearly (C^1). Entries with ``rho <= 0``
    or ``d >= rho`` give 0. All arrays broadcast; returns ``(U, dU_dd)``.
    """
    on = (d < rho) & (rho > 0.0)
    safe_rho = np.where(rho > 0.0, rho, 1.0)
    d = np.minimum(d, safe_rho)  # far pairs (inf) stay finite
    de = np.maximum(d, eps)
    g = 1.0 / de - 1.0 / safe_rho
    U_e = 0.5 * gain * g * g
    dU_e = -gain * g / (de * de)
    lin = d < eps
    U = np.where(lin, U_e + dU_e * (d - eps), U_e)
    U = np.where(on, U, 0.0)
    dU = np.where(on, dU_e, 0.0)
    return U, dU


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
    influence_distance:
        ``rho0`` [m] > 0 (default 0.1): pairs farther apart do not repel.
    limit_gain:
        ``kappa`` [rad^2] >= 0 (default 0.01) of the joint-limit bumps.
    limit_margin:
        [rad | m] > 0 (default 0.1): distance to a limit below which it repels.
    distance_floor:
        ``eps`` [m] > 0 (default ``0.05 * influence_distance``): below this
        clearance the repulsion continues linearly (finite push in contact).
    goal_relief:
        True (default): per-pair influence distances capped at the goal's own
        clearance (module docstring); False: plain ``rho0`` everywhere.
    scope:
        "all" (default), "self" or "world": which pairs repel.
    """

    def __init__(
        self,
        checker,
        q_goal,
        *,
        attractive_gain: float = 1.0,
        repulsive_gain: float = 1.0,
        influence_distance: float = 0.1,
        limit_gain: float = 0.01,
        limit_margin: float = 0.1,
        distance_floor: float | None = None,
        goal_relief: bool = True,
        scope: str = "all",
    ):
        self.checker = checker
        self.kinematics = checker.kinematics
        self.n_dof = checker.robot.n_dof
        self.attractive_gain = _real(attractive_gain, "attractive_gain", nonneg=True)
        self.repulsive_gain = _real(repulsive_gain, "repulsive_gain", nonneg=True)
        self.influence_distance = _real(influence_distance, "influence_distance [m]", positive=True)
        self.limit_gain = _real(limit_gain, "limit_gain", nonneg=True)
        self.limit_margin = _real(limit_margin, "limit_margin [rad]", positive=True)
        if distance_floor is None:
            distance_floor = 0.05 * self.influence_distance
        self.distance_floor = _real(distance_floor, "distance_floor [m]", positive=True)
        if self.distance_floor >= self.influence_distance:
            raise ParameterError(
                f"distance_floor ({self.distance_floor} m) must be below influence_distance "
                f"({self.influence_distance} m)"
            )
        if scope not in ("all", "self", "world"):
            raise ParameterError(f"scope must be 'all', 'self' or 'world', got {scope!r}")
        self.scope = scope
        self.goal_relief = bool(goal_relief)
        self._attraction = PotentialField(self.attractive_gain, 0.0, 0.0)
        self.q_goal = self._config(q_goal, "q_goal")
        if self.q_goal.ndim != 1:
            raise ShapeError(f"q_goal must have shape ({self.n_dof},), got {self.q_goal.shape}")
        self.q_goal.setflags(write=False)
        self._setup_pairs()
        self._setup_limits()

    def __repr__(self) -> str:
        return (
            f"WorkspaceField(n_dof={self.n_dof}, attractive_gain={self.attractive_gain}, "
            f"repulsive_gain={self.repulsive_gain}, influence_distance={self.influence_distance}, "
            f"limit_gain={self.limit_gain}, limit_margin={self.limit_margin}, "
            f"pairs={len(self.pairs)})"
        )

    # ------------------------------------------------------------ setup

    def _config(self, q, name: str) -> np.ndarray:
        try:
            a = self.kinematics.as_configuration(q)
        except ConfigurationError as exc:
            raise type(exc)(f"{name}: {exc}") from exc
        return np.array(a, dtype=float)

    def _setup_pairs(self) -> None:
        checker = self.checker
        self.pairs = checker.pairs(self.scope)
        self._scene_version = _scene_version(checker)
        index = checker.robot.link_index
        P = len(self.pairs)
        self._link_a = np.array([index.get(a, -1) for a, _ in self.pairs], dtype=np.int64)
        self._link_b = np.array([index.get(b, -1) for _, b in self.pairs], dtype=np.int64)
        self._centroid = np.zeros((len(checker.robot.link_names), 3))
        for name, hull in checker.convex_hulls.items():
            self._centroid[index[name]] = hull.points[hull.vertices].mean(axis=0)
        rho = np.full(P, self.influence_distance)
        if self.goal_relief and P:
            d_goal = np.asarray(checker.pair_distances(self.q_goal, scope=self.scope).distances)
            d_goal = d_goal - checker.padding
            rho = np.minimum(rho, d_goal)
            rho[rho <= self.distance_floor] = 0.0  # the goal touches it: no repulsion
        self.pair_influence = rho
        self._pair_eps = np.minimum(self.distance_floor, 0.5 * np.where(rho > 0, rho, 1.0))

    def _setup_limits(self) -> None:
        lo = np.asarray(self.checker.robot.lower_limits, dtype=float)
        hi = np.asarray(self.checker.robot.upper_limits, dtype=float)
        m = self.limit_margin
        m_lo = np.where(np.isfinite(lo), m, 0.0)
        m_hi = np.where(np.isfinite(hi), m, 0.0)
        if self.goal_relief:
            g = self.q_goal
            with np.errstate(invalid="ignore"):
                m_lo = np.where(np.isfinite(lo), np.minimum(m_lo, g - lo), 0.0)
                m_hi = np.where(np.isfinite(hi), np.minimum(m_hi, hi - g), 0.0)
        floor = 1e-3 * m
        m_lo[m_lo <= floor] = 0.0
        m_hi[m_hi <= floor] = 0.0
        self._lo = np.where(np.isfinite(lo), lo, 0.0)
        self._hi = np.where(np.isfinite(hi), hi, 0.0)
        self.limit_margins = np.stack([m_lo, m_hi])  # (2, n)
        self._limit_eps = np.minimum(0.05 * m, 0.5 * np.where(self.limit_margins > 0, self.limit_margins, 1.0))

    def _refresh(self) -> None:
        if _scene_version(self.checker) != self._scene_version or self.checker.pairs(self.scope) != self.pairs:
            self._setup_pairs()

    # ------------------------------------------------------------ evaluation

    def evaluate(self, q) -> FieldEvaluation:
        """Value, gradient and minimum distance at ``q`` (n_dof,) or (N, n_dof), batched."""
        qa = self._config(q, "q")
        Q = np.ascontiguousarray(qa.reshape(-1, self.n_dof))
        self._refresh()
        N = Q.shape[0]
        value = np.asarray(self._attraction.compute_attractive_potential(Q, self.q_goal), dtype=float)
        value = value.reshape(N).copy()
        grad = self.attractive_gain * (Q - self.q_goal)
        if len(self.pairs):
            U, G = self._repulsion(Q)
            value += U
            grad += G
        if self.limit_gain > 0.0:
            U, G = self._limits(Q)
            value += U
            grad += G
        return FieldEvaluation(value, grad)

    def value(self, q):
        """Total potential: a float for ``q`` (n_dof,), else (N,)."""
        qa = np.asarray(q, dtype=float) if not isinstance(q, dict) else q
        ev = self.evaluate(q)
        return float(ev.value[0]) if np.ndim(qa) == 1 else ev.value.reshape(np.shape(qa)[:-1])

    def gradient(self, q) -> np.ndarray:
        """Gradient of :meth:`value`, same shape as ``q``."""
        qa = self._config(q, "q")
        return self.evaluate(qa).gradient.reshape(qa.shape)

    def repulsion_gradient(self, q) -> np.ndarray:
        """Gradient of the obstacle and self repulsion alone (no attraction, no limits)."""
        qa = self._config(q, "q")
        Q = np.ascontiguousarray(qa.reshape(-1, self.n_dof))
        self._refresh()
        if not len(self.pairs):
            return np.zeros(qa.shape)
        return self._repulsion(Q)[1].reshape(qa.shape)

    def _pair_query(self, Q: np.ndarray):
        """Clearances ``d - padding`` (N, P) and witnesses (N, P, 3) of the pairs that can repel.

        Pairs whose bounding spheres are farther apart than their influence
        distance are not evaluated exactly (their clearance is ``inf``).
        """
        checker = self.checker
        pd = checker.pair_distances(Q, scope=self.scope, cutoff=self.pair_influence + checker.padding)
        return pd.distances - checker.padding, pd.points_a, pd.points_b

    def _repulsion(self, Q: np.ndarray):
        d, pa_all, pb_all = self._pair_query(Q)
        U, dU = _bump(d, self.pair_influence, self._pair_eps, self.repulsive_gain)
        N, n = Q.shape
        G = np.zeros((N, n))
        active = np.nonzero((dU != 0.0).any(axis=0))[0]
        if active.size == 0:
            return U.sum(axis=1), G
        pa = pa_all[:, active]  # (N, A, 3)
        pb = pb_all[:, active]
        la, lb = self._link_a[active], self._link_b[active]
        sign = np.where(d[:, active] < 0.0, -1.0, 1.0)
        diff = pb - pa
        norm = np.linalg.norm(diff, axis=-1)
        ok = norm > TOUCH_TOL
        u = np.where(ok[..., None], diff / np.where(ok, norm, 1.0)[..., None], 0.0)
        u = u * sign[..., None]
        if not ok.all():
            # touching: witness points coincide; push b away from the centre of link a
            T = self.kinematics.fk(Q)
            idx = np.nonzero(~ok)
            ca = np.einsum(
                "kij,kj->ki", T[idx[0], la[idx[1]], :3, :3], self._centroid[la[idx[1]]]
            ) + T[idx[0], la[idx[1]], :3, 3]
            v = pb[idx] - ca
            nv = np.linalg.norm(v, axis=-1, keepdims=True)
            u[idx] = np.where(nv > 0.0, v / np.where(nv > 0.0, nv, 1.0), 0.0)
        # witness points on links, expressed in their link frames (static bodies: J = 0)
        sides = [(la, pa, -1.0), (lb, pb, 1.0)]
        links, pts, sgn, cols = [], [], [], []
        T = None if ok.all() else T
        for l_idx, pw, s in sides:
            on = l_idx >= 0
            if not on.any():
                continue
            if T is None:
                T = self.kinematics.fk(Q)  # (N, L, 4, 4)
            cols_on = np.nonzero(on)[0]
            Tl = T[:, l_idx[cols_on]]  # (N, K, 4, 4)
            R = Tl[..., :3, :3]
            t = Tl[..., :3, 3]
            local = np.einsum("nkji,nkj->nki", R, pw[:, cols_on] - t)
            links.append(l_idx[cols_on])
            pts.append(local)
            sgn.append(np.full(cols_on.size, s))
            cols.append(cols_on)
        links_all = np.concatenate(links)
        pts_all = np.nan_to_num(np.concatenate(pts, axis=1))
        J = self.kinematics.point_jacobians(Q, links_all, pts_all)  # (N, K, 3, n)
        dd = np.zeros((N, active.size, n))
        k0 = 0
        for c, s in zip(cols, sgn):  # dd/dq per (config, active pair) = u . (J_b - J_a)
            k1 = k0 + c.size
            dd[:, c] += s[0] * np.einsum("nkd,nkdj->nkj", u[:, c], J[:, k0:k1])
            k0 = k1
        G = np.einsum("na,naj->nj", dU[:, active], dd)
        return U.sum(axis=1), G

    def _limits(self, Q: np.ndarray):
        lo_m, hi_m = self.limit_margins
        lo_e, hi_e = self._limit_eps
        s_lo = Q - self._lo
        s_hi = self._hi - Q
        U1, d1 = _bump(s_lo, lo_m, lo_e, self.limit_gain)
        U2, d2 = _bump(s_hi, hi_m, hi_e, self.limit_gain)
        return U1.sum(axis=1) + U2.sum(axis=1), d1 - d2


def _scene_version(checker):
    scene = getattr(checker, "scene", None)
    return None if scene is None else (id(scene), scene.version)
