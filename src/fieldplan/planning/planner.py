"""Joint-space planning: potential-field descent, randomized escapes, sampling bridge.

:func:`plan` looks for a collision-free joint-space path from ``start`` to
``goal`` for a :class:`~fieldplan.collision.CollisionChecker`:

1. **Checks** -- limits (``OUT_OF_JOINT_LIMITS``), start and goal collision
   (``START_IN_COLLISION`` / ``GOAL_IN_COLLISION``), then the straight
   segment start -> goal.
2. **Descent** along the negative gradient of a
   :class:`~fieldplan.planning.workspace.WorkspaceField` with step-size control:
   a step of at most ``step_size`` [rad] is accepted when the potential
   decreases and the motion is certified free; otherwise the step is halved.
   The goal is connected directly once it is within ``connect_radius``.
   Descent stops at a *local minimum*: the step fell below ``min_step``, the
   gradient vanished, or the last ``stall_window`` steps made no net progress
   (oscillation).
3. **Escapes** (Barraquand & Latombe's Randomized Path Planner): a random walk
   of ``random_walk_length`` certified steps from the minimum, then descent
   again; a walk that reaches a lower minimum *escapes*. After
   ``backtrack_after`` failed walks in a row the next walk starts from an
   earlier minimum (or the start) chosen at random.
4. **Sampling bridge** (optional, ``sampling=True``): after
   ``escape_attempts`` failed walks the explored tree (every certified node
   from the start) becomes the start tree of a bidirectional RRT-Connect
   search (Kuffner & LaValle 2000) with a tree grown from the goal; its edges
   are screened when made and certified once they lie on a connection (an edge
   that fails is cut from its tree with everything below it).
5. **Smoothing** (``smoothing=True``): random vertex shortcuts followed by
   shortcuts between random points on the path, each accepted after a boolean
   screen and certified if it survives to the end (one that collides gives way
   to the stretch it replaced).

Every path returned with ``SUCCESS`` passes :func:`fieldplan.planning.motion.path_is_free`
with the certified method, and its ``min_clearance`` is certified over the
whole path (to ``clearance_tol``). The whole loop runs in the native core
(``cpp/planning/planner.cpp``); Python validates the inputs and builds the
:class:`PlanResult`. All randomness comes from the seed, so the same seed
gives the same path (unless the wall-clock ``time_limit`` cuts a run short).

With ``group=`` (an SRDF planning group, or joint names) only those joints
move; the others keep their start values, and start and goal must agree on
them. :func:`plan_many` plans many problems on all cores.
"""

from __future__ import annotations

import atexit
import enum
import functools
import logging
import math
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import cast

import numpy as np

from .. import _core
from .._native_defaults import native_defaults
from ..errors import ConfigurationError, ParameterError, ShapeError
from .groups import movable_joints, resolve_group
from .motion import (
    DEFAULT_MAX_SAMPLES,
    native_scope,
    path_is_free,
    require_bounded_travel,
    segment_is_free,
)
from .poses import Pose, solve_pose
from .retime import retime
from .seeds import native_seed, seed_state
from .trajectory import Trajectory
from .workspace import WorkspaceField

log = logging.getLogger(__name__)

__all__ = [
    "CLEARANCE_TOL",
    "PlanOptions",
    "PlanResult",
    "PlanStatus",
    "RepairResult",
    "path_length",
    "plan",
    "plan_many",
    "repair_path",
    "shortcut_path",
]

#: The core's default options (cpp/planning/planner.hpp): the defaults of :class:`PlanOptions`.
_NATIVE_DEFAULTS = native_defaults(_core.PlanOptions)

#: Default precision [m] of ``PlanResult.min_clearance`` (option ``clearance_tol``): the certified
#: bound is within this of the true minimum; a finer one costs more checks near the closest approach.
CLEARANCE_TOL = _NATIVE_DEFAULTS.clearance_tol

#: Joint values may exceed their limits by this much [rad or m] (as the checker).
LIMIT_TOL = 1e-9


class PlanStatus(enum.Enum):
    """Why :func:`plan` stopped."""

    SUCCESS = "success"
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    OUT_OF_JOINT_LIMITS = "out_of_joint_limits"
    LOCAL_MINIMUM = "local_minimum"
    BUDGET_EXHAUSTED = "budget_exhausted"


# Each status the core returns is the member of the same name (OUT_OF_JOINT_LIMITS is Python's own:
# such problems never reach the core); a core status without one fails at import.
_STATUS = {status.name: PlanStatus[status.name] for status in _core.PlanStatus}


