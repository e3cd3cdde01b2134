"""Joint-space artificial potential fields (the seed ``PotentialField`` API, vectorised).

A :class:`PotentialField` adds a quadratic bowl centred on the goal to a sum
of repulsive bumps centred on *point obstacles*. Obstacles live in the same
space as the configuration ``q`` (any dimension ``n``); they are not
workspace bodies.

Definitions, with ``xi = attractive_gain``, ``eta = repulsive_gain``,
``rho0 = influence_distance`` and ``rho_i = ||q - o_i||``::

    U_att(q) = 0.5 * xi * ||q - q_goal||^2
    U_rep(q) = 10 * sum_{i : rho_i <= rho0} 2 * eta * (1/rho_i - 1/rho0)^2
    grad U(q) = xi * (q - q_goal)
                + sum_{i : rho_i <= rho0} -40 * eta * (1/rho_i - 1/rho0) * (q - o_i) / rho_i^3

The gradient is the exact derivative of ``U_att + U_rep``: a finite-difference
test in ``tests/test_fields.py`` checks it. The ManipulaPy reference page
prints a repulsive gradient with a factor ``5 * eta`` and a positive sign;
that expression does not differentiate the potential it documents (it is 8x
too small and points towards the obstacle), so fieldplan does not follow it.
See ``docs/fields.md``.

Numerical guards (every output is finite for finite inputs of sane magnitude):

* ``rho0 == 0`` disables repulsion entirely (the potential and its gradient
  are zero even for an obstacle exactly at ``q``); ``rho0`` must otherwise be
  at least :data:`MIN_INFLUENCE_DISTANCE`.
* Distances below the floor ``rho_min = RHO_MIN_FRACTION * rho0`` (one
  millionth of the influence distance) are replaced by ``rho_min`` in the
  magnitude of both potential and gradient, so the push is large but finite.
  Inside that floor the push keeps the true direction ``(q - o)/rho`` when it
  can be computed, and uses the fixed escape direction
  :func:`escape_direction` ``(1, ..., 1)/sqrt(n)`` when ``q == o`` exactly.
* Negative gains are allowed and only flip the sign of their term.

Shapes: ``q`` is ``(n,)`` or ``(..., n)``; ``q_goal`` broadcasts against
``q``; ``obstacles`` is ``None``, an empty sequence, or ``(m, n)`` (a list of
``n``-vectors or an array; for ``n == 1`` a flat list of ``m`` scalars is also
accepted). Potentials are a Python ``float`` for a single ``q`` and an array of
shape ``q.shape[:-1]`` otherwise; gradients have the shape of ``q``.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import finite_real
from ..errors import ConfigurationError, ParameterError, ShapeError

__all__ = [
    "MIN_INFLUENCE_DISTANCE",
    "RHO_MIN_FRACTION",
    "PotentialField",
    "escape_direction",
]

#: Distances below ``RHO_MIN_FRACTION * influence_distance`` are floored to it.
RHO_MIN_FRACTION = 1e-6

#: Smallest positive ``influence_distance`` accepted (0 itself is allowed: no repulsion).
MIN_INFLUENCE_DISTANCE = 1e-9


def escape_direction(n: int) -> np.ndarray:
    """The fixed unit vector ``(1, ..., 1)/sqrt(n)`` of shape ``(n,)`` used when ``q == o``."""
    return np.full(n, 1.0 / math.sqrt(n))


def _as_config(x, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric vector or array, got {x!r}") from exc
    if a.ndim == 0:
        raise ShapeError(f"{name} must have at least one dimension (n,), got a scalar")
    if a.shape[-1] == 0:
        raise ShapeError(f"{name} must have a non-empty last axis, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigurationError(f"{name} contains NaN or inf: {a!r}")
    return a


class PotentialField:
    """Attractive + repulsive potential over an ``n``-dimensional configuration space.

    Parameters
    ----------
    attractive_gain:
        ``xi``, scale of the quadratic goal bowl (any finite real; default 1.0).
    repulsive_gain:
        ``eta``, scale of the obstacle bumps (any finite real; default 100.0).
    influence_distance:
        ``rho0`` [same unit as ``q``], obstacles farther than this have no
        effect; ``0`` disables repulsion, otherwise it must be at least
        :data:`MIN_INFLUENCE_DISTANCE` (default 0.5).
    """

    def __init__(self, attractive_gain=1.0, repulsive_gain=100.0, influence_distance=0.5):
        self.attractive_gain = finite_real(attractive_gain, "attractive_gain")
        self.repulsive_gain = finite_real(repulsive_gain, "repulsive_gain")
        rho0 = finite_real(influence_distance, "influence_distance")
        if rho0 < 0.0 or 0.0 < rho0 < MIN_INFLUENCE_DISTANCE:
            raise ParameterError(
                f"influence_distance must be 0 (no repulsion) or >= {MIN_INFLUENCE_DISTANCE}, "
                f"got {rho0}"
            )
        self.influence_distance = rho0

    def __repr__(self) -> str:
        return (
            f"PotentialField(attractive_gain={self.attractive_gain!r}, "
            f"repulsive_gain={self.repulsive_gain!r}, "
            f"influence_distance={self.influence_distance!r})"
        )

    @property
    def rho_min(self) -> float:
        """Floor distance ``RHO_MIN_FRACTION * influence_distance`` (0 when repulsion is off)."""
        return RHO_MIN_FRACTION * self.influence_distance

    # ------------------------------------------------------------------ inputs

    @staticmethod
    def _q_and_goal(q, q_goal) -> tuple[np.ndarray, np.ndarray]:
        qa = _as_config(q, "q")
        ga = _as_config(q_goal, "q_goal")
        try:
            ok = np.broadcast_shapes(qa.shape, ga.shape) == qa.shape
        except ValueError:
            ok = False
        if not ok:
            raise ShapeError(
                f"q_goal of shape {ga.shape} does not match q of shape {qa.shape} "
                "(q_goal must have q's last axis and broadcast against q)"
            )
        return qa, ga

    @staticmethod
    def _obstacles(obstacles, qa: np.ndarray) -> np.ndarray:
        """Obstacles as an ``(m, n)`` float array (``m`` may be 0)."""
        n = qa.shape[-1]
        if obstacles is None:
            return np.empty((0, n))
        if isinstance(obstacles, (list, tuple)) and len(obstacles) == 0:
            return np.empty((0, n))
        try:
            o = np.asarray(obstacles, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(
                f"obstacles must be an (m, n) array or a list of n-vectors (q has shape "
                f"{qa.shape}); could not read {obstacles!r}"
            ) from exc
        if o.size == 0:
            return np.empty((0, n))
        if o.ndim == 1 and n == 1:
            o = o.reshape(-1, 1)
        if o.ndim != 2 or o.shape[1] != n:
            raise ShapeError(
                f"obstacles of shape {o.shape} do not match q of shape {qa.shape}: "
                f"expected (m, {n})"
            )
        if not np.all(np.isfinite(o)):
            raise ConfigurationError("obstacles contain NaN or inf")
        return o

    @staticmethod
    def _output(values: np.ndarray, qa: np.ndarray):
        return float(values) if qa.ndim == 1 else values

    # --------------------------------------------------------------- geometry

    def _repulsive_terms(self, qa: np.ndarray, obs: np.ndarray, *, need_direction: bool):
        """Per-(config, obstacle) quantities for the repulsive field.

        Returns ``(active, inv_gap, rho_eff, unit)`` with shapes ``(B, m)``,
        ``(B, m)``, ``(B, m)`` and ``(B, m, n)`` (``unit`` is ``None`` unless
        ``need_direction``), where ``B = prod(q.shape[:-1])``, ``inv_gap =
        1/rho_eff - 1/rho0`` and ``active`` marks ``rho <= rho0``.
        """
        n = qa.shape[-1]
        q2 = qa.reshape(-1, n)
        diff = q2[:, None, :] - obs[None, :, :]  # (B, m, n)
        rho = np.linalg.norm(diff, axis=-1)  # (B, m)
        rho0 = self.influence_distance
        active = rho <= rho0
        rho_min = self.rho_min
        rho_eff = np.maximum(rho, rho_min)
        inv_gap = np.where(active, 1.0 / rho_eff - 1.0 / rho0, 0.0)
        if not need_direction:
            return active, inv_gap, rho_eff, None
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = diff / rho[..., None]
        close = active & (rho < rho_min)
        if np.any(close):
            # Robust direction inside the floor: rescale before normalising so that
            # tiny differences do not underflow; fall back to the fixed direction at q == o.
            d = diff[close]  # (k, n)
            scale = np.max(np.abs(d), axis=-1, keepdims=True)
            safe = scale[:, 0] > 0.0
            u = np.broadcast_to(escape_direction(n), d.shape).copy()
            ds = d[safe] / scale[safe]
            u[safe] = ds / np.linalg.norm(ds, axis=-1, keepdims=True)
            unit[close] = u
        unit = np.where(active[..., None], unit, 0.0)
        return active, inv_gap, rho_eff, unit

    # ------------------------------------------------------------- public API

    def compute_attractive_potential(self, q, q_goal):
        """``0.5 * xi * ||q - q_goal||^2``: a float for ``q`` of shape ``(n,)``,
        else an array of shape ``q.shape[:-1]``."""
        qa, ga = self._q_and_goal(q, q_goal)
        d = qa - ga
        values = 0.5 * self.attractive_gain * np.einsum("...i,...i->...", d, d)
        return self._output(np.asarray(values), qa)

    def compute_repulsive_potential(self, q, obstacles):
        """``10 * sum 2 * eta * (1/rho - 1/rho0)^2`` over obstacles with ``rho <= rho0``.

        ``q``: ``(n,)`` or ``(..., n)``; ``obstacles``: ``None``/empty or ``(m, n)``.
        Returns a float for a single ``q``, else an array of shape ``q.shape[:-1]``.
        Zero without obstacles or when ``influence_distance == 0``.
        """
        qa = _as_config(q, "q")
        obs = self._obstacles(obstacles, qa)
        lead = qa.shape[:-1]
        if obs.shape[0] == 0 or self.influence_distance == 0.0:
            return self._output(np.zeros(lead), qa)
        _, inv_gap, _, _ = self._repulsive_terms(qa, obs, need_direction=False)
        values = 20.0 * self.repulsive_gain * np.sum(inv_gap * inv_gap, axis=-1)
        return self._output(values.reshape(lead), qa)

    def compute_potential(self, q, q_goal, obstacles):
        """Total potential ``U_att + U_rep`` (same shapes as the two parts)."""
        qa, _ = self._q_and_goal(q, q_goal)
        att = self.compute_attractive_potential(q, q_goal)
        rep = self.compute_repulsive_potential(qa, obstacles)
        return att + rep

    def compute_attractive_gradient(self, q, q_goal) -> np.ndarray:
        """``xi * (q - q_goal)``, shape of ``q``."""
        qa, ga = self._q_and_goal(q, q_goal)
        return self.attractive_gain * (qa - ga)

    def compute_repulsive_gradient(self, q, obstacles) -> np.ndarray:
        """Exact gradient of :meth:`compute_repulsive_potential`, shape of ``q``.

        ``sum -40 * eta * (1/rho - 1/rho0) * (q - o) / rho^3`` over obstacles with
        ``rho <= rho0``, with the distance floor and escape direction described
        in the module docstring.
        """
        qa = _as_config(q, "q")
        obs = self._obstacles(obstacles, qa)
        if obs.shape[0] == 0 or self.influence_distance == 0.0:
            return np.zeros(qa.shape)
        _, inv_gap, rho_eff, unit = self._repulsive_terms(qa, obs, need_direction=True)
        coef = -40.0 * self.repulsive_gain * inv_gap / (rho_eff * rho_eff)  # (B, m)
        grad = np.einsum("bm,bmn->bn", coef, unit)
        return grad.reshape(qa.shape)

    def compute_gradient(self, q, q_goal, obstacles) -> np.ndarray:
        """Gradient of the total potential, shape of ``q`` (broadcast with ``q_goal``).

        This is the true derivative ``xi (q - q_goal) + sum -40 eta (1/rho - 1/rho0)
        (q - o)/rho^3``, not the ``+5 eta`` expression printed on the ManipulaPy
        reference page (which is not the derivative of its own potential).
        """
        qa, ga = self._q_and_goal(q, q_goal)
        att = self.attractive_gain * (qa - ga)
        rep = self.compute_repulsive_gradient(qa, obstacles)
        return att + rep
