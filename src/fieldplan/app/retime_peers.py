"""Retiming peers and checks, for tests and benchmarks: toppra on the same path, dense samples.

:func:`toppra_duration` times a :class:`~fieldplan.planning.blended_path.BlendedPath`
with ``toppra`` (reachability analysis, Pham & Pham 2018) under the same joint
velocity and acceleration limits. "The same path" is meant exactly: toppra
gets the blended curve itself (lines and parabolic blends, evaluated with their
derivatives), and since a trajectory must stop at an unblended corner (its
direction jumps there), the path is cut at those corners and every piece is
timed from rest to rest, as :func:`fieldplan.retime` times it.
:func:`dense_trajectory_samples` samples a trajectory in time so closely that no
joint turns more than ``joint_step`` and no point of a link moves more than
``link_step`` between samples (fieldplan's motion bound), for a dense coal re-check.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import require
from ..planning.blended_path import BlendedPath
from ..planning.motion import motion_bounds
from ..planning.trajectory import Trajectory

#: Gridpoints toppra gets on each blend and line at least (two alone leave it no speed between them).
MIN_GRID = 20


def toppra_duration(path: BlendedPath, max_velocity, max_acceleration, *, grid_step: float = 0.01) -> float:
    """toppra's duration [s] of ``path`` within ``max_velocity`` / ``max_acceleration`` (n_dof,),
    stopping at unblended corners; gridpoints every ``grid_step`` of the path parameter at most,
    and at every joint of a blend and a line."""
    ta = require("toppra", "test")
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    v = np.asarray(max_velocity, float)
    a = np.asarray(max_acceleration, float)
    constraints = [constraint.JointVelocityConstraint(np.c_[-v, v]),
                   constraint.JointAccelerationConstraint(np.c_[-a, a])]
    stops = [float(path.breaks[p]) for p in range(1, path.kinds.size)
             if path.kinds[p] == 0 and path.kinds[p - 1] == 0]  # a straight part after one: a corner
    ends = [0.0, *stops, path.length]
    total = 0.0
    for lo, hi in zip(ends[:-1], ends[1:]):
        inner = [float(b) for b in path.breaks if lo < b < hi]
        knots = np.array([lo, *inner, hi])
        grid = np.unique(np.concatenate([np.linspace(x0, x1, max(MIN_GRID, math.ceil((x1 - x0) / grid_step) + 1))
                                         for x0, x1 in zip(knots[:-1], knots[1:])]))
        instance = algo.TOPPRA(constraints, _Section(ta, path, lo, hi), gridpoints=grid,
                               parametrizer="ParametrizeConstAccel")
        timed = instance.compute_trajectory(0.0, 0.0)
        if timed is None:
            raise RuntimeError(f"toppra found no parameterization of the path section [{lo}, {hi}]")
        total += float(timed.duration)
    return total


def _Section(ta, path: BlendedPath, lo: float, hi: float):
    """The part ``[lo, hi]`` of ``path`` as a toppra geometric path."""

    class Section(ta.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            scalar = np.isscalar(s)
            out = path.evaluate(np.atleast_1d(np.asarray(s, float)), order)
            # the section's own side at its end (the first derivative jumps at a corner)
            if order > 0:
                at_hi = np.atleast_1d(np.asarray(s, float)) >= hi
                if at_hi.any():
                    out[at_hi] = path.evaluate(np.full(int(at_hi.sum()), hi - 1e-12 * max(1.0, hi - lo)), order)
            return out[0] if scalar else out

        @property
        def dof(self):
            return path.waypoints.shape[1]

        @property
        def path_interval(self):
            return np.array([lo, hi])

    return Section()


def dense_trajectory_samples(checker, trajectory: Trajectory, *, joint_step: float = 1e-3,
                             link_step: float = 1e-3) -> np.ndarray:
    """(S, n_dof) positions of ``trajectory`` at times so close that between two of them no joint
    moves more than ``joint_step`` [rad | m] and no link point more than ``link_step`` [m]
    (the per-piece speed bound ``|c1| + 2 |c2| T + 3 |c3| T^2`` times the motion bound)."""
    rates = motion_bounds(checker).link_rates  # (n_dof, n_links)
    times = [np.zeros(1)]
    for m in range(trajectory.coefficients.shape[0]):
        t0, t1 = trajectory.breaks[m], trajectory.breaks[m + 1]
        T = t1 - t0
        c = np.abs(trajectory.coefficients[m])
        speed = c[1] + 2.0 * c[2] * T + 3.0 * c[3] * T * T
        reach = max(float(speed.max()) / joint_step, float((rates.T @ speed).max()) / link_step)
        n = max(1, math.ceil(T * reach))
        times.append(t0 + T * np.arange(1, n + 1) / n)
    return trajectory.sample(np.concatenate(times)).positions
