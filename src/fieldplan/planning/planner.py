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
   search (Kuffner & LaValle 2000) with a tree grown from the goal; every edge
   uses the same certified segment check.
5. **Smoothing** (``smoothing=True``): random vertex shortcuts followed by
   shortcuts between random points on the path, every one certified.

Every path returned with ``SUCCESS`` passes :func:`fieldplan.planning.motion.path_is_free`
with the certified method; all randomness comes from
``numpy.random.default_rng(seed)``, so the same seed gives the same path
(unless the wall-clock ``time_limit`` cuts a run short).
"""

from __future__ import annotations

import enum
import itertools
import logging
import math
import time
from dataclasses import dataclass, fields, replace

import numpy as np

from ..errors import ConfigurationError, ParameterError, ShapeError
from .motion import DEFAULT_MAX_SAMPLES, path_is_free, segment_is_free
from .workspace import WorkspaceField

log = logging.getLogger(__name__)

__all__ = [
    "PlanOptions",
    "PlanResult",
    "PlanStatus",
    "RepairResult",
    "path_length",
    "plan",
    "repair_path",
    "shortcut_path",
]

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
    Field: ``attractive_gain``, ``repulsive_gain``, ``influence_distance``
    [m], ``limit_gain``, ``limit_margin`` [rad] (see
    :class:`~fieldplan.planning.workspace.WorkspaceField`).
    Escapes: ``escape_attempts`` failed walks before sampling takes over (or
    ``LOCAL_MINIMUM`` without sampling), ``random_walk_length`` steps of
    ``walk_step`` [rad] (default ``step_size``), ``backtrack_after``.
    Sampling: ``sampling`` (bool), ``rrt_range`` [rad] (default 0.2 x the
    joint-space diagonal, as OMPL), ``sampling_bounds``: half-width [rad] of
    the sampling box for unlimited joints.
    Smoothing: ``smoothing`` (bool), ``shortcut_attempts``.
    Checks: ``max_samples`` per certified segment check.
    ``seed``: int or None.
    """

    step_size: float = 0.3
    min_step: float | None = None
    max_iterations: int = 100_000
    time_limit: float = 10.0
    seed: int | None = None
    smoothing: bool = True
    shortcut_attempts: int = 30
    attractive_gain: float = 1.0
    repulsive_gain: float = 1e-3
    influence_distance: float = 0.05
    limit_gain: float = 1e-3
    limit_margin: float = 0.05
    stall_window: int = 12
    connect_radius: float = 1.5
    connect_every: int = 4
    escape_attempts: int = 1
    random_walk_length: int = 8
    walk_step: float | None = None
    backtrack_after: int = 2
    sampling: bool = True
    rrt_range: float | None = None
    sampling_bounds: float = math.pi
    max_samples: int = DEFAULT_MAX_SAMPLES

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
            "influence_distance": pos("influence_distance"),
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
    ``path`` / of the path before smoothing. ``min_clearance`` [m]: the
    smallest signed distance at samples at most ``step_size`` apart along
    a successful ``path`` (``nan`` otherwise). Counters:
    ``iterations``, ``n_collision_queries``, ``n_distance_queries``
    (configurations evaluated), ``local_minima_met``,
    ``local_minima_escaped``; ``local_minima`` (M, n_dof): the distinct
    minima met, where the random-walk escapes started; ``wall_time`` [s]; ``used_sampling``: the
    RRT-Connect bridge found the path; ``message``: human-readable reason.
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


# --------------------------------------------------------------------------- internals


class _Budget:
    def __init__(self, time_limit: float, max_iterations: int):
        self.t0 = time.perf_counter()
        self.deadline = self.t0 + time_limit
        self.max_iterations = max_iterations
        self.iterations = 0

    def tick(self) -> bool:
        """Count one iteration; True when the budget is exhausted."""
        self.iterations += 1
        return self.out()

    def out(self) -> bool:
        return self.iterations >= self.max_iterations or time.perf_counter() >= self.deadline

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


