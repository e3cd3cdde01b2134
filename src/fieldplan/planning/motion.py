"""Certified validation of straight joint-space motions.

A segment ``q(t) = q0 + t (q1 - q0)``, ``t in [0, 1]``, is *free* when every
checked pair keeps a signed distance above ``padding + CONTACT_TOL`` for
every ``t`` -- not only at samples. :func:`segment_is_free` proves this with
conservative advancement (Schwarzer, Saha & Latombe 2005): for every link
``l`` and actuated joint ``i`` a configuration-independent bound ``r[i, l]``
[m/rad or m/m] on the speed of any point of the link's collision body per
unit of joint motion, so that between two parameters ``t`` and ``t'`` every
point of link ``l`` moves at most ``sum_i r[i, l] |dq_i| |t' - t|`` [m].
A sample at ``t`` whose pair clearance is ``c_p = d_p - padding - CONTACT_TOL``
therefore certifies the whole interval ``|t' - t| < c_p / M_p`` with the pair
rate ``M_p = sum_i (r[i, a] + r[i, b]) |dq_i|`` (obstacles are static: rate 0).

How the bound is built (:class:`MotionBounds`): a revolute joint ``k`` moves
a point ``p`` at speed ``|mult_k| * dist(p, axis_k) <= |mult_k| * ||p - o_k||``
with ``o_k`` the origin of the joint (= child link) frame, which lies on the
axis. ``||p - o_k||`` is bounded over all configurations by the checker's
reach table (:mod:`fieldplan.collision.reach`). A prismatic joint moves every
point of its subtree at speed ``|mult_k|`` [m/m]. Mimic joints add to the
column of their leader. The native check tightens this per segment: the
distance of a body from each joint axis is taken from FK at both ends of the
segment, plus how fast the joints between the axis and the body can change
it.

The default ``bounds="weighted"`` check runs whole in the native core
(``cpp/collision/motion.hpp``) and mostly without distances: the middle of an interval
of half-width ``rho`` is checked with every pair's padding grown by
``rho * M_p`` (a boolean query, several times cheaper than a distance); when
that passes, the whole interval is certified. Only when it fails is the
middle's exact clearance computed; it certifies ``|t' - t| < c_p / M_p``, and
the parts it leaves are halved in turn. A sample in collision ends the check
(``free=False``); a gap that cannot be closed within ``max_samples``
evaluations (a grazing contact) also gives ``free=False`` with
``certified=False``, since freedom could not be proven. ``"pair"`` and
``"min"`` build a cover from exact distances alone, through the public
distance queries (independent validators).

:func:`path_clearance` certifies the least clearance along a whole path: a
path checked free at padding ``c`` keeps every distance above ``c``; one pass
certifies it at ``tol`` below the least distance seen so far, and each sample
that comes closer lowers that level.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..collision.checker import native_scope
from ..collision.reach import link_reach, prismatic_travel
from ..errors import ConfigurationError, ParameterError, ShapeError
from ..robot.kinematics import JOINT_PRISMATIC, JOINT_REVOLUTE

__all__ = [
    "MotionBounds",
    "PathCheck",
    "SegmentCheck",
    "PathClearance",
    "motion_bounds",
    "path_clearance",
    "path_is_free",
    "segment_is_free",
]

#: Default joint-space resolution [rad or m] of ``method="resolution"``.
DEFAULT_RESOLUTION = 0.01
#: Default cap on the number of distance samples of one certified segment check.
DEFAULT_MAX_SAMPLES = 4096
#: Relative safety factor on the certified radius (guards rounding in the bound).
RADIUS_SAFETY = 1.0 - 1e-9


@dataclass(frozen=True)
class SegmentCheck:
    """Outcome of one segment check.

    ``free``: the whole segment is collision-free (certified for
    ``method="certified"``, at the samples only for ``"resolution"``);
    ``t_collision``: a sampled parameter in ``[0, 1]`` found in collision
    (the certified check stops at the first it finds; ``"resolution"`` reports
    the smallest), ``None`` when none was found; ``certified``: True when the
    answer is proven (a collision was found, or the segment was covered),
    False when the sample cap stopped a certified check or for
    ``"resolution"``; ``min_distance`` [m]: the smallest signed distance
    evaluated exactly (``inf`` when none was needed, or without pairs);
    ``n_distance_queries`` / ``n_collision_queries``: configurations whose
    exact clearance / padded boolean check was evaluated; ``rounds``: the
    deepest halving (certified, ``bounds="weighted"``) or the batched rounds
    of the other bounds.
    """

    free: bool
    t_collision: float | None
    n_distance_queries: int
    n_collision_queries: int
    certified: bool = True
    min_distance: float = math.inf
    rounds: int = 0


@dataclass(frozen=True)
class PathCheck:
    """Outcome of :func:`path_is_free` over the ``K - 1`` segments of a path.

    ``free``: every segment is free; ``first_bad_segment``: index ``k`` of the
    first segment ``path[k] -> path[k + 1]`` that is not, else ``None``;
    ``segments``: the :class:`SegmentCheck` of each checked segment (checking
    stops at the first bad one unless ``stop_at_first=False``).
    """

    free: bool
    first_bad_segment: int | None
    segments: tuple[SegmentCheck, ...]
    min_distance: float
    n_distance_queries: int
    n_collision_queries: int


class MotionBounds:
    """Per-link motion bounds of a checker's robot and per-pair rates.

    ``link_rates``: (n_dof, n_links) [m per rad | m per m], the bound
    ``r[i, l]`` described in the module docstring (0 for links the joint does
    not move and for links without a collision body). ``pair_rates``:
    (P, n_dof) for the checker's pairs of ``scope``, the sum of the two
    sides' link rates (obstacles contribute 0). Rebuilt automatically when
    the checker's scene changes (see :func:`motion_bounds`).
    """

    def __init__(self, checker, scope: str = "all"):
        # no reference to the checker: the cache holding this is keyed weakly by it
        self.scope = scope
        kin = checker.kinematics
        robot = checker.robot
        require_bounded_travel(checker)
        self.link_rates = _link_rates(kin, link_reach(kin, robot, checker.body_spheres()))
        index = robot.link_index
        self.pairs = checker.pairs(scope)
        rates = np.zeros((len(self.pairs), kin.n_dof))
        for p, (a, b) in enumerate(self.pairs):
            for name in (a, b):
                if name in index:
                    rates[p] += self.link_rates[:, index[name]]
        self.pair_rates = rates
        self.scene_version = checker.scene_version

    def rates(self, dq: np.ndarray) -> np.ndarray:
        """(P,) [m per unit t]: bound on how fast each pair's distance shrinks along ``dq``."""
        return self.pair_rates @ np.abs(dq)