@dataclass(frozen=True)
class PlanOptions:
    """Options of :func:`plan` (units in brackets); validated by :meth:`validated`.

    Budget: ``time_limit`` [s] > 0 (wall clock, always bounded; default 10),
    ``max_iterations`` > 0 (descent steps + walk steps + sampling iterations).
    Descent: ``step_size`` [rad] > 0, largest joint-space step (2-norm);
    ``min_step`` [rad] (default ``step_size / 64``); ``stall_window`` accepted
    steps over which the net displacement must exceed ``step_size`` (else a
    local minimum); ``connect_radius`` [rad]: try the straight segment to the
    goal when this close; ``connect_every``: ... every that many steps.
    Field: ``attractive_gain``, ``repulsive_gain``, ``influence_clearance``
    [m], ``limit_gain``, ``limit_margin`` [rad] (see
    :class:`~fieldplan.planning.workspace.WorkspaceField`).
    Escapes: ``escape_attempts`` failed walks before sampling takes over (or
    ``LOCAL_MINIMUM`` without sampling; default 0: at the first minimum), ``random_walk_length`` steps of
    ``walk_step`` [rad] (default ``step_size``), ``backtrack_after``; ``descent`` (bool): False
    skips the descent and its escapes, sampling from the start at once.
    Sampling: ``sampling`` (bool), ``rrt_range`` [rad] (default 0.04 x the
    diagonal of the moving joints' box; OMPL uses 0.2), ``sampling_bounds``: half-width [rad] of
    the sampling box for unlimited joints.
    Smoothing: ``smoothing`` (bool), ``shortcut_attempts``.
    Checks: ``max_samples`` per certified segment check; ``clearance_tol`` [m]: precision of
    ``PlanResult.min_clearance`` (default ``CLEARANCE_TOL``).
    ``seed``: int or None (a fresh random seed). ``group``: an SRDF planning group name or a
    sequence of joint names that may move (None: every actuated joint). ``timed``: a successful
    result carries ``trajectory``, its path retimed by :func:`~fieldplan.planning.retime.retime` with the
    default limits (blends certified; call ``retime(result, checker, ...)`` for other limits).
    """

    step_size: float = _NATIVE_DEFAULTS.step_size
    min_step: float | None = None
    max_iterations: int = _NATIVE_DEFAULTS.max_iterations
    time_limit: float = _NATIVE_DEFAULTS.time_limit
    seed: int | None = None
    smoothing: bool = _NATIVE_DEFAULTS.smoothing
    shortcut_attempts: int = _NATIVE_DEFAULTS.shortcut_attempts
    attractive_gain: float = _NATIVE_DEFAULTS.field.attractive
    repulsive_gain: float = _NATIVE_DEFAULTS.field.repulsive
    influence_clearance: float = _NATIVE_DEFAULTS.field.influence
    limit_gain: float = _NATIVE_DEFAULTS.field.limit
    limit_margin: float = _NATIVE_DEFAULTS.field.limit_margin
    stall_window: int = _NATIVE_DEFAULTS.stall_window
    connect_radius: float = _NATIVE_DEFAULTS.connect_radius
    connect_every: int = _NATIVE_DEFAULTS.connect_every
    escape_attempts: int = _NATIVE_DEFAULTS.escape_attempts
    random_walk_length: int = _NATIVE_DEFAULTS.random_walk_length
    walk_step: float | None = None
    backtrack_after: int = _NATIVE_DEFAULTS.backtrack_after
    descent: bool = _NATIVE_DEFAULTS.descent
    sampling: bool = _NATIVE_DEFAULTS.sampling
    rrt_range: float | None = None
    sampling_bounds: float = _NATIVE_DEFAULTS.sampling_bounds
    max_samples: int = _NATIVE_DEFAULTS.max_samples
    clearance_tol: float = CLEARANCE_TOL
    group: str | Sequence[str] | None = None
    timed: bool = False

    def validated(self) -> PlanOptions:
        """A copy with defaults resolved; :class:`ParameterError` naming a bad option."""

        def pos(name, integer=False):
            v = getattr(self, name)
            if integer:
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                    raise ParameterError(f"{name} must be a positive integer, got {v!r}")
                return int(v)
            try:
                f = float(v)
            except (TypeError, ValueError):
                raise ParameterError(f"{name} must be a positive number, got {v!r}") from None
            if not (math.isfinite(f) and f > 0):
                raise ParameterError(f"{name} must be a positive finite number, got {v!r}")
            return f

        def nonneg_int(name):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ParameterError(f"{name} must be an integer >= 0, got {v!r}")
            return int(v)

        step = pos("step_size")
        out = {
            "step_size": step,
            "max_iterations": pos("max_iterations", True),
            "time_limit": pos("time_limit"),
            "stall_window": pos("stall_window", True),
            "connect_every": pos("connect_every", True),
            "connect_radius": pos("connect_radius"),
            "sampling_bounds": pos("sampling_bounds"),
            "max_samples": pos("max_samples", True),
            "clearance_tol": pos("clearance_tol"),
            "influence_clearance": pos("influence_clearance"),
            "limit_margin": pos("limit_margin"),
            "escape_attempts": nonneg_int("escape_attempts"),
            "random_walk_length": pos("random_walk_length", True),
            "backtrack_after": pos("backtrack_after", True),
            "shortcut_attempts": nonneg_int("shortcut_attempts"),
        }
        out["min_step"] = step / 64 if self.min_step is None else pos("min_step")
        out["walk_step"] = step if self.walk_step is None else pos("walk_step")
        out["rrt_range"] = None if self.rrt_range is None else pos("rrt_range")
        for name in ("attractive_gain", "repulsive_gain", "limit_gain"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} must be a finite number >= 0, got {v!r}")
            out[name] = float(v)
        for name in ("descent", "sampling"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ParameterError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not (self.descent or self.sampling):
            raise ParameterError("descent and sampling are both False: nothing would search for a path")
        if not isinstance(self.timed, bool):
            raise ParameterError(f"timed must be True or False, got {self.timed!r}")
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
        ):
            raise ParameterError(f"seed must be an integer or None, got {self.seed!r}")
        return replace(self, **out)


