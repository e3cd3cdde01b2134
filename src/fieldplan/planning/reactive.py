"""The potential field as a real-time controller among moving obstacles (Khatib 1986).

:class:`ReactiveController` turns attraction to a goal (a joint configuration
or a link :class:`Pose`) and repulsion from the nearest obstacles into a joint
velocity at every control tick. The whole step runs in the native core
(``cpp/reactive/reactive.cpp``); see ``docs/reactive.md`` for the model and the safety
rule: a step is taken only if, after it, a backup motion (hold; dash on along
the step's line, then brake; or retreat along the certified motion so far toward
the configuration the controller started from) stays certified free for
``backup_horizon`` seconds against every moving obstacle's forward-reachable set;
otherwise the arm evades (``EVADING``): the most goal-seeking step whose backup is
certified for half that, else the one certified longest.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import _core
from .._checks import finite_real
from .._native_defaults import native_defaults
from .._records import frozen_record
from ..errors import ConfigurationError, ParameterError, warn
from .groups import movable_joints
from .motion import native_scope
from .planner import PlanStatus, plan
from .poses import Pose, pose_link_index
from .trajectory import Trajectory

__all__ = [
    "DEFAULT_MAX_ACCELERATION",
    "DEFAULT_MAX_VELOCITY",
    "RULES",
    "ReactiveController",
    "ReactiveStatus",
    "ReactiveStep",
]

#: Joint velocity limit [rad/s or m/s] where the URDF gives none (``velocity`` 0 or missing).
DEFAULT_MAX_VELOCITY = 1.0
#: Joint acceleration limit [rad/s^2 or m/s^2] (URDF files carry none).
DEFAULT_MAX_ACCELERATION = 5.0


class ReactiveStatus(enum.Enum):
    """What a :class:`ReactiveStep` did."""

    MOVING = "moving"  #: a certified step toward the goal
    REACHED = "reached"  #: within the goal's tolerance
    BLOCKED = "blocked"  #: no certified step: commanded to rest
    LOCAL_MINIMUM = "local_minimum"  #: at rest short of the goal for ``stall_time``
    EVADING = "evading"  #: executing a backup certified short of ``backup_horizon`` (rule ``"backup"``)
    ESCAPING = "escaping"  #: following a planned path out of a local minimum (``escape=True``)


# Each status a native step returns is the member of the same name (ESCAPING is Python's own: the
# controller follows a planned path); a core status without one fails at import.
_STATUS = {status.name: ReactiveStatus[status.name] for status in _core.ReactiveStatus}
#: The core's backup kinds (ReactiveStep::backup, cpp/reactive/reactive.hpp) by name.
_BACKUPS = {0: "hold", 1: "retreat", 2: "dash", 3: "turn"}

#: The core's default options (cpp/reactive/reactive.hpp): the defaults of :class:`ReactiveController`.
_NATIVE_DEFAULTS = native_defaults(_core.ReactiveOptions)

#: The safety rules (docs/reactive.md): keep a certified backup (the default), the rule before it
#: (rest when no step and its stop are certified), or the plain field (nothing certified).
RULES = {"backup": _core.ReactiveRule.BACKUP, "stop": _core.ReactiveRule.STOP, "none": _core.ReactiveRule.NONE}


@dataclass(frozen=True)
class ReactiveStep:
    """One control tick: command ``q`` (n_dof,) next, moving at ``velocity`` (n_dof,) [rad/s].

    ``clearance`` [m]: certified lower bound of every checked pair's signed
    distance while the arm moves from the tick's ``q`` to the commanded one
    (obstacles where they are now). ``nearest_pair`` (names) and ``distance``
    [m]: the nearest pair within the controller's influence range (None and
    inf when nothing is that near). ``position_error`` [m] / ``orientation_error``
    [rad] (pose goals) or ``joint_error`` (largest, joint goals): at the tick's
    ``q``. ``blend``: the fraction of the desired velocity kept (1: all of it; 0:
    braking or rest). ``n_boolean`` / ``n_distance``: the checks it took.
    ``horizon`` [s] (rule ``"backup"``): the commanded motion and the backup after it are certified
    free this long against every moving obstacle's reachable set. ``separation`` [m]: to the nearest
    moving obstacle (inf: none within 2 m); ``protective_distance`` [m]: the ISO/TS 15066
    protective separation distance of the command; ``speed_scale``: the fraction of the desired
    velocity separation monitoring kept (rule ``"backup"``; 1 otherwise). ``backup`` (rule
    ``"backup"``): the backup the arm is committed to after the step, ``"hold"``, ``"dash"``,
    ``"retreat"`` or ``"turn"`` (None: none, or another rule).
    """

    q: np.ndarray
    velocity: np.ndarray
    status: ReactiveStatus
    clearance: float
    nearest_pair: tuple[str, str] | None
    distance: float
    position_error: float
    orientation_error: float
    joint_error: float
    blend: float
    n_boolean: int
    n_distance: int
    horizon: float
    separation: float
    protective_distance: float
    speed_scale: float
    backup: str | None = None


class ReactiveController:
    """A potential-field controller whose every step is certified collision-free.

    ``checker``: a :class:`~fieldplan.CollisionChecker` (its scene may change
    between steps: :meth:`Scene.move <fieldplan.Scene.move>` updates it in place);
    ``goal``: a joint configuration (n_dof,), a :class:`Pose`, or a
    :class:`~fieldplan.Trajectory` to track (its timed samples, with their velocities fed
    forward; its clock waits while the arm is held back, see docs/reactive.md). Options:

    - ``group``: an SRDF planning group or joint names; other joints hold still.
    - ``max_velocity`` / ``max_acceleration``: per joint (n_dof,) or one value;
      default the URDF's velocity limits (:data:`DEFAULT_MAX_VELOCITY` where it
      has none) and :data:`DEFAULT_MAX_ACCELERATION`. Position limits are the URDF's.
    - ``gain`` [1/s]: attraction. Repulsion is a velocity damper: within
      ``influence`` [m] of an obstacle (or of another link) a link may approach
      it at most at ``approach_speed`` [m/s] scaled by how far it is beyond
      ``safety_distance`` [m]; an obstacle seen coming at c [m/s] (its pose
      change over the last tick) raises that scale by c and lowers the bound by
      c, so at ``safety_distance`` the link backs off as fast as the obstacle
      comes; nearer than that it is pushed away. ``anticipation`` [s]: an
      approaching obstacle counts as ``anticipation x c`` nearer. ``padding``
      [m]: clearance every step keeps (default the checker's).
    - Pose goals: ``damping`` [m] (damped least squares), ``rest`` (n_dof,) and
      ``null_gain`` [1/s]: the posture sought in the task's null space (default
      the middle of the limits).
    - ``tracking_tolerance`` [rad or m]: a trajectory's clock runs only while every joint is
      this near its sample (and the step is ``MOVING``).
    - ``joint_tolerance``: joint-goal tolerance [rad or m]; ``stall_time`` [s] /
      ``stall_speed`` [rad/s]: at rest short of the goal this long is a local minimum.
    - ``escape``: on a local minimum, plan a path with :func:`fieldplan.plan`
      (``escape_options`` passed on) and follow its waypoints (``ESCAPING``).
    - ``rule``: ``"backup"`` (a step is taken only if a backup motion after it stays certified
      free for ``backup_horizon`` [s] against the moving obstacles' reachable sets; otherwise the
      arm evades, ``EVADING``, see docs/reactive.md), ``"stop"`` (the rule before it:
      rest, ``BLOCKED``, when no step and its stop are certified) or ``"none"`` (the plain field,
      nothing certified; for comparison). See docs/reactive.md.
    """

    def __init__(
        self,
        checker,
        goal,
        *,
        group: str | Sequence[str] | None = None,
        max_velocity=None,
        max_acceleration=None,
        gain: float = _NATIVE_DEFAULTS.gain,
        approach_speed: float = _NATIVE_DEFAULTS.approach_speed,
        influence: float = _NATIVE_DEFAULTS.influence,
        safety_distance: float = _NATIVE_DEFAULTS.safety_distance,
        anticipation: float = _NATIVE_DEFAULTS.anticipation,
        padding: float | None = None,
        damping: float = _NATIVE_DEFAULTS.damping,
        rest=None,
        null_gain: float = _NATIVE_DEFAULTS.null_gain,
        joint_tolerance: float = 1e-3,
        stall_time: float = _NATIVE_DEFAULTS.stall_time,
        stall_speed: float = _NATIVE_DEFAULTS.stall_speed,
        escape: bool = False,
        escape_options: dict | None = None,
        max_samples: int = _NATIVE_DEFAULTS.max_samples,
        rule: str = "backup",
        backup_horizon: float = _NATIVE_DEFAULTS.backup_horizon,
        tracking_tolerance: float = _NATIVE_DEFAULTS.tracking_tolerance,
    ):
        self.checker = checker
        robot = checker.robot
        n = robot.n_dof
        self._group = group
        self._movable = movable_joints(checker, group)
        lower = np.asarray(robot.lower_limits, dtype=float)
        upper = np.asarray(robot.upper_limits, dtype=float)
        urdf_velocity = np.array(
            [j.limit.velocity if j.limit is not None and j.limit.velocity > 0 else DEFAULT_MAX_VELOCITY
             for j in robot.actuated_joints], dtype=float).reshape(n)
        self.max_velocity = _per_joint(max_velocity, urdf_velocity, n, "max_velocity")
        self.max_acceleration = _per_joint(max_acceleration, np.full(n, DEFAULT_MAX_ACCELERATION), n,
                                           "max_acceleration")
        if rest is None:
            rest = np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)
        self.rest = checker.configuration(rest, "rest")
        options = _core.ReactiveOptions()
        options.scope = native_scope("all")
        options.padding = finite_real(checker.padding if padding is None else padding, "padding", nonneg=True)
        options.gain = finite_real(gain, "gain", positive=True)
        options.approach_speed = finite_real(approach_speed, "approach_speed", nonneg=True)
        options.influence = finite_real(influence, "influence", positive=True)
        options.safety_distance = finite_real(safety_distance, "safety_distance", nonneg=True)
        if safety_distance >= influence:
            raise ParameterError(f"safety_distance ({safety_distance} m) must be below influence ({influence} m)")
        options.anticipation = finite_real(anticipation, "anticipation", nonneg=True)
        options.damping = finite_real(damping, "damping", nonneg=True)
        options.null_gain = finite_real(null_gain, "null_gain", nonneg=True)
        options.stall_time = finite_real(stall_time, "stall_time", positive=True)
        options.stall_speed = finite_real(stall_speed, "stall_speed", nonneg=True)
        if isinstance(max_samples, bool) or not isinstance(max_samples, int) or max_samples < 1:
            raise ParameterError(f"max_samples must be an int >= 1, got {max_samples!r}")
        options.max_samples = max_samples
        if rule not in RULES:
            raise ParameterError(f"rule must be one of {', '.join(map(repr, RULES))}, got {rule!r}")
        options.rule = RULES[rule]
        options.backup_horizon = finite_real(backup_horizon, "backup_horizon [s]", positive=True)
        options.tracking_tolerance = finite_real(tracking_tolerance, "tracking_tolerance", positive=True)
        self.rule = rule
        self._joint_tolerance = finite_real(joint_tolerance, "joint_tolerance", positive=True)
        self.escape = bool(escape)
        self.escape_options = dict(escape_options or {})
        self._goal = goal
        self._waypoints: list[np.ndarray] = []  # an escape path still to follow
        self._native = _core.ReactiveController(
            checker.native_world(), options, self._native_goal(goal), lower, upper, self.max_velocity,
            self.max_acceleration, self.rest, self._movable.astype(np.int32))

    # ------------------------------------------------------------ goals

    @property
    def goal(self):
        """The goal: a configuration (n_dof,), a :class:`Pose` or a :class:`~fieldplan.Trajectory`."""
        return self._goal

    @property
    def trajectory_time(self) -> float:
        """[s] how far along its :class:`~fieldplan.Trajectory` goal the controller is (0 without one)."""
        return float(self._native.reference_time)

    def set_goal(self, goal) -> None:
        """Steer toward ``goal`` from the next step on (the velocity carries over)."""
        native = self._native_goal(goal)
        self._goal = goal
        self._waypoints = []
        self._native.set_goal(native)

    def _native_goal(self, goal):
        if isinstance(goal, Trajectory):
            return self._trajectory_goal(goal)
        if isinstance(goal, Pose):
            return _core.pose_goal(self.checker.native_world(), pose_link_index(self.checker, goal),
                                   np.ascontiguousarray(goal.matrix), goal.quaternion is not None,
                                   goal.position_tolerance, goal.orientation_tolerance)
        q = self.checker.configuration(goal, "goal")
        return _core.joint_goal(self.checker.native_world(), q, self._joint_tolerance)

    def _trajectory_goal(self, trajectory: Trajectory):
        """The native goal tracking ``trajectory``: its joints must be the robot's, in order, and
        move only joints the controller moves."""
        names = tuple(j.name for j in self.checker.robot.actuated_joints)
        if trajectory.joint_names != names:
            raise ParameterError(f"the trajectory's joints {trajectory.joint_names} are not the robot's {names}")
        if self.escape:
            raise ParameterError("escape=True plans toward configuration and pose goals; a trajectory is tracked as "
                                 "timed (plan a new one to go elsewhere)")
        moved = np.any(trajectory.coefficients[:, 1:, :] != 0.0, axis=(0, 1)) | np.any(
            trajectory.coefficients[:, 0, :] != trajectory.end_position, axis=0)
        held = np.flatnonzero(moved & ~self._movable)
        if held.size:
            raise ParameterError(f"the trajectory moves joint {names[held[0]]!r}, which the controller's group "
                                 "holds still")
        for timed_for, own, what in ((trajectory.max_velocity, self.max_velocity, "velocity"),
                                     (trajectory.max_acceleration, self.max_acceleration, "acceleration")):
            if timed_for is None:
                continue
            over = np.flatnonzero(moved & (timed_for > own * (1 + 1e-9)))
            if over.size:
                i = int(over[0])
                warn(f"the trajectory was timed for joint {names[i]!r} at {what} {timed_for[i]:g}, above the "
                     f"controller's limit {own[i]:g}: it will lag, and the trajectory's clock wait for it")
        end = self.checker.configuration(trajectory.end_position, "trajectory end")
        return _core.trajectory_goal(self.checker.native_world(), trajectory.breaks, trajectory.coefficients, end,
                                     self._joint_tolerance)

    # ------------------------------------------------------------ control

    @property
    def velocity(self) -> np.ndarray:
        """(n_dof,) the last commanded joint velocity [rad/s]."""
        return np.array(self._native.velocity)

    def reset(self) -> None:
        """Forget the commanded velocity (the arm is at rest) and any escape path."""
        self._native.reset()
        if self._waypoints:
            self._waypoints = []
            self._native.set_goal(self._native_goal(self._goal))

    def step(self, q, dt: float) -> ReactiveStep:
        """The next command from the arm's configuration ``q`` (n_dof,) over ``dt`` [s] (> 0)."""
        checker = self.checker
        checker.native_world()  # the controller holds the world: this brings its obstacles up to date
        try:  # the common case: a float64 array within the limits and a valid dt, checked by the core
            raw = self._native.step(q, dt)
        except (TypeError, ValueError):  # converted, or refused with an error naming the value
            raw = self._native.step(checker.configuration(q, "q"), finite_real(dt, "dt [s]", positive=True))
        status = _STATUS[raw[2].name]
        if self._waypoints and status in (ReactiveStatus.REACHED, ReactiveStatus.MOVING):
            status = self._follow(raw)
        elif status is ReactiveStatus.LOCAL_MINIMUM and self.escape and self._plan_escape(q):
            status = ReactiveStatus.ESCAPING
        pair = raw[4]
        return frozen_record(
            ReactiveStep,
            q=raw[0], velocity=raw[1], status=status, clearance=raw[3],
            nearest_pair=checker.pair_name(pair) if pair >= 0 else None, distance=raw[5],
            position_error=raw[6], orientation_error=raw[7], joint_error=raw[8], blend=raw[9],
            n_boolean=raw[10], n_distance=raw[11], horizon=raw[12], separation=raw[13],
            protective_distance=raw[14], speed_scale=raw[15], backup=_BACKUPS.get(raw[16]))

    def _follow(self, raw) -> ReactiveStatus:
        """Advance along the escape path: the next waypoint once this one is reached."""
        if _STATUS[raw[2].name] is ReactiveStatus.REACHED:
            self._waypoints.pop(0)
            goal = self._waypoints[0] if self._waypoints else self._goal
            native = (self._native_goal(goal) if not self._waypoints
                      else _core.joint_goal(self.checker.native_world(), goal, WAYPOINT_TOLERANCE))
            self._native.set_goal(native)
        return ReactiveStatus.ESCAPING if self._waypoints else ReactiveStatus.MOVING

    def _plan_escape(self, q: np.ndarray) -> bool:
        """Plan from q to the goal (a Pose is solved first) moving the controller's joints; follow
        the path's waypoints. False: no path found."""
        try:
            result = plan(self.checker, q, self._goal, group=self._group, **self.escape_options)
        except ConfigurationError:  # no free configuration at the pose
            return False
        if result.status is not PlanStatus.SUCCESS:
            return False
        self._waypoints = [np.array(w) for w in result.path[1:]]
        self._native.set_goal(_core.joint_goal(self.checker.native_world(), self._waypoints[0], WAYPOINT_TOLERANCE))
        return True


#: How near [rad] an escape waypoint is followed before the next one.
WAYPOINT_TOLERANCE = 0.02


def _per_joint(value, default: np.ndarray, n: int, what: str) -> np.ndarray:
    """(n,) positive finite limits: ``value`` (one, or one per joint) or ``default``."""
    if value is None:
        out = default
    else:
        try:
            out = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        except (TypeError, ValueError):
            raise ParameterError(f"{what} must be one value or {n} (one per joint), got {value!r}") from None
    bad = ~(np.isfinite(out) & (out > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(f"{what}[{i}] must be a finite value > 0, got {out[i]!r}")
    return np.ascontiguousarray(out, dtype=float)
