"""Single-pair queries on packed bodies at given world poses.

Bodies come from :func:`fieldplan.geometry.convex.pack_bodies`; poses are
``T_world_body`` (4, 4) or (3, 4) arrays. Distances are in metres:
``signed_distance`` is negative for overlap (its magnitude the penetration
depth). Witness points are world points with ``pA - pB = d * n_BA``; for
overlap they are the deepest points of each body. A pair is in contact when
its distance is at most ``margin + CONTACT_TOL``.

GJK stops when its duality gap is below ``GJK_EPS_ABS + GJK_EPS_REL * |v|``,
EPA when its gap is below ``EPA_EPS_ABS + EPA_EPS_REL * depth``.
"""

from __future__ import annotations

import numpy as np

from .. import _core
from ..errors import ParameterError, ShapeError
from .convex import PackedBodies

__all__ = [
    "CONTACT_TOL",
    "EPA_EPS_ABS",
    "EPA_EPS_REL",
    "GJK_EPS_ABS",
    "GJK_EPS_REL",
    "distance_bounds",
    "gjk_distance",
    "intersect",
    "signed_distance",
    "support",
]

#: Contact tolerance [m]: ``intersect`` is True iff distance <= margin + CONTACT_TOL.
CONTACT_TOL = _core.CONTACT_TOL
GJK_EPS_ABS = _core.GJK_EPS_ABS
GJK_EPS_REL = _core.GJK_EPS_REL
EPA_EPS_ABS = _core.EPA_EPS_ABS
EPA_EPS_REL = _core.EPA_EPS_REL


def _body(packed: PackedBodies, b, name: str) -> int:
    if not (0 <= int(b) < packed.n_bodies):
        raise ShapeError(f"{name}={b} is not a body index (0..{packed.n_bodies - 1})")
    return int(b)


def _pose(T, name: str) -> np.ndarray:
    T = np.ascontiguousarray(T, dtype=np.float64)
    if T.shape not in ((4, 4), (3, 4)):
        raise ShapeError(f"{name} must have shape (4, 4) or (3, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ShapeError(f"{name} has non-finite entries")
    return T


def support(packed: PackedBodies, body: int, direction, T_world_body, *, brute: bool = False) -> np.ndarray:
    """(3,) world support point of ``body`` at pose ``T_world_body`` in ``direction`` (3,).

    ``brute=True`` scans every hull vertex instead of the support table and hill climb (an oracle).
    """
    b = _body(packed, body, "body")
    d = np.ascontiguousarray(direction, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(d)):
        raise ShapeError("direction has non-finite entries")
    return packed.native.support(b, d, _pose(T_world_body, "T_world_body"), brute)


def gjk_distance(packed: PackedBodies, a: int, T_a, b: int, T_b):
    """(distance >= 0 [m], pA (3,), pB (3,)) between bodies a and b; 0 with a common point when overlapping."""
    a, b = _body(packed, a, "a"), _body(packed, b, "b")
    return _core.gjk_distance(packed.native, a, _pose(T_a, "T_a"), packed.native, b, _pose(T_b, "T_b"))


def distance_bounds(packed: PackedBodies, a: int, T_a, b: int, T_b, *, rel: float, offset: float = 0.0):
    """(lower, upper) [m] bounds of distance(a, b) from a GJK allowed to stop early, as certified
    motion checks run it: once lower > ``offset`` and upper - lower <= ``rel`` (upper - offset),
    0 <= rel < 1. A distance at most ``offset`` comes back exact (lower == upper)."""
    a, b = _body(packed, a, "a"), _body(packed, b, "b")
    r, o = float(rel), float(offset)
    if not 0.0 <= r < 1.0:
        raise ParameterError(f"rel must be in [0, 1), got {rel!r}")
    if not np.isfinite(o):
        raise ParameterError(f"offset must be finite [m], got {offset!r}")
    return _core.distance_bounds(packed.native, a, _pose(T_a, "T_a"), packed.native, b, _pose(T_b, "T_b"), r, o)


def signed_distance(packed: PackedBodies, a: int, T_a, b: int, T_b):
    """(d [m], pA (3,), pB (3,)): signed distance; d < 0 is minus the penetration depth."""
    a, b = _body(packed, a, "a"), _body(packed, b, "b")
    return _core.signed_distance(packed.native, a, _pose(T_a, "T_a"), packed.native, b, _pose(T_b, "T_b"))


def intersect(packed: PackedBodies, a: int, T_a, b: int, T_b, margin: float = 0.0) -> bool:
    """True iff distance(a, b) <= margin + CONTACT_TOL (margin >= 0 [m])."""
    a, b = _body(packed, a, "a"), _body(packed, b, "b")
    m = float(margin)
    if not (np.isfinite(m) and m >= 0.0):
        raise ParameterError(f"margin must be finite and >= 0 [m], got {margin!r}")
    return _core.intersect(packed.native, a, _pose(T_a, "T_a"), packed.native, b, _pose(T_b, "T_b"), m)