@dataclass(frozen=True)
class PlanResult:
    """What :func:`plan` found.

    ``path`` (K, n_dof) [rad | m]: from start to goal when ``SUCCESS`` (after
    smoothing if enabled); otherwise the explored path from the start to the
    node closest to the goal ((0, n_dof) when nothing was explored).
    ``path_length`` / ``raw_path_length`` [rad]: joint-space length of
    ``path`` / of the path before smoothing. ``min_clearance`` [m]: a
    certified lower bound of the least signed distance anywhere along a
    successful ``path`` (not only at samples), within ``clearance_tol`` of the
    true minimum, which is at most ``clearance_upper`` (both ``nan``
    otherwise). Counters: ``iterations``, ``n_collision_queries`` (padded
    boolean checks), ``n_distance_queries`` (exact clearance evaluations),
    ``local_minima_met``,
    ``local_minima_escaped``; ``local_minima`` (M, n_dof): the distinct
    minima met, where the random-walk escapes started; ``wall_time`` [s]: the whole :func:`plan`
    call (:func:`plan_many`: the problem's own time in the core); ``used_sampling``: the
    RRT-Connect bridge found the path; ``message``: human-readable reason; ``trajectory``: the path
    timed within the robot's limits, its blends certified (option ``timed``; None otherwise).
    ``stage_seconds`` / ``stage_queries``: per stage of the core (``ends``, ``straight``,
    ``descent``, ``sampling``, ``shortcut``, ``clearance``), the planning thread's CPU time in it
    [s] and the motion queries (boolean + distance) it made (empty when the core did not run).
    """

    status: PlanStatus
    path: np.ndarray
    path_length: float
    min_clearance: float
    iterations: int
    n_collision_queries: int
    n_distance_queries: int
    wall_time: float
    local_minima_met: int
    local_minima_escaped: int
    raw_path_length: float
    message: str
    used_sampling: bool = False
    local_minima: np.ndarray | None = None
    clearance_upper: float = math.nan
    trajectory: Trajectory | None = None
    stage_seconds: dict[str, float] = field(default_factory=dict)
    stage_queries: dict[str, int] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status is PlanStatus.SUCCESS


@dataclass(frozen=True)
class RepairResult:
    """What :func:`repair_path` did.

    ``path`` (K', n_dof): the repaired path (waypoints may be inserted);
    ``moved``: indices into the *input* path of waypoints that were pushed;
    ``inserted``: number of waypoints added to fix segments; ``free``: the
    repaired path passes the certified check; ``bad_segments``: indices of
    the repaired path's segments still not free; ``n_distance_queries``;
    ``message``.
    """

    path: np.ndarray
    moved: tuple[int, ...]
    inserted: int
    free: bool
    bad_segments: tuple[int, ...]
    n_distance_queries: int
    message: str


def path_length(path) -> float:
    """Joint-space length sum ||q_{k+1} - q_k|| [rad | m] of a (K, n) path (0 for K < 2)."""
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or len(P) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


# --------------------------------------------------------------------------- plan

def _as_vector(checker, q, name: str) -> np.ndarray:
    if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (checker.robot.n_dof,) and np.isfinite(q).all():
        return q.copy()  # the usual case; anything else is converted and checked below
    try:
        a = checker.kinematics.as_configuration(q)
    except ConfigurationError as exc:
        raise type(exc)(f"{name}: {exc}") from exc
    a = np.array(a, dtype=float)
    if a.shape != (checker.robot.n_dof,):
        raise ShapeError(f"{name} must have shape ({checker.robot.n_dof},), got {a.shape}")
    return a


