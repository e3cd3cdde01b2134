"""Seeded random crossings of the bundled arm's pick motion, and their independent judgement.

The drawing rule (written before the controller was tuned; seeds 0 to 9 were used while tuning,
the published figures use seeds the tuning never saw). Crossing ``i`` of seed ``seed`` draws from
``numpy.random.default_rng((seed, i))``, in this order:

- a ball of radius U(0.05, 0.08) m;
- a speed U(0.2, 1.0) m/s; the ball declares ``max_speed`` 1.0 m/s and ``max_acceleration``
  1.0 m/s^2 (:data:`DECLARED_SPEED`, :data:`DECLARED_ACCELERATION`);
- an aim point: the tcp at ``START + s (GOAL - START)``, s ~ U(0, 1) (the start-to-goal motion,
  taken as the straight joint motion);
- a direction: azimuth U(0, 2 pi), elevation U(-30, 30) degrees;
- an arrival time U(1.0, 2.5) s: the ball's centre passes the aim point then, moving on a straight
  line at constant speed for the whole run (it keeps its line; it never stops).

A run lasts 8 s at 500 Hz. A draw is *fair* when coal finds the arm held at the start, and the arm
held at the goal, clear of the ball over the whole run; an unfair draw is replaced by the next draw
of the same generator (and counted). :func:`judge` re-checks a closed-loop run with coal at every
tick and sub-tick (every 1 mm / 1 mrad) against the ball's true trajectory. Requires the ``test``
extra (pinocchio and coal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.scene import Sphere
from .peers import CoalPeer, dense_trajectory_clearance
from .scenarios import GOAL, START, MovingObstacle, Scenario, ScenarioRun, demo_checker

__all__ = ["DECLARED_ACCELERATION", "DECLARED_SPEED", "Crossing", "Judgement", "held_clearance", "judge",
           "random_crossings"]

#: [m/s] and [m/s^2]: the bounds every crossing ball declares.
DECLARED_SPEED = 1.0
DECLARED_ACCELERATION = 1.0
DURATION = 8.0  # [s]
DT = 0.002  # [s] 500 Hz


@dataclass(frozen=True)
class Crossing:
    """One fair draw: its scenario, the seed and index it came from, and the unfair draws before it."""

    scenario: Scenario
    seed: int
    index: int
    redrawn: int


@dataclass(frozen=True)
class Judgement:
    """coal's verdict on a run: ``contact`` (some sample at or below 0 m), the least separation
    [m] between the arm and the moving obstacles, ``reached``, ``time_to_goal`` [s] (inf: never)
    and ``evading`` [s] (ticks spent ``EVADING``)."""

    contact: bool
    min_separation: float
    reached: bool
    time_to_goal: float
    evading: float


def _peer(scenario: Scenario) -> CoalPeer:
    """coal's view of the arm and the moving obstacles alone (the table left out)."""
    checker = demo_checker(scenario.obstacles)
    checker.scene.remove("table")
    return CoalPeer(checker, scope="world")


def held_clearance(peer: CoalPeer, q, scenario: Scenario, *, step: float = 1e-3) -> float:
    """[m] the least distance coal finds between the arm held at ``q`` and the obstacles along their
    true trajectories over the whole scenario: from each sample the next is taken after the
    obstacles moved at most max(distance, ``step``) (distance is 1-Lipschitz in their motion)."""
    speed = max((float(np.linalg.norm(ob.velocity)) for ob in scenario.obstacles), default=0.0)
    q_pin = peer.configuration(np.asarray(q, dtype=float))
    pose = np.eye(4)
    t, best = 0.0, np.inf
    while True:
        for ob in scenario.obstacles:
            pose[:3, 3] = ob.position(t)
            peer.move(ob.name, pose)
        d = peer.min_distance(q_pin)[0]
        best = min(best, d)
        if t >= scenario.duration or speed == 0.0:
            return best
        t = min(scenario.duration, t + max(d, step) / speed)


def _draw(rng: np.random.Generator, checker) -> Scenario:
    radius = rng.uniform(0.05, 0.08)
    speed = rng.uniform(0.2, 1.0)
    s = rng.uniform(0.0, 1.0)
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    elevation = np.radians(rng.uniform(-30.0, 30.0))
    arrival = rng.uniform(1.0, 2.5)
    q = np.asarray(START) + s * (np.asarray(GOAL) - np.asarray(START))
    aim = np.asarray(checker.kinematics.fk(q))[checker.kinematics.link_indices("tcp")[0]][:3, 3]
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                          np.sin(elevation)])
    velocity = speed * direction
    ball = MovingObstacle("ball", Sphere(radius), tuple(aim - arrival * velocity), tuple(velocity),
                          max_speed=DECLARED_SPEED, max_acceleration=DECLARED_ACCELERATION)
    return Scenario(f"crossing r {radius:.3f} m, {speed:.2f} m/s, at {arrival:.2f} s",
                    f"a ball crossing the pick motion at s = {s:.2f}, keeping its line", (ball,),
                    duration=DURATION, dt=DT)


def random_crossings(seed: int, count: int) -> list[Crossing]:
    """``count`` fair crossings drawn by the rule of the module docstring."""
    checker = demo_checker()
    out = []
    for i in range(count):
        rng = np.random.default_rng((seed, i))
        redrawn = 0
        while True:
            scenario = _draw(rng, checker)
            peer = _peer(scenario)
            if held_clearance(peer, START, scenario) > 0.0 and held_clearance(peer, GOAL, scenario) > 0.0:
                break
            redrawn += 1
        out.append(Crossing(scenario, seed, i, redrawn))
    return out


def judge(run: ScenarioRun) -> Judgement:
    """coal's dense re-check of ``run`` against the obstacles' true trajectories."""
    dense = dense_trajectory_clearance(_peer(run.scenario), run)
    return Judgement(bool((dense <= 0.0).any()), float(dense.min()), run.reached, run.time_to_goal,
                     run.evading_time())