_BOUNDS_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def require_bounded_travel(checker) -> None:
    """Raise :class:`ParameterError` naming the prismatic joints without finite limits: certified
    motion checks bound how far they move (the core's speed bounds are set with its world)."""
    kin, robot = checker.kinematics, checker.robot
    travel = prismatic_travel(kin, robot)
    unbounded = [robot.actuated_joint_names[kin.qidx[k]] for k in range(kin.n_links) if not np.isfinite(travel[k])]
    if unbounded:
        raise ParameterError(f"prismatic joint(s) {unbounded} have no finite limits: "
                             "certified motion checks need bounded travel")


def motion_bounds(checker, scope: str = "all") -> MotionBounds:
    """The (cached) :class:`MotionBounds` of ``checker`` for ``scope``.

    """
    per = _BOUNDS_CACHE.get(checker)
    if per is None:
        per = {}
        _BOUNDS_CACHE[checker] = per
    mb = per.get(scope)
    if (
        mb is None
        or mb.scene_version != checker.scene_version
        or mb.pairs != checker.pairs(scope)
    ):
        mb = MotionBounds(checker, scope)
        per[scope] = mb
    return mb


def _link_rates(kin, reach: np.ndarray) -> np.ndarray:
    """(n_dof, n_links) motion bounds (see :class:`MotionBounds`) from the reach table of :func:`_reach`."""
    rates = np.zeros((kin.n_dof, kin.n_links))
    for link in range(kin.n_links):
        k = link
        while k >= 0:
            jt = kin.jtype[k]
            if jt == JOINT_REVOLUTE and reach[k, link] > 0:
                rates[kin.qidx[k], link] += abs(kin.mult[k]) * reach[k, link]
            elif jt == JOINT_PRISMATIC and reach[k, link] > 0:
                rates[kin.qidx[k], link] += abs(kin.mult[k])
            k = kin.parent[k]
    return rates


