"""Timed joint trajectories: piecewise polynomials in time, sampled, saved and exported.

A :class:`Trajectory` is a sequence of pieces; piece ``m`` holds on
``[breaks[m], breaks[m + 1]]`` and is the cubic ``q(t) = c0 + c1 tau + c2 tau^2 +
c3 tau^3`` in ``tau = t - breaks[m]`` (``coefficients[m]`` is ``(c0, c1, c2, c3)``,
each (n_dof,)). :func:`fieldplan.retime` makes them: pieces of constant
acceleration (``c3 = 0``) or, with a jerk limit, of constant jerk. Positions
and velocities are continuous; accelerations jump where pieces meet (not with a
jerk limit). Before 0 the trajectory rests at its first position, after
``duration`` at its last.

Files: ``.json`` and ``.npz`` keep the pieces exactly (:meth:`Trajectory.save`,
:meth:`Trajectory.load`); ``.csv`` writes one row per time (the breaks, or
samples at ``rate_hz``) for spreadsheets. :meth:`Trajectory.to_joint_trajectory`
gives the dict of a ROS ``trajectory_msgs/JointTrajectory``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .._arrays import readonly, readonly_copy
from .._checks import finite_real
from ..errors import MissingFileError, ParameterError, ShapeError
from .blended_path import BlendedPath

__all__ = ["Trajectory", "TrajectoryPoints"]

#: ``format`` field of a saved trajectory (JSON and npz).
FILE_FORMAT = "fieldplan.trajectory"
FILE_VERSION = 1


class TrajectoryPoints(NamedTuple):
    """States of a trajectory at ``times`` (T,) [s]: ``positions``, ``velocities``,
    ``accelerations``, each ``times.shape + (n_dof,)`` [rad, rad/s, rad/s^2 | m ...]."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