def _outside_limits(checker, q) -> list[str]:
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    bad = (q < lo - LIMIT_TOL) | (q > hi + LIMIT_TOL)
    if not bad.any():
        return []
    names = checker.robot.actuated_joint_names
    return [f"{names[j]}={q[j]:.6g} not in [{lo[j]:.6g}, {hi[j]:.6g}]" for j in np.nonzero(bad)[0]]


def _options(options: dict) -> PlanOptions:
    key = cast(Hashable, tuple(sorted((k, type(v), v) for k, v in options.items())))
    try:  # the same options again (the usual case) are validated once
        return _cached_options(key)
    except TypeError:  # an unhashable value, e.g. a list of group joints
        return _validated_options(options)


@functools.lru_cache(maxsize=64)
def _cached_options(items: Hashable) -> PlanOptions:  # items: (name, type, value); True is not 1 here
    return _validated_options({k: v for k, _, v in cast(tuple, items)})


def _validated_options(options: dict) -> PlanOptions:
    valid = {f.name for f in fields(PlanOptions)}
    unknown = sorted(set(options) - valid)
    if unknown:
        raise ParameterError(f"unknown plan option(s) {unknown}; valid options: {sorted(valid)}")
    return PlanOptions(**options).validated()


# The options the core's PlanOptions holds under the same name (min_step and walk_step resolved by
# PlanOptions.validated); rrt_range's None and the field gains are translated in _make_native_options.
_SAME_NAMED_OPTIONS = tuple(
    f.name for f in fields(PlanOptions)
    if isinstance(getattr(_core.PlanOptions, f.name, None), property) and f.name != "rrt_range"
)


def _native_options(opt: PlanOptions) -> _core.PlanOptions:
    try:
        return _cached_native_options(opt)
    except TypeError:  # unhashable options
        return _make_native_options(opt)


@functools.lru_cache(maxsize=64)
def _cached_native_options(opt: PlanOptions) -> _core.PlanOptions:
    return _make_native_options(opt)


# The cache holds core objects; emptied before the interpreter tears the core down, else
# nanobind reports them as leaked instances at exit.
atexit.register(_cached_native_options.cache_clear)


def _make_native_options(opt: PlanOptions) -> _core.PlanOptions:
    o = _core.PlanOptions()
    for name in _SAME_NAMED_OPTIONS:
        setattr(o, name, getattr(opt, name))
    o.rrt_range = 0.0 if opt.rrt_range is None else opt.rrt_range
    o.field.attractive, o.field.repulsive = opt.attractive_gain, opt.repulsive_gain
    o.field.influence, o.field.floor = opt.influence_clearance, 0.05 * opt.influence_clearance
    o.field.limit, o.field.limit_margin = opt.limit_gain, opt.limit_margin
    return o


class _Problems:
    """The validated start/goal pairs of one or more plans, and what the core needs to plan them."""

    def __init__(self, checker, starts, goals, opt: PlanOptions):
        self.checker = checker
        self.opt = opt
        self.starts = [_as_vector(checker, q, "start") for q in starts]
        self.goals = [_as_vector(checker, q, "goal") for q in goals]
        names = checker.robot.actuated_joint_names
        group = opt.group
        if isinstance(group, str):  # an SRDF group; one the SRDF lacks maps to the group of the same joints
            differ = {names[j] for a, b in zip(self.starts, self.goals) for j in np.flatnonzero(a != b)}
            group = resolve_group(checker, group, differ)
        self.movable = movable_joints(checker, group)
        fixed = ~self.movable
        for k, (a, b) in enumerate(zip(self.starts, self.goals) if fixed.any() else ()):
            moved = np.nonzero(fixed & (a != b))[0]
            if moved.size:
                where = f" (problem {k})" if len(self.starts) > 1 else ""
                raise ConfigurationError(
                    f"start and goal differ in joints outside group {group!r}{where}: "
                    f"{[names[j] for j in moved]}; those joints are held at their start values"
                )

    def refusal(self, k: int, limit: float) -> PlanResult | None:
        """The result of problem k when its start or goal is outside the limits, else None."""
        for name, q in (("start", self.starts[k]), ("goal", self.goals[k])):
            bad = _outside_limits(self.checker, q)
            if bad:
                return _result(self.checker, PlanStatus.OUT_OF_JOINT_LIMITS, np.empty((0, len(q))),
                               f"{name} is outside the joint limits: {'; '.join(bad)}")
        return None

    def run(self, indices: list[int], seeds: list[int], threads: int, began: float | None = None) -> dict[int, PlanResult]:
        """Plans problems `indices`; `began`: the perf_counter time a single plan() call started
        (its wall time; else each problem's own time in the core)."""
        checker = self.checker
        world = checker.native_world()
        require_bounded_travel(checker)  # the core's speed bounds, set with its world, are finite
        lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
        if began is None:
            options = _native_options(self.opt)
        else:  # plan(): the budget is the whole call's, so the core gets what is left of it
            options = _make_native_options(self.opt)
            options.time_limit = max(self.opt.time_limit - (time.perf_counter() - began), 0.0)
        out = _core.plan(
            world, native_scope("all"), checker.padding,
            np.array([self.starts[k] for k in indices]).reshape(-1, checker.robot.n_dof),
            np.array([self.goals[k] for k in indices]).reshape(-1, checker.robot.n_dof),
            seeds, np.asarray(lo, float), np.asarray(hi, float), self.movable.astype(np.int32),
            checker.body_centroids, options, threads,
        )
        return {k: _from_outcome(checker, o, self.opt, began) for k, o in zip(indices, out)}