#: Rate given to pairs that do not move along a segment (keeps them last in the visit order).
STATIC_RATE = 1e-12


# --------------------------------------------------------------------------- segments


def _endpoints(checker, q0, q1) -> tuple[np.ndarray, np.ndarray]:
    a = checker.kinematics.as_configuration(q0)
    b = checker.kinematics.as_configuration(q1)
    if a.shape != (checker.robot.n_dof,) or b.shape != a.shape:
        raise ShapeError(
            f"segment endpoints must both have shape ({checker.robot.n_dof},), "
            f"got {a.shape} and {b.shape}"
        )
    return a.astype(float), b.astype(float)


def segment_is_free(
    checker,
    q0,
    q1,
    *,
    method: Literal["certified", "resolution"] = "certified",
    resolution: float = DEFAULT_RESOLUTION,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    scope: str = "all",
    check_endpoints: bool = True,
    bounds: Literal["weighted", "min", "pair"] = "weighted",
) -> SegmentCheck:
    """Is the straight joint-space segment ``q0 -> q1`` (both (n_dof,)) collision-free?

    ``method="certified"``: proven by conservative advancement (module
    docstring); ``max_samples`` caps the distance evaluations (a segment
    still uncovered then is reported not free, ``certified=False``).
    ``method="resolution"``: :meth:`check_batch` at ``ceil(max|q1 - q0| /
    resolution)`` + 1 evenly spaced samples ([rad or m]); fast but blind to
    thin obstacles between samples. ``bounds`` chooses how a sample's radius
    is computed: ``"weighted"`` (default) ``min_p (d_p - limit) / M_p`` with
    each pair's own rate, in the native core, which skips pairs whose bounding
    spheres cannot matter and tries padded boolean checks first; ``"pair"`` the same from
    :meth:`pair_distances` (every pair exact); ``"min"`` the minimum
    distance over all pairs divided by the fastest pair's rate (reports the
    true minimum distance, but tiny radii when a slow pair is the closest).
    In ``"weighted"`` mode ``min_distance`` is the smallest distance
    evaluated, which can exceed the true minimum (pruned pairs).
    ``check_endpoints=False`` assumes the
    endpoints were already found free (they are still evaluated by the
    certified method, whose cover starts from them).
    """
    if method not in ("certified", "resolution"):
        raise ParameterError(f"method must be 'certified' or 'resolution', got {method!r}")
    a, b = _endpoints(checker, q0, q1)
    if method == "resolution":
        if not (isinstance(resolution, (int, float)) and math.isfinite(resolution) and resolution > 0):
            raise ParameterError(f"resolution must be a positive step [rad or m], got {resolution!r}")
        return _resolution_check(checker, a, b, float(resolution), scope, check_endpoints)
    if not isinstance(max_samples, (int, np.integer)) or max_samples < 2:
        raise ParameterError(f"max_samples must be an integer >= 2, got {max_samples!r}")
    if bounds not in ("weighted", "min", "pair"):
        raise ParameterError(f"bounds must be 'weighted', 'min' or 'pair', got {bounds!r}")
    return _certified_check(checker, a, b, int(max_samples), scope, bounds)