class Trajectory:
    """A timed joint-space trajectory (see the module docstring).

    ``joint_names``: the actuated joints, in the order of every array's last
    axis. ``breaks`` (M + 1,) [s], increasing from 0; ``coefficients`` (M, 4,
    n_dof). ``clearance`` [m]: a certified lower bound of the least signed
    distance along the executed curve (``nan`` when it was not certified).
    ``max_velocity`` / ``max_acceleration`` / ``max_jerk`` (n_dof,) or None:
    the limits it was timed for. ``stop_times`` (S,) [s] and ``stop_waypoints``
    (S,) int: it rests exactly at waypoint ``stop_waypoints[j]`` of its path at
    ``stop_times[j]`` (the first and last waypoints, and every corner it does not blend). ``end_position`` (n_dof,): where it rests from
    ``duration`` on (the path's last waypoint, exactly; by default where the last piece ends).
    ``path``: the :class:`~fieldplan.planning.blended_path.BlendedPath` it follows (None: not known).
    """

    def __init__(self, joint_names, breaks, coefficients, *, clearance: float = math.nan,
                 max_velocity=None, max_acceleration=None, max_jerk=None,
                 stop_times=None, stop_waypoints=None, end_position=None,
                 path: BlendedPath | None = None):
        self.joint_names = tuple(str(n) for n in joint_names)
        n = len(self.joint_names)
        b = np.asarray(breaks, dtype=float)
        c = np.asarray(coefficients, dtype=float)
        if b.ndim != 1 or b.size < 1 or c.shape != (b.size - 1, 4, n):
            raise ShapeError(f"breaks (M + 1,) and coefficients (M, 4, {n}) expected, got {b.shape} and {c.shape}")
        if not (np.isfinite(b).all() and np.isfinite(c).all()):
            raise ParameterError("trajectory breaks and coefficients must be finite")
        if b[0] != 0.0 or np.any(np.diff(b) < 0.0):
            raise ParameterError("trajectory breaks must start at 0 and never decrease")
        if c.shape[0] == 0:
            raise ShapeError("a trajectory needs at least one piece")
        self.breaks = readonly_copy(b)
        self.coefficients = readonly_copy(c)
        self.clearance = float(clearance)
        self.max_velocity = None if max_velocity is None else readonly_copy(max_velocity)
        self.max_acceleration = None if max_acceleration is None else readonly_copy(max_acceleration)
        self.max_jerk = None if max_jerk is None else readonly_copy(max_jerk)
        self.stop_times = readonly_copy(np.zeros(0) if stop_times is None else stop_times)
        self.stop_waypoints = readonly(np.array(np.zeros(0, int) if stop_waypoints is None else stop_waypoints,
                                                dtype=np.int64))
        if self.stop_times.shape != self.stop_waypoints.shape or self.stop_times.ndim != 1:
            raise ShapeError(f"stop_times and stop_waypoints must be (S,) alike, got {self.stop_times.shape} "
                             f"and {self.stop_waypoints.shape}")
        self.path = path
        end = _evaluate(c[-1:], np.array([b[-1] - b[-2]]))[0][0] if end_position is None else end_position
        self.end_position = readonly_copy(end)
        if self.end_position.shape != (n,):
            raise ShapeError(f"end_position must have shape ({n},), got {self.end_position.shape}")

    # ------------------------------------------------------------------ states

    @property
    def n_dof(self) -> int:
        return len(self.joint_names)

    @property
    def duration(self) -> float:
        """[s] from the first state to the last."""
        return float(self.breaks[-1])

    @property
    def times(self) -> np.ndarray:
        """(M + 1,) [s]: where pieces meet (the knots)."""
        return self.breaks

    @property
    def positions(self) -> np.ndarray:
        """(M + 1, n_dof) at :attr:`times`."""
        return self.sample(self.breaks).positions

    @property
    def velocities(self) -> np.ndarray:
        """(M + 1, n_dof) at :attr:`times`."""
        return self.sample(self.breaks).velocities

    @property
    def accelerations(self) -> np.ndarray:
        """(M + 1, n_dof) at :attr:`times`: the acceleration of the piece that starts there (the
        last: of the piece that ends there)."""
        return self.sample(self.breaks).accelerations

    def sample(self, t) -> TrajectoryPoints:
        """States at times ``t`` (any shape) [s]; outside ``[0, duration]`` the trajectory rests at its ends."""
        t = np.asarray(t, dtype=float)
        if not np.isfinite(t).all():
            raise ParameterError("sample times must be finite")
        flat = t.reshape(-1)
        m = np.clip(np.searchsorted(self.breaks, flat, side="right") - 1, 0, self.coefficients.shape[0] - 1)
        tau = np.clip(flat, 0.0, self.duration) - self.breaks[m]
        p, v, a = _evaluate(self.coefficients[m], tau)
        after = flat >= self.duration
        if after.any():
            p[after] = self.end_position
            v[after] = 0.0
            a[after] = 0.0
        before = flat < 0.0
        v[before] = 0.0
        a[before] = 0.0
        shape = t.shape + (self.n_dof,)
        return TrajectoryPoints(t, p.reshape(shape), v.reshape(shape), a.reshape(shape))

    def sample_uniform(self, rate_hz: float) -> TrajectoryPoints:
        """States every ``1 / rate_hz`` s from 0, and at :attr:`duration` (the last, closer, step)."""
        rate = finite_real(rate_hz, "rate_hz", positive=True)
        n = math.floor(self.duration * rate + 1e-9)
        t = np.arange(n + 1) / rate
        if t[-1] < self.duration:
            t = np.append(t, self.duration)
        return self.sample(t)

    # ------------------------------------------------------------------ export

    def to_joint_trajectory(self, rate_hz: float | None = None) -> dict:
        """A ``trajectory_msgs/JointTrajectory``-shaped dict: ``joint_names`` and ``points``, each with
        ``positions``, ``velocities``, ``accelerations`` and ``time_from_start`` ``{sec, nanosec}``.

        Points at the knots (``rate_hz=None``; the pieces are the cubic Hermite curves between the
        knots' positions and velocities, as a controller's spline interpolation rebuilds them) or
        every ``1 / rate_hz`` s.
        """
        pts = self.sample(self.breaks) if rate_hz is None else self.sample_uniform(rate_hz)
        points = []
        for t, p, v, a in zip(pts.times, pts.positions, pts.velocities, pts.accelerations):
            ns = round(float(t) * 1e9)
            points.append({"positions": p.tolist(), "velocities": v.tolist(), "accelerations": a.tolist(),
                           "time_from_start": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}})
        return {"joint_names": list(self.joint_names), "points": points}

    def _fields(self) -> dict:
        out: dict = {"format": FILE_FORMAT, "version": FILE_VERSION, "joint_names": list(self.joint_names),
                     "breaks": self.breaks, "coefficients": self.coefficients, "clearance": self.clearance,
                     "stop_times": self.stop_times, "stop_waypoints": self.stop_waypoints,
                     "end_position": self.end_position}
        if self.path is not None:
            out["path_waypoints"] = self.path.waypoints
            out["path_blends"] = self.path.blends
        for name in ("max_velocity", "max_acceleration", "max_jerk"):
            value = getattr(self, name)
            if value is not None:
                out[name] = value
        return out

    def save(self, path: str | os.PathLike, *, rate_hz: float | None = None) -> Path:
        """Write to ``path`` by its suffix: ``.json`` or ``.npz`` (exact, :meth:`load` reads them back),
        ``.csv`` (a header ``t, q[name]..., v[name]..., a[name]...`` and one row per knot, or per
        sample at ``rate_hz``). Returns the path."""
        path = Path(path)
        kind = path.suffix.lower()
        if kind == ".json":
            doc = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in self._fields().items()}
            if math.isnan(self.clearance):
                doc["clearance"] = None
            path.write_text(json.dumps(doc, indent=1))
        elif kind == ".npz":
            fields = self._fields()
            fields["joint_names"] = np.array(fields["joint_names"], dtype=str)
            with path.open("wb") as fh:
                np.savez(fh, **fields)
        elif kind == ".csv":
            pts = self.sample(self.breaks) if rate_hz is None else self.sample_uniform(rate_hz)
            header = ["t"] + [f"{k}[{n}]" for k in ("q", "v", "a") for n in self.joint_names]
            rows = np.column_stack([pts.times, pts.positions, pts.velocities, pts.accelerations])
            lines = [",".join(header)] + [",".join(repr(float(x)) for x in row) for row in rows]
            path.write_text("\n".join(lines) + "\n")
        else:
            raise ParameterError(f"trajectory file {str(path)!r}: suffix must be .json, .npz or .csv")
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory :meth:`save` wrote as ``.json`` or ``.npz``."""
        path = Path(path)
        if not path.is_file():
            raise MissingFileError(f"trajectory file not found: {path}")
        kind = path.suffix.lower()
        if kind == ".json":
            try:
                doc = json.loads(path.read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ParameterError(f"{path}: not a JSON trajectory ({exc})") from exc
        elif kind == ".npz":
            with np.load(path, allow_pickle=False) as data:
                doc = {k: data[k] for k in data.files}
            doc = {k: (v.item() if v.ndim == 0 else v) for k, v in doc.items()}
        else:
            raise ParameterError(f"trajectory file {str(path)!r}: load reads .json or .npz")
        if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
            raise ParameterError(f"{path}: not a fieldplan trajectory (format field {FILE_FORMAT!r} missing)")
        if int(doc.get("version", -1)) != FILE_VERSION:
            raise ParameterError(f"{path}: trajectory file version {doc.get('version')!r}, this fieldplan reads "
                                 f"{FILE_VERSION}")
        missing = [k for k in ("joint_names", "breaks", "coefficients") if k not in doc]
        if missing:
            raise ParameterError(f"{path}: trajectory file lacks {missing}")
        clearance = doc.get("clearance")
        path_ = BlendedPath(doc["path_waypoints"], doc["path_blends"]) if "path_waypoints" in doc else None
        return cls(list(doc["joint_names"]), doc["breaks"], doc["coefficients"],
                   clearance=math.nan if clearance is None else float(clearance),
                   max_velocity=doc.get("max_velocity"), max_acceleration=doc.get("max_acceleration"),
                   max_jerk=doc.get("max_jerk"), stop_times=doc.get("stop_times"), stop_waypoints=doc.get("stop_waypoints"),
                   end_position=doc.get("end_position"), path=path_)

    def __repr__(self) -> str:
        return (f"Trajectory({self.n_dof} joints, {self.coefficients.shape[0]} pieces, duration {self.duration:.4g} s, "
                f"clearance {self.clearance:.4g} m)")


def _evaluate(c: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities, accelerations (T, n) of pieces ``c`` (T, 4, n) at ``tau`` (T,)."""
    t = tau[:, None]
    c0, c1, c2, c3 = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    p = c0 + t * (c1 + t * (c2 + t * c3))
    v = c1 + t * (2.0 * c2 + t * (3.0 * c3))
    a = 2.0 * c2 + t * (6.0 * c3)
    return p, v, a