def _result(checker, status, path, message, **counts) -> PlanResult:
    path = np.asarray(path, dtype=float).reshape(-1, checker.robot.n_dof)
    length = counts.pop("path_length", None)
    length = path_length(path) if length is None else length
    return PlanResult(
        status=status,
        path=path,
        path_length=length,
        min_clearance=counts.pop("min_clearance", math.nan),
        iterations=counts.pop("iterations", 0),
        n_collision_queries=counts.pop("n_collision_queries", 0),
        n_distance_queries=counts.pop("n_distance_queries", 0),
        wall_time=counts.pop("wall_time", 0.0),
        local_minima_met=counts.pop("local_minima_met", 0),
        local_minima_escaped=counts.pop("local_minima_escaped", 0),
        raw_path_length=counts.pop("raw_path_length", length),
        message=message,
        **counts,
    )


def _from_outcome(checker, o: dict, opt: PlanOptions, began: float | None = None) -> PlanResult:
    status = _STATUS[o["status"].name]
    if status is PlanStatus.SUCCESS:
        message = {"straight": "straight segment is free", "descent": "path found by field descent",
                   "sampling": "path found by sampling bridge"}[o["how"]]
    elif status in (PlanStatus.START_IN_COLLISION, PlanStatus.GOAL_IN_COLLISION):
        which = "start" if status is PlanStatus.START_IN_COLLISION else "goal"
        pair = checker.pairs("all")[o["collision_pair"]]
        message = f"{which} is in collision: {pair} at signed distance {o['collision_distance']:.4g} m"
    elif status is PlanStatus.BUDGET_EXHAUSTED:
        message = (f"time limit {opt.time_limit} s reached" if o["out_of_time"]
                   else f"max_iterations {opt.max_iterations} reached")
    else:
        message = (f"trapped: {o['minima_met']} local minima met, {o['minima_escaped']} escaped, "
                   f"{opt.escape_attempts} failed escape attempts")
    path = o["path"] if status not in (PlanStatus.START_IN_COLLISION, PlanStatus.GOAL_IN_COLLISION) else np.empty((0, 0))
    # unsmoothed unless solved: the raw length is then the path's own (_result's default)
    raw = {"raw_path_length": float(o["raw_length"])} if status is PlanStatus.SUCCESS else {}
    return _result(
        checker, status, path, message, path_length=float(o["length"]),
        min_clearance=float(o["clearance_lower"]), clearance_upper=float(o["clearance_upper"]),
        iterations=int(o["iterations"]), n_collision_queries=int(o["n_boolean"]),
        n_distance_queries=int(o["n_distance"]),
        wall_time=float(o["wall_time"]) if began is None else time.perf_counter() - began,
        local_minima_met=int(o["minima_met"]), local_minima_escaped=int(o["minima_escaped"]),
        used_sampling=bool(o["used_sampling"]), local_minima=np.asarray(o["minima"]),
        stage_seconds=dict(o["stage_seconds"]), stage_queries=dict(o["stage_queries"]), **raw,
    )


#: The defaults of every option, read by :func:`plan`'s keywords.
_DEFAULT = PlanOptions()
_OPTION_NAMES = tuple(f.name for f in fields(PlanOptions))


def _is_default(value, default) -> bool:
    return type(value) is type(default) and not isinstance(value, np.ndarray) and value == default