def _resolution_check(checker, a, b, resolution, scope, check_endpoints) -> SegmentCheck:
    span = float(np.max(np.abs(b - a))) if a.size else 0.0
    n = max(1, math.ceil(span / resolution))
    t = np.linspace(0.0, 1.0, n + 1)
    if not check_endpoints:
        t = t[1:-1]
    if t.size == 0:
        return SegmentCheck(True, None, 0, 0, certified=False)
    hit = checker.check_batch(a + t[:, None] * (b - a), scope=scope)
    if hit.any():
        return SegmentCheck(False, float(t[np.argmax(hit)]), 0, int(t.size), certified=True)
    return SegmentCheck(True, None, 0, int(t.size), certified=False)


def _certified_check(checker, a, b, max_samples, scope, mode) -> SegmentCheck:
    from ..collision.checker import CONTACT_TOL

    limit = checker.padding + CONTACT_TOL
    if mode == "weighted":
        require_bounded_travel(checker)
        try:
            free, t, n_dist, n_bool, certified, min_d, depth = checker.native_world().segment(
                a, b, native_scope(scope), checker.padding, max_samples
            )
        except ValueError:  # a refused endpoint: name it
            checker.configurations(np.stack([a, b]))
            raise
        return SegmentCheck(free, None if math.isnan(t) else t, n_dist, n_bool, certified, min_d, depth)
    dq = b - a
    rates = motion_bounds(checker, scope).rates(dq)  # (P,)
    P = rates.shape[0]
    if P == 0:
        return SegmentCheck(True, None, 0, 0, certified=True, min_distance=math.inf)
    moving = rates > 0.0
    max_rate = float(rates.max())
    # first round: endpoints and interior samples spaced for a ~2 cm clearance
    n_inner = int(min(14, max(0, math.ceil(max_rate / 0.04) - 1)))
    t_new = np.linspace(0.0, 1.0, n_inner + 2)
    ts: list[np.ndarray] = []
    rads: list[np.ndarray] = []
    n_queries = 0
    rounds = 0
    min_d = math.inf
    while True:
        rounds += 1
        Q = a + t_new[:, None] * dq
        n_queries += len(t_new)
        if mode == "pair":
            d = checker.pair_distances(Q, scope=scope).distances  # (k, P)
            dmin = d.min(axis=1)
            with np.errstate(divide="ignore"):
                r = np.where(moving, (d - limit) / np.where(moving, rates, 1.0), np.inf)
            rad = r.min(axis=1) * RADIUS_SAFETY
        else:
            dmin = checker.distance_batch(Q, scope=scope).distances  # (k,)
            rad = (dmin - limit) / max_rate * RADIUS_SAFETY if max_rate > 0 else np.full(len(dmin), np.inf)
        min_d = min(min_d, float(dmin.min()))
        bad = dmin <= limit
        if bad.any():
            return SegmentCheck(
                False, float(t_new[bad].min()), n_queries, 0, True, min_d, rounds
            )
        ts.append(t_new)
        rads.append(rad)
        T = np.concatenate(ts)
        R = np.concatenate(rads)
        gaps = _uncovered(T, R)
        if not gaps:
            return SegmentCheck(True, None, n_queries, 0, True, min_d, rounds)
        remaining = max_samples - n_queries
        if remaining <= 0:
            return SegmentCheck(False, None, n_queries, 0, False, min_d, rounds)
        mids = np.array([(lo + hi) * 0.5 for lo, hi in gaps[:remaining]])
        t_new = mids


