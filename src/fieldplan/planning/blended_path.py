"""The geometric path a retimed trajectory follows: a polyline whose corners may be parabolic blends.

Waypoint ``k`` of ``waypoints`` (K, n_dof) is either a corner the path passes
through (``blends[k] == 0``: a trajectory stops there) or the corner of a
blend: the quadratic Bezier curve ``(A, q_k, B)`` with ``A = q_k - l u_in``,
``B = q_k + l u_out``, ``l = blends[k]`` (``u_in``, ``u_out`` the unit
directions of the segments before and after). :meth:`BlendedPath.evaluate`
gives the path and its first two derivatives in a parameter ``s`` that is the
arc length on the straight parts and grows by ``2 l`` across a blend (the
Bezier parameter is ``(s - s_A) / (2 l)``); the first derivative is continuous
except at unblended corners.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._arrays import readonly, readonly_copy
from ..errors import ParameterError, ShapeError

__all__ = ["BlendedPath"]


@dataclass(frozen=True, eq=False)
class BlendedPath:
    """Polyline ``waypoints`` (K, n_dof) with blend sizes ``blends`` (K,) [rad | m] (0 at both ends).

    ``breaks`` (P + 1,): the parameter where each part begins (blends and straight parts,
    in order along the path), ``kinds`` (P,): 1 for a blend, 0 for a straight part,
    ``corners`` (P,): the waypoint of a blend or the first waypoint of a straight part.
    """

    waypoints: np.ndarray
    blends: np.ndarray
    breaks: np.ndarray = field(init=False)
    kinds: np.ndarray = field(init=False)
    corners: np.ndarray = field(init=False)

    def __post_init__(self):
        Q = readonly_copy(self.waypoints)
        b = readonly_copy(self.blends)
        if Q.ndim != 2 or Q.shape[0] < 1 or b.shape != (Q.shape[0],):
            raise ShapeError(f"waypoints (K, n) and blends (K,) expected, got {Q.shape} and {b.shape}")
        if np.any(b < 0.0) or (b.size and (b[0] != 0.0 or b[-1] != 0.0)):
            raise ParameterError("blend sizes must be >= 0, and 0 at the first and last waypoints")
        lengths = np.linalg.norm(np.diff(Q, axis=0), axis=1)
        if np.any(b[:-1] + b[1:] > lengths * (1.0 + 1e-12)):
            raise ParameterError("two blends overlap on a segment")
        parts, kinds, corners = [], [], []
        for k in range(len(lengths)):
            if b[k] > 0.0:
                parts.append(2.0 * b[k])
                kinds.append(1)
                corners.append(k)
            parts.append(lengths[k] - b[k] - b[k + 1])
            kinds.append(0)
            corners.append(k)
        object.__setattr__(self, "waypoints", Q)
        object.__setattr__(self, "blends", b)
        object.__setattr__(self, "breaks", readonly_copy(np.concatenate([[0.0], np.cumsum(parts)])))
        object.__setattr__(self, "kinds", readonly(np.array(kinds, dtype=np.int64)))
        object.__setattr__(self, "corners", readonly(np.array(corners, dtype=np.int64)))

    @property
    def length(self) -> float:
        """The parameter's range ``[0, length]``."""
        return float(self.breaks[-1])

    def evaluate(self, s, order: int = 0) -> np.ndarray:
        """``q(s)`` (order 0), ``dq/ds`` (1) or ``d2q/ds2`` (2) at parameters ``s`` (T,): (T, n_dof)."""
        if order not in (0, 1, 2):
            raise ParameterError(f"order must be 0, 1 or 2, got {order!r}")
        Q = self.waypoints
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        if Q.shape[0] == 1:
            return np.broadcast_to(Q[0] if order == 0 else np.zeros(Q.shape[1]), (s.size, Q.shape[1])).copy()
        part = np.clip(np.searchsorted(self.breaks, s, side="right") - 1, 0, self.kinds.size - 1)
        k = self.corners[part]
        d = np.diff(Q, axis=0)
        u = d / np.linalg.norm(d, axis=1)[:, None]
        u_in = u[np.maximum(k - 1, 0)]
        u_out = u[k]
        size = self.blends[k][:, None]
        x = (s - self.breaks[part])[:, None]
        blend = (self.kinds[part] == 1)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            sigma = np.where(blend, x / (2.0 * np.where(blend, size, 1.0)), 0.0)
            if order == 0:
                line = Q[k] + (size + x) * u_out
                curve = Q[k] - size * u_in + 2.0 * sigma * size * u_in + sigma * sigma * size * (u_out - u_in)
            elif order == 1:
                line = u_out
                curve = (1.0 - sigma) * u_in + sigma * u_out
            else:
                line = np.zeros_like(u_out)
                curve = (u_out - u_in) / (2.0 * np.where(blend, size, 1.0))
        return np.where(blend, curve, line)