def _given_options(options: PlanOptions | None, keywords: dict, unknown: dict) -> PlanOptions:
    """The validated options of a call: ``options`` or the keywords that differ from their default."""
    if unknown:
        raise ParameterError(f"unknown plan option(s) {sorted(unknown)}; valid options: {sorted(_OPTION_NAMES)}")
    changed = {k: v for k, v in keywords.items() if not _is_default(v, getattr(_DEFAULT, k))}
    if options is None:
        return _options(changed)
    if not isinstance(options, PlanOptions):
        raise ParameterError(f"options must be a PlanOptions, got {type(options).__name__}")
    if changed:
        raise ParameterError(f"give the plan options either as options=PlanOptions(...) or as keywords, not both "
                             f"(keywords given: {sorted(changed)}); use dataclasses.replace(options, ...)")
    return options.validated()


def plan(
    checker,
    start,
    goal,
    options: PlanOptions | None = None,
    *,
    step_size: float = _DEFAULT.step_size,
    min_step: float | None = _DEFAULT.min_step,
    max_iterations: int = _DEFAULT.max_iterations,
    time_limit: float = _DEFAULT.time_limit,
    seed: int | None = _DEFAULT.seed,
    smoothing: bool = _DEFAULT.smoothing,
    shortcut_attempts: int = _DEFAULT.shortcut_attempts,
    attractive_gain: float = _DEFAULT.attractive_gain,
    repulsive_gain: float = _DEFAULT.repulsive_gain,
    influence_clearance: float = _DEFAULT.influence_clearance,
    limit_gain: float = _DEFAULT.limit_gain,
    limit_margin: float = _DEFAULT.limit_margin,
    stall_window: int = _DEFAULT.stall_window,
    connect_radius: float = _DEFAULT.connect_radius,
    connect_every: int = _DEFAULT.connect_every,
    escape_attempts: int = _DEFAULT.escape_attempts,
    random_walk_length: int = _DEFAULT.random_walk_length,
    walk_step: float | None = _DEFAULT.walk_step,
    backtrack_after: int = _DEFAULT.backtrack_after,
    descent: bool = _DEFAULT.descent,
    sampling: bool = _DEFAULT.sampling,
    rrt_range: float | None = _DEFAULT.rrt_range,
    sampling_bounds: float = _DEFAULT.sampling_bounds,
    max_samples: int = _DEFAULT.max_samples,
    clearance_tol: float = _DEFAULT.clearance_tol,
    group: str | Sequence[str] | None = _DEFAULT.group,
    timed: bool = _DEFAULT.timed,
    **unknown,
) -> PlanResult:
    """Plan a certified collision-free joint-space path from ``start`` to ``goal``.

    ``start``, ``goal``: (n_dof,) [rad | m] (or dicts joint name -> value); ``goal`` may be a
    :class:`~fieldplan.Pose`, turned into a collision-free configuration first
    (:func:`~fieldplan.planning.poses.solve_pose`, seeded by ``seed``; none found raises
    :class:`ConfigurationError`). The options are the keywords, with the units and meanings of
    :class:`PlanOptions` (``time_limit`` [s], ``seed``, ``step_size`` [rad], ..., ``group``), or one
    ``options=PlanOptions(...)`` object (not both: :class:`ParameterError`); an unknown keyword
    raises :class:`ParameterError` listing the valid ones. Returns a :class:`PlanResult`; never
    raises for planning failures.
    """
    began = time.perf_counter()
    frame = locals()
    opt = _given_options(options, {name: frame[name] for name in _OPTION_NAMES}, unknown)
    if isinstance(goal, Pose):
        pose = goal
        goal = solve_pose(checker, pose, start, seed=0 if opt.seed is None else int(opt.seed))
        if goal is None:
            raise ConfigurationError(f"no collision-free configuration places link {pose.link!r} at the goal pose")
    problems = _Problems(checker, [start], [goal], opt)
    refused = problems.refusal(0, checker.padding)
    if refused is not None:
        return replace(refused, wall_time=time.perf_counter() - began)
    return _timed(checker, problems.run([0], [native_seed(opt.seed)], 1, began=began)[0], opt)


def _timed(checker, result: PlanResult, opt: PlanOptions) -> PlanResult:
    """``result`` with its ``trajectory`` when the option ``timed`` asks for it and the plan succeeded."""
    if not (opt.timed and result.success):
        return result
    began = time.perf_counter()
    trajectory = retime(result, checker)
    return replace(result, trajectory=trajectory, wall_time=result.wall_time + time.perf_counter() - began)


#: Problems per call of the core when :func:`plan_many` reports progress, per thread.
PROGRESS_ROUND_PER_THREAD = 8