class _Checks:
    """Certified segment checks with counters."""

    def __init__(self, checker, max_samples: int):
        self.checker = checker
        self.max_samples = max_samples
        self.n_distance = 0
        self.n_collision = 0

    def free(self, a, b) -> bool:
        s = segment_is_free(self.checker, a, b, max_samples=self.max_samples)
        self.n_distance += s.n_distance_queries
        self.n_collision += s.n_collision_queries
        return s.free

    def point_distance(self, q) -> float:
        self.n_distance += 1
        return float(self.checker.distance_batch(np.asarray(q)[None]).distances[0])


class _Tree:
    """Nodes (configurations) with parent links; brute-force nearest neighbour."""

    def __init__(self, root: np.ndarray):
        self.Q = np.empty((256, root.size))
        self.parent = np.empty(256, dtype=np.int64)
        self.size = 0
        self.add(root, -1)

    def add(self, q: np.ndarray, parent: int) -> int:
        if self.size == len(self.Q):
            self.Q = np.concatenate([self.Q, np.empty_like(self.Q)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
        self.Q[self.size] = q
        self.parent[self.size] = parent
        self.size += 1
        return self.size - 1

    def nearest(self, q: np.ndarray) -> int:
        d = self.Q[: self.size] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def branch(self, i: int) -> np.ndarray:
        """Configurations from the root to node ``i``."""
        out = []
        while i >= 0:
            out.append(self.Q[i])
            i = int(self.parent[i])
        return np.array(out[::-1])


def _resample(path: np.ndarray) -> np.ndarray:
    """Drop consecutive duplicate waypoints."""
    keep = [0]
    for k in range(1, len(path)):
        if np.any(path[k] != path[keep[-1]]):
            keep.append(k)
    if len(keep) == 1 and len(path) > 1:
        keep.append(len(path) - 1)
    return path[keep]


def _as_vector(checker, q, name: str) -> np.ndarray:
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
    names = checker.robot.actuated_joint_names
    return [f"{names[j]}={q[j]:.6g} not in [{lo[j]:.6g}, {hi[j]:.6g}]" for j in np.nonzero(bad)[0]]


# --------------------------------------------------------------------------- plan


def plan(checker, start, goal, **options) -> PlanResult:
    """Plan a certified collision-free joint-space path from ``start`` to ``goal``.

    ``start``, ``goal``: (n_dof,) [rad | m] (or dicts joint name -> value).
    ``options``: fields of :class:`PlanOptions` (unknown names raise
    :class:`ParameterError` listing the valid ones). Returns a
    :class:`PlanResult`; never raises for planning failures.
    """
    valid = {f.name for f in fields(PlanOptions)}
    unknown = sorted(set(options) - valid)
    if unknown:
        raise ParameterError(f"unknown plan option(s) {unknown}; valid options: {sorted(valid)}")
    opt = PlanOptions(**options).validated()
    q_start = _as_vector(checker, start, "start")
    q_goal = _as_vector(checker, goal, "goal")
    return _Planner(checker, q_start, q_goal, opt).run()


class _Planner:
    def __init__(self, checker, start, goal, opt: PlanOptions):
        self.checker = checker
        self.start = start
        self.goal = goal
        self.opt = opt
        self.n = checker.robot.n_dof
        self.lo = np.asarray(checker.robot.lower_limits, dtype=float)
        self.hi = np.asarray(checker.robot.upper_limits, dtype=float)
        self.budget = _Budget(opt.time_limit, opt.max_iterations)
        self.checks = _Checks(checker, opt.max_samples)
        self.rng = np.random.default_rng(opt.seed)
        self.minima_met = 0
        self.minima_escaped = 0
        self.minima_points: list[np.ndarray] = []
        self.used_sampling = False

    # ----------------------------------------------------------- results

    def _result(self, status, path, message, raw_length=None, min_clearance=math.nan):
        path = np.asarray(path, dtype=float).reshape(-1, self.n)
        length = path_length(path)
        return PlanResult(
            status=status,
            path=path,
            path_length=length,
            min_clearance=float(min_clearance),
            iterations=self.budget.iterations,
            n_collision_queries=self.checks.n_collision,
            n_distance_queries=self.checks.n_distance,
            wall_time=self.budget.elapsed(),
            local_minima_met=self.minima_met,
            local_minima_escaped=self.minima_escaped,
            local_minima=np.array(self.minima_points, dtype=float).reshape(-1, self.n),
            raw_path_length=length if raw_length is None else raw_length,
            message=message,
            used_sampling=self.used_sampling,
        )

    def _failure(self, status, message):
        tree = getattr(self, "tree", None)
        if tree is None:
            return self._result(status, np.empty((0, self.n)), message)
        best = tree.nearest(self.goal)
        return self._result(status, tree.branch(best), message)

    # ----------------------------------------------------------- main

    def run(self) -> PlanResult:
        for name, q in (("start", self.start), ("goal", self.goal)):
            bad = _outside_limits(self.checker, q)
            if bad:
                return self._result(
                    PlanStatus.OUT_OF_JOINT_LIMITS,
                    np.empty((0, self.n)),
                    f"{name} is outside the joint limits: {'; '.join(bad)}",
                )
        from ..collision.checker import CONTACT_TOL

        limit = self.checker.padding + CONTACT_TOL
        for name, q, status in (
            ("start", self.start, PlanStatus.START_IN_COLLISION),
            ("goal", self.goal, PlanStatus.GOAL_IN_COLLISION),
        ):
            d = self.checks.point_distance(q)
            if d <= limit:
                res = self.checker.distance(q)
                return self._result(
                    status,
                    np.empty((0, self.n)),
                    f"{name} is in collision: {res.pair} at signed distance {res.distance:.4g} m",
                )
        self.tree = _Tree(self.start)
        self.goal_tree = None
        self.goal_tried = {0}  # tree nodes whose segment to the goal was checked (0: below)
        if np.array_equal(self.start, self.goal) or self.checks.free(self.start, self.goal):
            path = np.array([self.start, self.goal])
            return self._finish(path, "straight segment is free")
        self.field = WorkspaceField(
            self.checker,
            self.goal,
            attractive_gain=self.opt.attractive_gain,
            repulsive_gain=self.opt.repulsive_gain,
            influence_distance=self.opt.influence_distance,
            limit_gain=self.opt.limit_gain,
            limit_margin=self.opt.limit_margin,
        )
        path = self._field_search()
        if path is None and self.opt.sampling and not self.budget.out():
            path = self._rrt_connect()
            if path is not None:
                self.used_sampling = True
        if path is None:
            if self.budget.out():
                why = (
                    f"time limit {self.opt.time_limit} s reached"
                    if self.budget.iterations < self.opt.max_iterations
                    else f"max_iterations {self.opt.max_iterations} reached"
                )
                return self._failure(PlanStatus.BUDGET_EXHAUSTED, why)
            return self._failure(
                PlanStatus.LOCAL_MINIMUM,
                f"trapped: {self.minima_met} local minima met, {self.minima_escaped} escaped, "
                f"{self.opt.escape_attempts} failed escape attempts",
            )
        return self._finish(path, "path found by " + ("sampling bridge" if self.used_sampling else "field descent"))

    def _finish(self, path: np.ndarray, message: str) -> PlanResult:
        """Smooth a path of certified edges and report it as ``SUCCESS``.

        No final re-validation: every edge was certified when it was made, and
        a shortcut's remaining pieces are sub-segments of certified edges.
        """
        raw = _resample(np.asarray(path, dtype=float))
        out = raw
        if self.opt.smoothing and len(raw) > 2:
            out = shortcut_path(
                self.checker,
                raw,
                attempts=self.opt.shortcut_attempts,
                rng=self.rng,
                deadline=self.budget.deadline,
                checks=self.checks,
            )
        return self._result(PlanStatus.SUCCESS, out, message, path_length(raw), self._clearance(out))

    def _clearance(self, path: np.ndarray) -> float:
        """Smallest signed distance [m] at samples <= ``step_size`` apart along ``path``."""
        pts = [path[:1]]
        for a, b in itertools.pairwise(path):
            k = max(1, math.ceil(np.linalg.norm(b - a) / self.opt.step_size))
            pts.append(a + np.linspace(0.0, 1.0, k + 1)[1:, None] * (b - a))
        Q = np.concatenate(pts)[:4096]
        self.checks.n_distance += len(Q)
        return float(self.checker.distance_batch(Q).distances.min())

    # ----------------------------------------------------------- field search

    def _clip(self, q):
        return np.minimum(np.maximum(q, self.lo), self.hi)

    def _try_goal(self, i: int) -> np.ndarray | None:
        """The path through node ``i`` when its straight segment to the goal is free (each node tried once)."""
        if i in self.goal_tried:
            return None
        self.goal_tried.add(i)
        if self.checks.free(self.tree.Q[i], self.goal):
            g = self.tree.add(self.goal, i)
            return self.tree.branch(g)
        return None

    def _descend(self, i: int):
        """Descend from node ``i``. Returns ('goal', path) | ('minimum', node) | ('budget', node)."""
        opt = self.opt
        q = self.tree.Q[i].copy()
        ev = self.field.evaluate(q)
        U, g = float(ev.value[0]), ev.gradient[0]
        alpha = opt.step_size
        trail = [q.copy()]
        steps = 0
        while True:
            if self.budget.tick():
                return "budget", i
            dist_goal = float(np.linalg.norm(q - self.goal))
            if dist_goal <= opt.connect_radius and steps % opt.connect_every == 0:
                path = self._try_goal(i)
                if path is not None:
                    return "goal", path
            gn = float(np.linalg.norm(g))
            if gn <= 1e-12:
                return "minimum", i
            step = min(alpha, opt.step_size)
            q_new = self._clip(q - (step / gn) * g)
            ev_new = self.field.evaluate(q_new)
            U_new = float(ev_new.value[0])
            if U_new < U and self.checks.free(q, q_new):
                i = self.tree.add(q_new, i)
                q, U, g = q_new, U_new, ev_new.gradient[0]
                alpha = min(opt.step_size, alpha * 2.0)
                steps += 1
                trail.append(q.copy())
                w = opt.stall_window
                if len(trail) > w and np.linalg.norm(trail[-1] - trail[-1 - w]) < 0.5 * opt.step_size:
                    return "minimum", i
            else:
                alpha *= 0.5
                if alpha < opt.min_step:
                    return "minimum", i

    def _random_walk(self, i: int, length: int) -> int:
        """A certified random walk of ``length`` steps from node ``i``."""
        opt = self.opt
        for _ in range(length):
            if self.budget.tick():
                break
            q = self.tree.Q[i]
            for _try in range(4):
                d = self.rng.standard_normal(self.n)
                d *= opt.walk_step / max(np.linalg.norm(d), 1e-12)
                q_new = self._clip(q + d)
                if self.checks.free(q, q_new):
                    i = self.tree.add(q_new, i)
                    break
        return i

    def _field_search(self) -> np.ndarray | None:
        """Descent with random-walk escapes; a path, or None (trapped or out of budget)."""
        opt = self.opt
        minima: list[tuple[int, float]] = []
        best_U = math.inf
        failures = 0
        consecutive = 0
        node = 0
        while True:
            kind, out = self._descend(node)
            if kind == "goal":
                if minima:
                    self.minima_escaped += 1
                return out
            if kind == "budget":
                return None
            m = out
            U = float(self.field.evaluate(self.tree.Q[m]).value[0])
            distinct = all(
                np.linalg.norm(self.tree.Q[m] - self.tree.Q[k]) >= opt.step_size for k, _ in minima
            )
            if distinct:
                self.minima_met += 1
                self.minima_points.append(self.tree.Q[m].copy())
            if minima:
                if distinct and U < best_U - 1e-9:
                    self.minima_escaped += 1
                    consecutive = 0
                else:
                    failures += 1
                    consecutive += 1
            minima.append((m, U))
            best_U = min(best_U, U)
            # the goal may be reachable straight from a minimum
            path = self._try_goal(m)
            if path is not None:
                self.minima_escaped += 1
                return path
            if failures >= opt.escape_attempts:
                return None
            if consecutive >= opt.backtrack_after:
                candidates = [0] + [k for k, _ in minima]
                base = candidates[int(self.rng.integers(len(candidates)))]
                consecutive = 0
            else:
                base = min(minima, key=lambda kv: kv[1])[0]
            # walks get longer while they keep falling back into known minima
            node = self._random_walk(base, opt.random_walk_length * 2 ** min(failures, 5))
            if self.budget.out():
                return None

    # ----------------------------------------------------------- sampling bridge

    def _sample(self) -> np.ndarray:
        lo = np.where(np.isfinite(self.lo), self.lo, self.start - self.opt.sampling_bounds)
        hi = np.where(np.isfinite(self.hi), self.hi, self.start + self.opt.sampling_bounds)
        return lo + self.rng.random(self.n) * (hi - lo)

    def _range(self) -> float:
        if self.opt.rrt_range is not None:
            return self.opt.rrt_range
        lo = np.where(np.isfinite(self.lo), self.lo, -self.opt.sampling_bounds)
        hi = np.where(np.isfinite(self.hi), self.hi, self.opt.sampling_bounds)
        return 0.2 * float(np.linalg.norm(hi - lo))

    def _extend(self, tree: _Tree, q_target: np.ndarray, step: float):
        """One RRT step towards ``q_target``: ('reached'|'advanced'|'trapped', node)."""
        i = tree.nearest(q_target)
        q = tree.Q[i]
        d = q_target - q
        dist = float(np.linalg.norm(d))
        if dist <= step:
            q_new, reached = q_target, True
        else:
            q_new, reached = q + d * (step / dist), False
        if dist == 0.0:
            return "reached", i
        if not self.checks.free(q, q_new):
            return "trapped", i
        j = tree.add(q_new.copy(), i)
        return ("reached" if reached else "advanced"), j

    def _connect(self, tree: _Tree, q_target: np.ndarray, step: float):
        while True:
            if self.budget.tick():
                return "trapped", -1
            status, j = self._extend(tree, q_target, step)
            if status != "advanced":
                return status, j

    def _rrt_connect(self) -> np.ndarray | None:
        step = self._range()
        ta, tb = self.tree, _Tree(self.goal)
        self.goal_tree = tb
        a_is_start = True
        while not self.budget.tick():
            q_rand = self._sample()
            status, j = self._extend(ta, q_rand, step)
            if status != "trapped":
                q_new = ta.Q[j]
                status_b, k = self._connect(tb, q_new, step)
                if status_b == "reached":
                    pa, pb = ta.branch(j), tb.branch(k)
                    if not a_is_start:
                        pa, pb = pb, pa
                    return np.concatenate([pa, pb[::-1][1:]])
            ta, tb = tb, ta
            a_is_start = not a_is_start
        return None


# --------------------------------------------------------------------------- smoothing


def shortcut_path(
    checker,
    path,
    *,
    attempts: int = 30,
    min_gain: float = 0.01,
    rng=None,
    deadline: float | None = None,
    checks: _Checks | None = None,
    max_samples: int = DEFAULT_MAX_SAMPLES,
) -> np.ndarray:
    """Shorten ``path`` (K, n_dof) by certified shortcuts; endpoints are kept.

    A greedy pass from the start, then ``attempts`` random vertex shortcuts
    (remove the waypoints between two random vertices when the straight
    segment is certified free), then ``attempts`` shortcuts between random
    points of two different segments; one of these is only checked when it
    would shorten the path by at least ``min_gain`` times its current
    length (tiny gains are not worth a certified check near obstacles).
    ``rng``: a numpy Generator or seed; ``deadline``: ``time.perf_counter()``
    value after which it stops early. Returns a new array.
    """
    P = [np.array(q, dtype=float) for q in np.asarray(path, dtype=float)]
    if isinstance(attempts, bool) or not isinstance(attempts, (int, np.integer)) or attempts < 0:
        raise ParameterError(f"attempts must be an integer >= 0, got {attempts!r}")
    if not (isinstance(min_gain, (int, float)) and 0.0 <= min_gain < 1.0):
        raise ParameterError(f"min_gain must be a number in [0, 1), got {min_gain!r}")
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    checks = checks if checks is not None else _Checks(checker, max_samples)

    def late() -> bool:
        return deadline is not None and time.perf_counter() >= deadline

    # greedy pass from the start: jump to the farthest directly visible of a few candidates
    i = 0
    while i < len(P) - 2 and not late():
        for j in (len(P) - 1, (i + len(P) - 1) // 2 + 1):
            if j > i + 1 and checks.free(P[i], P[j]):
                del P[i + 1 : j]
                break
        i += 1
    for _ in range(attempts):
        if len(P) <= 2 or late():
            break
        i, j = sorted(rng.choice(len(P), size=2, replace=False))
        if j - i < 2:
            continue
        if checks.free(P[i], P[j]):
            del P[i + 1 : j]
    for _ in range(attempts):
        if len(P) <= 2 or late():
            break
        s0, s1 = sorted(rng.choice(len(P) - 1, size=2, replace=False))
        t0, t1 = rng.random(2)
        a = P[s0] + t0 * (P[s0 + 1] - P[s0])
        b = P[s1] + t1 * (P[s1 + 1] - P[s1])
        old = path_length(np.array([a] + P[s0 + 1 : s1 + 1] + [b]))
        if np.linalg.norm(b - a) >= old - 1e-12 - min_gain * path_length(np.array(P)):
            continue
        if checks.free(a, b):
            P = P[: s0 + 1] + [a, b] + P[s1 + 1 :]
    return _resample(np.array(P))


# --------------------------------------------------------------------------- repair


def repair_path(
    checker,
    path,
    *,
    clearance: float = 0.0,
    step_size: float = 0.02,
    max_push_steps: int = 100,
    max_subdivisions: int = 6,
    influence_distance: float = 0.05,
    max_samples: int = DEFAULT_MAX_SAMPLES,
    time_limit: float = 10.0,
) -> RepairResult:
    """Push colliding waypoints of ``path`` (K, n_dof) out of collision and re-validate.

    A waypoint whose signed distance is at most ``padding + CONTACT_TOL +
    clearance`` [m] is moved along the gradient of the workspace repulsion
    (steps of ``step_size`` [rad], at most ``max_push_steps``, kept inside
    the joint limits). Then every segment is checked with the certified
    method; a segment that is not free is split at its middle (the midpoint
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
    for name, v in (("step_size", step_size), ("influence_distance", influence_distance), ("time_limit", time_limit)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ParameterError(f"{name} must be a positive number, got {v!r}")
    if not (isinstance(clearance, (int, float)) and math.isfinite(clearance) and clearance >= 0):
        raise ParameterError(f"clearance must be a number >= 0 [m], got {clearance!r}")
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    P = np.clip(P, lo, hi)
    deadline = time.perf_counter() + time_limit
    checks = _Checks(checker, max_samples)
    target = checker.padding + CONTACT_TOL + clearance
    field = WorkspaceField(
        checker,
        P[0],
        attractive_gain=0.0,
        repulsive_gain=1.0,
        influence_distance=max(influence_distance, 2 * clearance + 1e-3),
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