def _uncovered(T: np.ndarray, R: np.ndarray) -> list[tuple[float, float]]:
    """Gaps ``[g0, g1]`` of [0, 1] outside the open intervals ``(T - R, T + R)``.

    The samples ``T`` must include 0 and 1 (so both ends are covered).
    """
    order = np.argsort(T)
    lo = (T - R)[order]
    hi = (T + R)[order]
    gaps: list[tuple[float, float]] = []
    reach = hi[0]
    for k in range(1, len(lo)):
        if lo[k] >= reach:
            gaps.append((float(reach), float(lo[k])))
        reach = max(reach, hi[k])
    return gaps


def path_is_free(
    checker,
    path,
    *,
    method: Literal["certified", "resolution"] = "certified",
    resolution: float = DEFAULT_RESOLUTION,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    scope: str = "all",
    stop_at_first: bool = True,
    bounds: Literal["weighted", "min", "pair"] = "weighted",
) -> PathCheck:
    """Check every segment of ``path`` (K, n_dof), K >= 1, with :func:`segment_is_free`.

    Options as :func:`segment_is_free`; ``stop_at_first=False`` checks every
    segment even after a bad one.
    """
    try:
        P = np.asarray(path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"path must be a (K, n_dof) array, got {path!r}") from exc
    n = checker.robot.n_dof
    if P.ndim != 2 or P.shape[1] != n or P.shape[0] < 1:
        raise ShapeError(f"path must have shape (K >= 1, {n}), got {P.shape}")
    if not np.isfinite(P).all():
        raise ConfigurationError("path contains NaN or inf")
    if P.shape[0] == 1:
        seg = segment_is_free(checker, P[0], P[0], method=method, resolution=resolution,
                              max_samples=max_samples, scope=scope, bounds=bounds)
        return PathCheck(seg.free, None if seg.free else 0, (seg,), seg.min_distance,
                         seg.n_distance_queries, seg.n_collision_queries)
    segs = []
    first = None
    for k in range(P.shape[0] - 1):
        s = segment_is_free(checker, P[k], P[k + 1], method=method, resolution=resolution,
                            max_samples=max_samples, scope=scope, bounds=bounds)
        segs.append(s)
        if not s.free and first is None:
            first = k
            if stop_at_first:
                break
    return PathCheck(
        first is None,
        first,
        tuple(segs),
        min((s.min_distance for s in segs), default=math.inf),
        sum(s.n_distance_queries for s in segs),
        sum(s.n_collision_queries for s in segs),
    )


@dataclass(frozen=True, slots=True)
class PathClearance:
    """Certified bounds [m] of the least signed distance along a path.

    ``lower``: every checked pair stays farther than this all along the path
    (-inf when the path is not certified free); ``upper``: some pair comes
    this close (a distance evaluated on the path); ``upper - lower <= tol``
    unless a grazing pass ran out of samples. ``n_distance_queries`` /
    ``n_collision_queries``: configurations evaluated.
    """

    lower: float
    upper: float
    n_distance_queries: int
    n_collision_queries: int


def path_clearance(checker, path, *, tol: float = 1e-4, scope: str = "all",
                   max_samples: int = DEFAULT_MAX_SAMPLES) -> PathClearance:
    """Certified least clearance along ``path`` (K, n_dof), K >= 1, to within ``tol`` [m].

    Not only at waypoints or samples: the path is certified free at padding
    ``lower`` (see the module docstring), and ``upper`` is a distance seen on it.
    """
    try:
        P = np.ascontiguousarray(path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"path must be a (K, n_dof) array, got {path!r}") from exc
    n = checker.robot.n_dof
    if P.ndim != 2 or P.shape[1] != n or P.shape[0] < 1:
        raise ShapeError(f"path must have shape (K >= 1, {n}), got {P.shape}")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a positive distance [m], got {tol!r}")
    require_bounded_travel(checker)
    try:
        lower, upper, nd, nb = checker.native_world().path_clearance(P, native_scope(scope), checker.padding,
                                                                     float(tol), int(max_samples))
    except ValueError:  # a refused waypoint: name it
        checker.configurations(P)
        raise
    return PathClearance(float(lower), float(upper), int(nd), int(nb))