def plan_many(
    checker,
    starts,
    goals,
    options: PlanOptions | None = None,
    *,
    threads: int | None = None,
    seeds=None,
    progress: Callable[[int, int], None] | None = None,
    **keywords,
) -> list[PlanResult]:
    """Plan many problems, ``starts`` and ``goals`` (M, n_dof), on ``threads`` threads (None: all).

    Results come in input order and are those :func:`plan` gives each problem
    alone with the same seed: ``seeds`` (M,) of ints, or None to derive problem
    k's seed from ``seed`` (an option, None: random) and k. ``options`` and ``keywords`` as
    :func:`plan`. ``progress(done, total)``, when given, is called with problem counts once the
    inputs are checked and then as problems finish: the problems then go to the core in rounds of
    ``PROGRESS_ROUND_PER_THREAD`` per thread, each round ending with its slowest problem (the
    results are the same).
    """
    opt = _given_options(options, {k: v for k, v in keywords.items() if k in _OPTION_NAMES},
                         {k: v for k, v in keywords.items() if k not in _OPTION_NAMES})
    S = np.asarray(starts, dtype=float)
    G = np.asarray(goals, dtype=float)
    if S.ndim != 2 or G.shape != S.shape:
        raise ShapeError(f"starts and goals must both be (M, n_dof), got {S.shape} and {G.shape}")
    M = len(S)
    if seeds is None:
        base = np.random.SeedSequence(opt.seed)
        seeds = [seed_state(s) for s in base.spawn(M)]
    else:
        seeds = [native_seed(int(s)) for s in seeds]
        if len(seeds) != M:
            raise ShapeError(f"seeds must have one entry per problem ({M}), got {len(seeds)}")
    if threads is None:
        threads = _core.num_threads()
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ParameterError(f"threads must be a positive integer, got {threads!r}")
    if progress is not None and not callable(progress):
        raise ParameterError(f"progress must be a callable progress(done, total) or None, got {progress!r}")
    problems = _Problems(checker, S, G, opt)
    results: dict[int, PlanResult] = {}
    todo = []
    for k in range(M):
        refused = problems.refusal(k, checker.padding)
        if refused is not None:
            results[k] = refused
        else:
            todo.append(k)
    size = len(todo) if progress is None else PROGRESS_ROUND_PER_THREAD * int(threads)
    for at in range(0, len(todo), max(size, 1)):
        if progress is not None:
            progress(len(results), M)
        batch = todo[at:at + size]
        results.update(problems.run(batch, [seeds[k] for k in batch], int(threads)))
    out = [_timed(checker, results[k], opt) for k in range(M)]
    if progress is not None:
        progress(M, M)
    return out


# --------------------------------------------------------------------------- smoothing


def shortcut_path(
    checker,
    path,
    *,
    attempts: int = 30,
    min_gain: float = 0.01,
    rng=None,
    time_limit: float = 10.0,
    max_samples: int = DEFAULT_MAX_SAMPLES,
) -> np.ndarray:
    """Shorten ``path`` (K, n_dof), whose edges are free, by certified shortcuts; endpoints are kept.

    A greedy pass from the start, then ``attempts`` random vertex shortcuts
    (remove the waypoints between two random vertices when the straight
    segment is free), then ``attempts`` shortcuts between random
    points of two different segments; one of these is only checked when it
    would shorten the path by at least ``min_gain`` times its current
    length (tiny gains are not worth a certified check near obstacles).
    Shortcuts are accepted after a boolean screen and certified at the end;
    one that collides gives way to the stretch it replaced, so the result is
    certified free.
    ``rng``: an int seed (None: random); ``time_limit`` [s] stops it early.
    Returns a new array.
    """
    P = np.asarray(path, dtype=float)
    n = checker.robot.n_dof
    if P.ndim != 2 or P.shape[1] != n or len(P) < 1:
        raise ShapeError(f"path must have shape (K >= 1, {n}), got {P.shape}")
    if isinstance(attempts, bool) or not isinstance(attempts, (int, np.integer)) or attempts < 0:
        raise ParameterError(f"attempts must be an integer >= 0, got {attempts!r}")
    if not (isinstance(min_gain, (int, float)) and 0.0 <= min_gain < 1.0):
        raise ParameterError(f"min_gain must be a number in [0, 1), got {min_gain!r}")
    if not (isinstance(time_limit, (int, float)) and math.isfinite(time_limit) and time_limit > 0):
        raise ParameterError(f"time_limit must be a positive number [s], got {time_limit!r}")
    if rng is not None and (isinstance(rng, bool) or not isinstance(rng, (int, np.integer))):
        raise ParameterError(f"rng must be an integer seed or None, got {rng!r}")
    world = checker.native_world()
    require_bounded_travel(checker)
    try:
        return _core.shortcut(world, np.ascontiguousarray(P), native_scope("all"), checker.padding, int(attempts),
                              float(min_gain), native_seed(rng), int(max_samples), float(time_limit))
    except _core.RefusedConfiguration as exc:
        refused = str(exc)
    checker.configurations(P)  # raises naming the value; outside the handler, so alone in tracebacks
    raise ConfigurationError(f"path: {refused}")


