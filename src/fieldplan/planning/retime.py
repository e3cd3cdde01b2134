"""Time-optimal retiming of joint-space paths within velocity, acceleration and jerk limits.

:func:`retime` turns a path (K, n_dof) into a :class:`~fieldplan.planning.trajectory.Trajectory`.

**Straight segments.** On segment ``k`` (unit direction ``u``, length ``L``) the
joint limits become limits on the path speed: ``v_s = min_i v_i / |u_i|``,
``a_s = min_i a_i / |u_i|`` (``j_s`` likewise), so every joint stays within its
own limit exactly when the path speed stays within the scalar one.

**Corners.** A corner is either a *stop* (the trajectory rests at the waypoint)
or a parabolic *blend*: from ``A = q_k - l u_in`` to ``B = q_k + l u_out`` the
joints accelerate at the constant ``w^2 (u_out - u_in) / (2 l)`` for ``2 l / w``
seconds, entering and leaving at path speed ``w``. The blend is the quadratic
Bezier curve ``(A, q_k, B)``; its speed cap is ``w <= min(v_s in, v_s out,
min_i sqrt(2 l a_i / |u_out,i - u_in,i|))``, and joint velocities inside it are
between those at its ends. ``l`` is at most ``BLEND_FRACTION`` of either
segment and at most ``4 max_deviation / |u_out - u_in|`` (the blend's middle is
``l |u_out - u_in| / 4`` from the waypoint, the farthest it gets).

**Timing.** Junction speeds come from a forward and a backward pass (a speed
reachable from the left at full acceleration, and one from which the right can
still be reached), each straight part then accelerates, cruises and
decelerates at the scalar limits. With stops only this is exactly the time-optimal
trajectory along the polyline that stops at its corners; with blends it is
time-optimal on the blended path among those crossing each blend at the constant
speed of its ends. With ``max_jerk`` every corner stops and each segment is the
time-optimal rest-to-rest profile of constant-jerk pieces (up to seven).

**Certification of blends.** For ``sigma <= 1/2`` the blend point
``c(sigma) = A + 2 sigma l u_in + sigma^2 l (u_out - u_in)`` is, joint by joint,
within ``e_i = l |u_out,i - u_in,i| / 4`` of the polyline point ``A + 2 sigma l u_in``
(on the incoming leg; the outgoing leg likewise for ``sigma >= 1/2``). Along the
straight joint motion between two such configurations no point of link ``l``
moves more than ``sum_i r[i, l] e_i`` (:class:`~fieldplan.planning.motion.MotionBounds`,
valid in every configuration), so every pair's distance on the blend is at least
its distance on the polyline minus ``E = max_p sum_i pair_rates[p, i] e_i``.
A blend is accepted

1. at once if the polyline's certified clearance ``c`` leaves ``c - E`` above the
   checker's padding (plus the contact tolerance); otherwise
2. if its ``m = BLEND_CHORDS`` chords (between ``sigma = j / m``) are certified free
   (the native segment check) at a level ``t`` grown by ``E / m^2``: a quadratic is
   within ``h^2 |q''| / 8`` of its chord over a parameter step ``h``, joint by joint,
   and ``|q''_i| = 2 l |u_out,i - u_in,i|``, so the blend keeps a clearance above
   ``t``. ``t`` is half-way between the padding and ``c`` first, then the padding
   itself; otherwise
3. ``l`` is halved and 1.-2. are tried again, ``BLEND_HALVINGS`` times, after
   which the corner stops.

``Trajectory.clearance`` is the least of ``c`` and the blends' certified levels
(``c - E`` for the first kind, ``t`` for the second).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .._checks import finite_real
from ..collision.checker import CONTACT_TOL, native_scope
from ..errors import (
    ConfigurationError,
    KinematicLimitError,
    ParameterError,
    ShapeError,
    UncertifiedPathError,
)
from .blended_path import BlendedPath
from .motion import DEFAULT_MAX_SAMPLES, motion_bounds, path_clearance, path_is_free
from .trajectory import Trajectory

__all__ = ["DEFAULT_ACCELERATION", "DEFAULT_MAX_DEVIATION", "retime"]

#: [rad/s^2 | m/s^2] per joint when no acceleration limit is given: URDF has none, and this is the
#: default MoveIt's time parameterizations take when joint_limits.yaml gives none.
DEFAULT_ACCELERATION = 1.0
#: [rad | m] joint-space (2-norm) distance a blend may keep from the waypoint it rounds
#: (MoveIt's TOTG path_tolerance default).
DEFAULT_MAX_DEVIATION = 0.1
#: A blend reaches at most this fraction of either segment's length from its corner.
BLEND_FRACTION = 0.2
#: Chords a blend is certified along when the polyline's clearance does not suffice.
BLEND_CHORDS = 4
#: Halvings of a blend that fails its certification before the corner stops.
BLEND_HALVINGS = 6
#: [m] precision of the clearances certified for a path without one and for blend chords.
CLEARANCE_TOL = 5e-4
#: Waypoints closer than this [rad | m] are one; segments this close to parallel are one.
SAME_POINT = 1e-12
SAME_DIRECTION = 1e-12


def retime(
    path,
    robot_or_checker,
    *,
    max_velocity=None,
    max_acceleration=None,
    max_jerk=None,
    velocity_scale: float = 1.0,
    acceleration_scale: float = 1.0,
    max_deviation: float = DEFAULT_MAX_DEVIATION,
) -> Trajectory:
    """Time ``path`` within the joint limits; returns a :class:`Trajectory` from rest to rest.

    ``path``: (K, n_dof) waypoints [rad | m], or a successful :class:`~fieldplan.PlanResult`
    (its certified ``min_clearance`` is then used, not certified again).
    ``robot_or_checker``: a :class:`~fieldplan.CollisionChecker` (corners may be blended, each
    blend certified collision-free; a path not certified free raises
    :class:`UncertifiedPathError`) or a :class:`~fieldplan.RobotModel` (no collision model:
    every corner stops, so the trajectory stays on the path; ``clearance`` is nan).
    ``max_velocity`` [rad/s | m/s], ``max_acceleration`` [.../s^2], ``max_jerk`` [.../s^3]: None
    (velocity: the URDF's ``<limit velocity>``; acceleration: :data:`DEFAULT_ACCELERATION`;
    jerk: no jerk limit), a number for every joint, an (n_dof,) array or a dict joint name ->
    value (joints left out keep the default). A limit of a joint the path moves that is missing,
    zero, negative or NaN raises :class:`KinematicLimitError` naming the joint.
    ``velocity_scale`` / ``acceleration_scale`` in (0, 1] multiply the velocity / acceleration
    limits (MoveIt's ``max_velocity_scaling_factor`` / ``max_acceleration_scaling_factor``).
    ``max_deviation`` [rad | m]: how far a blend may stray from its waypoint; 0 stops at every
    corner. With ``max_jerk`` every corner stops.
    """
    checker = robot_or_checker if hasattr(robot_or_checker, "native_world") else None
    robot = checker.robot if checker is not None else robot_or_checker
    if not hasattr(robot, "actuated_joint_names"):
        raise ParameterError(f"retime needs a CollisionChecker or a RobotModel, got {type(robot_or_checker).__name__}")
    names = robot.actuated_joint_names
    waypoints, clearance = _path(path, len(names))
    vscale = _scale(velocity_scale, "velocity_scale")
    ascale = _scale(acceleration_scale, "acceleration_scale")
    deviation = finite_real(max_deviation, "max_deviation", nonneg=True)
    keep = _kept_waypoints(waypoints)
    Q = waypoints[keep]
    moving = np.any(np.abs(np.diff(Q, axis=0)) > 0.0, axis=0) if len(Q) > 1 else np.zeros(len(names), bool)
    joints = robot.joint
    urdf_velocity = [joints[n].limit.velocity if joints[n].limit is not None else 0.0 for n in names]
    vmax = _limits(max_velocity, urdf_velocity, names, moving, "velocity", "<limit velocity> in the URDF") * vscale
    amax = _limits(max_acceleration, [DEFAULT_ACCELERATION] * len(names), names, moving, "acceleration",
                   "the default") * ascale
    jmax = None if max_jerk is None else _limits(max_jerk, None, names, moving, "jerk", "")
    if checker is not None and not math.isfinite(clearance):
        clearance = _certified_clearance(checker, waypoints)
    if len(Q) == 1:
        coeffs = np.zeros((1, 4, len(names)))
        coeffs[0, 0] = Q[0]
        return Trajectory(names, [0.0, 0.0], coeffs, clearance=clearance, max_velocity=vmax, max_acceleration=amax,
                          max_jerk=jmax, stop_times=[0.0], stop_waypoints=[0], end_position=Q[0],
                          path=BlendedPath(Q, np.zeros(1)))
    d = np.diff(Q, axis=0)
    lengths = np.linalg.norm(d, axis=1)
    u = d / lengths[:, None]
    vs, as_ = _path_limit(vmax, u), _path_limit(amax, u)
    blend = np.zeros(len(Q))  # l at every waypoint (0: stop, and at both ends)
    level = clearance
    if checker is not None and jmax is None and deviation > 0.0 and len(Q) > 2:
        blend, level = _certified_blends(checker, Q, lengths, u, amax, deviation, clearance)
    if jmax is None:
        breaks, coeffs, stops = _blended_pieces(Q, lengths, u, blend, vs, as_, amax)
    else:
        breaks, coeffs, stops = _jerk_pieces(Q, lengths, u, vs, as_, _path_limit(jmax, u))
    stop_times = [breaks[m] for m, _ in stops]
    return Trajectory(names, breaks, coeffs, clearance=min(clearance, level), max_velocity=vmax,
                      max_acceleration=amax, max_jerk=jmax, stop_times=stop_times,
                      stop_waypoints=[int(keep[k]) for _, k in stops], end_position=Q[-1],
                      path=BlendedPath(Q, blend))


# --------------------------------------------------------------------------- inputs


def _path(path, n: int) -> tuple[np.ndarray, float]:
    """The waypoints (K, n) and a certified clearance of them (nan when none is known)."""
    clearance = math.nan
    if hasattr(path, "min_clearance") and hasattr(path, "path"):  # a PlanResult
        if not path.success:
            raise UncertifiedPathError(f"the plan did not succeed ({path.status.name}): its path is not certified")
        clearance, path = float(path.min_clearance), path.path
    try:
        P = np.asarray(path, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"path must be a (K, {n}) array, got {path!r}") from exc
    if P.ndim != 2 or P.shape[1] != n or P.shape[0] < 1:
        raise ShapeError(f"path must have shape (K >= 1, {n}), got {P.shape}")
    if not np.isfinite(P).all():
        k = int(np.argwhere(~np.isfinite(P))[0, 0])
        raise ConfigurationError(f"path waypoint {k} contains NaN or inf")
    return np.ascontiguousarray(P), clearance


def _scale(value, name: str) -> float:
    v = finite_real(value, name, positive=True)
    if v > 1.0:
        raise ParameterError(f"{name} must be in (0, 1] (a fraction of the limits), got {v}")
    return v


def _limits(value, default, names, moving, what: str, origin: str) -> np.ndarray:
    """(n,) limits from ``value`` (None, number, (n,) array, dict name -> value) over ``default``."""
    n = len(names)
    given = np.zeros(n, bool)
    if value is None:
        if default is None:
            raise KinematicLimitError(f"no {what} limit given")
        out = np.array(default, dtype=float)
    elif isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise ConfigurationError(f"max_{what} names unknown joints {unknown}; the joints are {list(names)}")
        out = np.array([math.nan] * n if default is None else default, dtype=float)
        for name, v in value.items():
            i = names.index(name)
            out[i] = _number(v, names[i], what)
            given[i] = True
    else:
        try:
            out = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"max_{what} must be a number, an ({n},) array or a dict joint -> value, "
                             f"got {value!r}") from exc
        given[:] = True
    for i, name in enumerate(names):
        if (given[i] or moving[i]) and not (math.isfinite(out[i]) and out[i] > 0.0):
            source = f"max_{what}" if given[i] else (origin or f"max_{what}")
            raise KinematicLimitError(f"joint {name!r} has {what} limit {out[i]!r} (from {source}); "
                                      f"give a positive max_{what} for it")
    return out


def _number(v, name: str, what: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError) as exc:
        raise KinematicLimitError(f"joint {name!r}: {what} limit must be a number, got {v!r}") from exc


def _certified_clearance(checker, waypoints: np.ndarray) -> float:
    c = path_clearance(checker, waypoints, tol=CLEARANCE_TOL)
    if not c.lower > -math.inf:
        bad = path_is_free(checker, waypoints).first_bad_segment
        where = "waypoint 0" if bad is None else f"segment {bad} (waypoints {bad} -> {bad + 1})"
        raise UncertifiedPathError(f"the path is not certified collision-free at {where}")
    return float(c.lower)


def _kept_waypoints(P: np.ndarray) -> np.ndarray:
    """Indices of the waypoints that shape the path: no repeats, no point inside a straight run."""
    keep = np.concatenate([[0], 1 + np.flatnonzero(np.abs(np.diff(P, axis=0)).max(axis=1) > SAME_POINT)])
    if len(keep) < 3:
        return keep
    d = np.diff(P[keep], axis=0)
    norms = np.linalg.norm(d, axis=1)
    straight = np.einsum("ij,ij->i", d[:-1], d[1:]) >= (1.0 - SAME_DIRECTION) * norms[:-1] * norms[1:]
    return np.delete(keep, 1 + np.flatnonzero(straight))


def _path_limit(limits: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(S,) the scalar limit ``min_i limits_i / |u_i|`` of each segment direction ``u`` (S, n)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.min(np.where(np.abs(u) > 0.0, limits / np.abs(u), math.inf), axis=1)


# --------------------------------------------------------------------------- blends


def _certified_blends(checker, Q, lengths, u, amax, deviation, clearance) -> tuple[np.ndarray, float]:
    """Blend sizes l (K,) that are certified free, and the least level certified on them."""
    rates = motion_bounds(checker, "all").pair_rates  # (P, n)
    world = checker.native_world()
    floor = checker.padding + CONTACT_TOL
    du = u[1:] - u[:-1]  # (K - 2, n)
    # E = rate * l: the motion bound of the blend's deviation e = l |du| / 4
    rate = (np.abs(du) @ rates.T).max(axis=1) / 4.0 if rates.size else np.zeros(len(du))
    size = np.minimum(np.minimum(lengths[:-1], lengths[1:]) * BLEND_FRACTION,
                      4.0 * deviation / np.linalg.norm(du, axis=1))
    blend = np.zeros(len(Q))
    level = math.inf
    # a blend the polyline's clearance does not cover is certified at half of it above the floor, else at the floor
    targets = (floor + 0.5 * (clearance - floor), floor) if clearance > floor else (floor,)
    for k in range(1, len(Q) - 1):
        r, reach = float(rate[k - 1]), float(size[k - 1])
        for _ in range(BLEND_HALVINGS + 1):
            if clearance - r * reach > floor:
                level = min(level, clearance - r * reach)
                blend[k] = reach
                break
            points = _blend_points(Q[k], u[k - 1], u[k], reach, BLEND_CHORDS)
            target = next((t for t in targets if _chords_free(world, points, t - CONTACT_TOL + r * reach / BLEND_CHORDS**2)),
                          None)
            if target is not None:
                level = min(level, target)
                blend[k] = reach
                break
            reach *= 0.5
    return blend, level


def _chords_free(world, points: np.ndarray, padding: float) -> bool:
    """Every chord between consecutive ``points`` certified free at ``padding``."""
    scope = native_scope("all")
    for a, b in zip(points[:-1], points[1:]):
        free, *_ = world.segment(a, b, scope, padding, DEFAULT_MAX_SAMPLES)
        if not free:
            return False
    return True


def _blend_points(q, u_in, u_out, size, m: int) -> np.ndarray:
    """(m + 1, n) points of the blend at ``q`` at ``sigma = j / m``."""
    s = np.arange(m + 1)[:, None] / m
    return (q - size * u_in) + 2.0 * s * size * u_in + s * s * size * (u_out - u_in)


# --------------------------------------------------------------------------- pieces


def _junction_speeds(straight, caps, as_) -> list[float]:
    """Path speed at every waypoint (its blend's speed; 0 at stops): forward, then backward pass."""
    w = caps.tolist()
    reach = (2.0 * as_ * straight).tolist()
    w[0] = w[-1] = 0.0
    for k in range(len(reach)):
        w[k + 1] = min(w[k + 1], math.sqrt(w[k] * w[k] + reach[k]))
    for k in range(len(reach) - 1, -1, -1):
        w[k] = min(w[k], math.sqrt(w[k + 1] * w[k + 1] + reach[k]))
    return w


def _blended_pieces(Q, lengths, u, blend, vs, as_, amax):
    """Breaks (M + 1,), coefficients (M, 4, n) of the trajectory with blends ``blend`` (0: stop), and the
    stops as (piece index, waypoint index).

    Segment ``k`` holds four slots: the blend at its first waypoint, then the straight part's
    acceleration, cruise and deceleration; slots of zero duration are dropped.
    """
    S, n = u.shape
    caps = np.zeros(S + 1)
    if S > 1:
        du = np.abs(u[1:] - u[:-1])
        with np.errstate(divide="ignore", invalid="ignore"):
            turn = np.where(du > 0.0, np.sqrt(2.0 * blend[1:-1, None] * amax / du), math.inf).min(axis=1)
        caps[1:-1] = np.where(blend[1:-1] > 0.0, np.minimum(np.minimum(vs[:-1], vs[1:]), turn), 0.0)
    straight = lengths - blend[:-1] - blend[1:]
    w = np.array(_junction_speeds(straight, caps, as_))
    w0, w1 = w[:-1], w[1:]
    peak = np.maximum(np.minimum(vs, np.sqrt(as_ * straight + 0.5 * (w0 * w0 + w1 * w1))), np.maximum(w0, w1))
    d1 = (peak * peak - w0 * w0) / (2.0 * as_)
    d3 = (peak * peak - w1 * w1) / (2.0 * as_)
    d2 = np.maximum(straight - d1 - d3, 0.0)
    l0 = blend[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_blend = np.where((l0 > 0.0) & (w0 > 0.0), 2.0 * l0 / w0, 0.0)
        t_cruise = np.where(peak > 0.0, d2 / peak, 0.0)
        bend = np.where((l0 > 0.0)[:, None], w0[:, None] ** 2 / (4.0 * np.where(l0 > 0.0, l0, 1.0))[:, None], 0.0)
    durations = np.stack([t_blend, (peak - w0) / as_, t_cruise, (peak - w1) / as_], axis=1)  # (S, 4)
    u_in = np.vstack([u[:1], u[:-1]])
    start = Q[:-1] + l0[:, None] * u
    c = np.zeros((S, 4, 4, n))
    c[:, 0, 0] = Q[:-1] - l0[:, None] * u_in
    c[:, 0, 1] = w0[:, None] * u_in
    c[:, 0, 2] = bend * (u - u_in)
    c[:, 1, 0] = start
    c[:, 1, 1] = w0[:, None] * u
    c[:, 1, 2] = 0.5 * as_[:, None] * u
    c[:, 2, 0] = start + d1[:, None] * u
    c[:, 2, 1] = peak[:, None] * u
    c[:, 3, 0] = start + (d1 + d2)[:, None] * u
    c[:, 3, 1] = peak[:, None] * u
    c[:, 3, 2] = -0.5 * as_[:, None] * u
    kept = durations > 0.0
    first = np.concatenate([[0], np.cumsum(kept.sum(axis=1))])  # index of segment k's first piece
    stops = [(int(first[k]), k) for k in np.flatnonzero(w == 0.0)]
    breaks = np.concatenate([[0.0], np.cumsum(durations[kept])])
    return breaks, c[kept], stops


def _jerk_pieces(Q, lengths, u, vs, as_, js):
    """As :func:`_blended_pieces`, stopping at every waypoint, each segment the time-optimal
    rest-to-rest jerk-limited profile."""
    pieces: list[tuple] = []
    stops = []
    for k in range(len(lengths)):
        stops.append((len(pieces), k))
        s = v = a = 0.0
        for duration, jerk in _scurve(lengths[k], vs[k], as_[k], js[k]):
            pieces.append((duration, Q[k] + s * u[k], v * u[k], 0.5 * a * u[k], jerk / 6.0 * u[k]))
            s += duration * (v + duration * (0.5 * a + duration * jerk / 6.0))
            v += duration * (a + 0.5 * duration * jerk)
            a += duration * jerk
    stops.append((len(pieces), len(Q) - 1))
    durations = np.array([p[0] for p in pieces])
    return np.concatenate([[0.0], np.cumsum(durations)]), np.array([np.stack(p[1:]) for p in pieces]), stops


def _scurve(L, v_max, a_max, j_max):
    """(duration, jerk) phases of the time-optimal rest-to-rest motion over L within the limits."""

    def ramps(v):  # jerk time and constant-acceleration time to reach speed v from rest
        if v * j_max >= a_max * a_max:
            return a_max / j_max, v / a_max - a_max / j_max
        return math.sqrt(v / j_max), 0.0

    tj, ta = ramps(v_max)
    if v_max * (2.0 * tj + ta) <= L:  # reaches v_max: cruise between the two ramps
        v, cruise = v_max, (L - v_max * (2.0 * tj + ta)) / v_max
    else:
        r = a_max / j_max
        v = 0.5 * a_max * (-r + math.sqrt(r * r + 4.0 * L / a_max))
        if v * j_max < a_max * a_max:
            v = (L * L * j_max / 4.0) ** (1.0 / 3.0)
        cruise = 0.0
    tj, ta = ramps(v)
    phases = [(tj, j_max), (ta, 0.0), (tj, -j_max), (cruise, 0.0), (tj, -j_max), (ta, 0.0), (tj, j_max)]
    return [p for p in phases if p[0] > 0.0]