# --------------------------------------------------------------------------- repair


def repair_path(
    checker,
    path,
    *,
    clearance: float = 0.0,
    step_size: float = 0.02,
    max_push_steps: int = 100,
    max_subdivisions: int = 6,
    influence_clearance: float = 0.05,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    time_limit: float = 10.0,
) -> RepairResult:
    """Push colliding waypoints of ``path`` (K, n_dof) out of collision and re-validate.

    A waypoint whose signed distance is at most ``padding + CONTACT_TOL +
    clearance`` [m] is moved along the gradient of the workspace repulsion
    (steps of ``step_size`` [rad], at most ``max_push_steps``, kept inside
    the joint limits). A waypoint outside the limits raises
    :class:`ConfigurationError` (nothing is clipped silently). Then every
    segment is checked with the certified method; a segment that is not free is split at its middle (the midpoint
    pushed out the same way) up to ``max_subdivisions`` times. ``time_limit``
    [s] bounds the whole repair.
    """
    from ..collision.checker import CONTACT_TOL

    P = np.asarray(path, dtype=float)
    n = checker.robot.n_dof
    if P.ndim != 2 or P.shape[1] != n or len(P) < 1:
        raise ShapeError(f"path must have shape (K >= 1, {n}), got {P.shape}")
    if not np.isfinite(P).all():
        raise ConfigurationError("path contains NaN or inf")
    for name, v in (("step_size", step_size), ("influence_clearance", influence_clearance), ("time_limit", time_limit)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ParameterError(f"{name} must be a positive number, got {v!r}")
    if not (isinstance(clearance, (int, float)) and math.isfinite(clearance) and clearance >= 0):
        raise ParameterError(f"clearance must be a number >= 0 [m], got {clearance!r}")
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    for k, q in enumerate(P):
        outside = _outside_limits(checker, q)
        if outside:
            raise ConfigurationError(f"path waypoint {k} is outside the joint limits: {'; '.join(outside)}")
    deadline = time.perf_counter() + time_limit
    checks = _Checks(checker, max_samples)
    target = checker.padding + CONTACT_TOL + clearance
    field = WorkspaceField(
        checker,
        P[0],
        attractive_gain=0.0,
        repulsive_gain=1.0,
        influence_clearance=max(influence_clearance, 2 * clearance + 1e-3),
        limit_gain=0.0,
        goal_relief=False,
    )

    def push(q):
        q = q.copy()
        moved = False
        for _ in range(max_push_steps):
            if checks.point_distance(q) > target or time.perf_counter() > deadline:
                return q, moved
            g = field.repulsion_gradient(q)
            checks.n_distance += 1
            gn = float(np.linalg.norm(g))
            if gn <= 0.0:
                return q, moved
            q = np.clip(q - (step_size / gn) * g, lo, hi)
            moved = True
        return q, moved

    moved = []
    pts = []
    for k, q in enumerate(P):
        q2, m = push(q)
        if m:
            moved.append(k)
        pts.append(q2)
    inserted = 0

    def fix(a, b, depth):
        nonlocal inserted
        if checks.free(a, b) or depth >= max_subdivisions or time.perf_counter() > deadline:
            return [b]
        mid, _ = push(0.5 * (a + b))
        inserted += 1
        return fix(a, mid, depth + 1) + fix(mid, b, depth + 1)

    out = [pts[0]]
    for k in range(1, len(pts)):
        out.extend(fix(out[-1], pts[k], 0))
    R = np.array(out)
    check = path_is_free(checker, R, max_samples=max_samples, stop_at_first=False)
    checks.n_distance += check.n_distance_queries
    bad = tuple(k for k, s in enumerate(check.segments) if not s.free)
    msg = (
        f"moved {len(moved)} waypoint(s), inserted {inserted}; "
        + ("path is free" if check.free else f"segments {list(bad)} still collide")
    )
    return RepairResult(R, tuple(moved), inserted, check.free, bad, checks.n_distance, msg)


class _Checks:
    """Certified segment checks and point distances, counted (for repair_path)."""

    def __init__(self, checker, max_samples: int):
        self.checker = checker
        self.max_samples = max_samples
        self.n_distance = 0

    def free(self, a, b) -> bool:
        s = segment_is_free(self.checker, a, b, max_samples=self.max_samples)
        self.n_distance += s.n_distance_queries
        return s.free

    def point_distance(self, q) -> float:
        self.n_distance += 1
        return float(self.checker.distance(np.asarray(q)).distance)
