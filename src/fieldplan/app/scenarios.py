"""Moving-obstacle scenarios for the reactive controller, on the bundled arm.

Each :class:`Scenario` is a start, a goal (joint configuration or
:class:`~fieldplan.Pose`) and obstacles on straight, constant-speed
trajectories (:class:`MovingObstacle`). :func:`run_scenario` closes the loop
at a fixed control rate: every tick the scene's obstacles are moved to where
their trajectories are, the controller steps, and the arm is taken to follow
the command exactly. The tests and ``benchmarks/reactive.py`` re-check the
result densely against the true trajectories with coal
(:func:`fieldplan.app.peers.dense_trajectory_clearance`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..geometry.scene import Box, Capsule, PointCloud, Scene, Shape, Sphere
from ..planning.poses import Pose
from ..planning.reactive import ReactiveController, ReactiveStatus

__all__ = ["MovingObstacle", "Scenario", "ScenarioRun", "demo_checker", "run_scenario", "scenarios"]

#: The bundled arm's start (the demo's, gripper 10 cm above the table at y = +0.28) and a goal
#: the same shape turned to y = -0.28: a pick motion across the table.
START = (0.4709, 1.0543, 0.0, 1.1658, 0.0, 0.9215, 0.0)
GOAL = (-0.4709, 1.0543, 0.0, 1.1658, 0.0, 0.9215, 0.0)


@dataclass(frozen=True)
class MovingObstacle:
    """``shape`` starting at ``start`` (3,) [m], moving at ``velocity`` (3,) [m/s] from ``t_start``
    and resting from ``t_stop`` [s] on where constant speed would have taken it by ``t_stop``;
    it starts and stops at its ``max_acceleration`` [m/s^2] (declared; default none: at once),
    centred on those times. It declares ``max_speed`` [m/s] (default its speed). ``sensed``: a
    :class:`~fieldplan.PointCloud` handed to the scene every tick as a new cloud (``Scene.replace``,
    its points where they are then), as a sensor gives it: the controller knows no velocity."""

    name: str
    shape: Shape
    start: tuple[float, float, float]
    velocity: tuple[float, float, float]
    t_start: float = 0.0
    t_stop: float = np.inf
    max_speed: float | None = None
    max_acceleration: float | None = None
    sensed: bool = False

    def __post_init__(self):
        if self.sensed and not isinstance(self.shape, PointCloud):
            raise ParameterError(f"obstacle {self.name!r}: only a PointCloud can be sensed, got a "
                                 f"{type(self.shape).__name__}")

    def position(self, t: float) -> np.ndarray:
        """(3,) position [m] at time t [s]."""
        return np.asarray(self.start, dtype=float) + self._travel(t) * np.asarray(self.velocity, dtype=float)

    def _travel(self, t: float) -> float:
        """[s] the time at constant speed the obstacle's displacement at t is worth."""
        speed = float(np.linalg.norm(self.velocity))
        a = self.max_acceleration
        ramp = 0.0 if a is None or speed == 0.0 else speed / a  # [s] to reach or leave its speed
        def ramped(t: float, edge: float) -> float:  # the constant-speed time past `edge`, ramped
            x = t - (edge - 0.5 * ramp)
            if x <= 0.0:
                return 0.0
            if x >= ramp:
                return x - 0.5 * ramp
            return 0.5 * x * x / ramp
        return ramped(t, self.t_start) - ramped(t, self.t_stop)

    @property
    def declared_speed(self) -> float:
        return float(np.linalg.norm(self.velocity)) if self.max_speed is None else self.max_speed


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    obstacles: tuple[MovingObstacle, ...]
    goal: object = GOAL  # joint configuration or Pose
    start: tuple[float, ...] = START
    duration: float = 8.0  # [s]
    dt: float = 0.005  # [s] control period


@dataclass
class ScenarioRun:
    """The closed loop of one scenario: ``times`` (T,), configurations ``Q`` (T, n_dof), obstacle
    ``positions`` name -> (T, 3), the ticks' statuses, certified clearances and certified horizons
    [s] (T - 1,), separation monitoring's ``separations`` and ``protective_distances`` [m] (T - 1,;
    ``ReactiveStep.separation``, ``.protective_distance``), and the clock [s] of a
    :class:`~fieldplan.Trajectory` goal after each tick (T - 1,; 0 for other goals)."""

    scenario: Scenario
    times: np.ndarray
    Q: np.ndarray
    positions: dict[str, np.ndarray]
    statuses: list[ReactiveStatus] = field(default_factory=list)
    clearances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    horizons: np.ndarray = field(default_factory=lambda: np.zeros(0))
    separations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    protective_distances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    latencies: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s] per step() call
    trajectory_times: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def reached(self) -> bool:
        return bool(self.statuses) and self.statuses[-1] is ReactiveStatus.REACHED

    @property
    def time_to_goal(self) -> float:
        """[s] of the first tick at the goal (inf: never)."""
        for t, s in zip(self.times, self.statuses):
            if s is ReactiveStatus.REACHED:
                return float(t)
        return float("inf")

    def blocked_ticks(self) -> int:
        return sum(s is ReactiveStatus.BLOCKED for s in self.statuses)

    def evading_time(self) -> float:
        """[s] spent executing a backup (``EVADING``)."""
        return sum(s is ReactiveStatus.EVADING for s in self.statuses) * self.scenario.dt


def demo_checker(obstacles=(), **checker_kw):
    """A checker for the bundled arm over the demo's table, with ``obstacles`` added at their starts."""
    from ..collision.checker import CollisionChecker
    from ..data import demo_srdf_path, demo_urdf_path

    scene = Scene()
    scene.add("table", Box((0.80, 1.40, 0.04)), position=(0.65, 0.0, -0.02))
    for ob in obstacles:
        scene.add(ob.name, ob.shape, position=tuple(ob.position(0.0)), max_speed=ob.declared_speed,
                  max_acceleration=ob.max_acceleration)
    return CollisionChecker(demo_urdf_path(), srdf=demo_srdf_path(), scene=scene, **checker_kw)


def person_cloud(radius: float = 0.18, height: float = 1.6, spacing: float = 0.1,
                 point_radius: float = 0.05) -> PointCloud:
    """What a depth sensor sees of a person standing at the origin: points every ``spacing`` [m]
    (rings of them from 0.1 m up to ``height``) on a vertical cylinder of ``radius`` [m] about the
    z axis, each a sphere of ``point_radius`` [m] (neighbours overlap: no gap a link fits through)."""
    rings = np.arange(0.1, height + 1e-9, spacing)
    around = max(3, int(np.ceil(2 * np.pi * radius / spacing)))
    a = 2 * np.pi * np.arange(around) / around
    pts = [(radius * np.cos(t), radius * np.sin(t), z) for z in rings for t in a]
    return PointCloud(np.array(pts), point_radius)


def scenarios() -> list[Scenario]:
    """The scenario suite: a sphere crossing the pick motion at 0.1, 0.5 and 1 m/s and stopping in
    it, a box pushed toward the arm, a person-sized capsule walking past a pick toward a pose goal,
    and more threats: two balls coming to rest in the motion from opposite sides, a ball crossing
    the goal, a ball crossing the motion and keeping its line, one flying at the arm from the front,
    a slow ball beside the motion, a
    sensor's point cloud of a person walking past. Every obstacle declares a speed and an
    acceleration bound it keeps (it starts and stops within it)."""
    out = []
    for speed in (0.1, 0.5, 1.0):
        # launched from where it reaches the tcp's path (x 0.55, y 0, z 0.1) about a second in
        # (but at least 0.3 m away), flying along -x for 1.2 m past it
        offset = max(0.3, speed * 1.0)
        travel = offset + 0.2
        out.append(Scenario(
            f"sphere {speed:g} m/s",
            f"a 6 cm sphere crossing the pick motion along x at {speed:g} m/s and stopping in it",
            (MovingObstacle("ball", Sphere(0.06), (0.55 + offset, 0.0, 0.12), (-speed, 0.0, 0.0),
                            t_stop=travel / speed, max_acceleration=1.0),),
            duration=max(8.0, travel / speed + 2.0)))
    out.append(Scenario(
        "box pushed",
        "a 16 cm box pushed toward the arm's path at 0.2 m/s, stopping 9 cm from the tcp's line",
        (MovingObstacle("crate", Box((0.16, 0.16, 0.16)), (1.0, 0.0, 0.08), (-0.2, 0.0, 0.0), t_start=0.0,
                        t_stop=1.4, max_acceleration=1.0),),))
    out.append(Scenario(
        "person walking",
        "a person-sized capsule (r 0.2 m, 1.4 m) walking past at 1 m/s while the arm reaches a pick pose",
        (MovingObstacle("person", Capsule(0.2, 1.4), (1.05, 1.6, 0.9), (0.0, -1.0, 0.0), max_acceleration=2.0),),
        goal=Pose("tcp", (0.55, -0.28, 0.10), (1.0, 0.0, 0.0, 0.0), 1e-3, 1e-2), duration=14.0))
    out.append(Scenario(
        "two sides",
        "two 6 cm balls coming to rest in the pick motion from opposite sides: one falling onto the "
        "table at 0.6 m/s, one rolling in from the far edge at 0.5 m/s",
        (MovingObstacle("above", Sphere(0.06), (0.65, 0.0, 1.02), (0.0, 0.0, -0.6), max_speed=1.0,
                        max_acceleration=1.0, t_stop=1.57),
         MovingObstacle("far", Sphere(0.06), (1.15, -0.05, 0.12), (-0.5, 0.0, 0.0), max_speed=1.0,
                        max_acceleration=1.0, t_stop=1.4)),))
    out.append(Scenario(
        "goal crossed",
        "a 7 cm ball crossing the goal at 0.3 m/s while the arm heads there, coming to rest in the pick motion",
        (MovingObstacle("ball", Sphere(0.07), (0.55, -0.28 - 0.3 * 2.5, 0.12), (0.0, 0.3, 0.0), max_speed=1.0,
                        max_acceleration=1.0, t_stop=3.5),),
        duration=10.0))
    out.append(Scenario(
        "ball crossing",
        "a 5.5 cm ball crossing the pick motion at 0.71 m/s and keeping its line (random crossing 0 of"
        " seed 2026, fieldplan.app.crossings): the arm backs out of its way, then goes on",
        (MovingObstacle("ball", Sphere(0.055), (1.673, -1.099, 0.336), (-0.483, 0.511, -0.108), max_speed=1.0,
                        max_acceleration=1.0),),
        dt=0.002))
    out.append(Scenario(
        "ball coming",
        "a 6 cm ball flying at the arm from the front at 0.32 m/s over the table and keeping its line:"
        " the arm rises out of its way, lets it pass below and goes on to the goal",
        (MovingObstacle("ball", Sphere(0.06), (0.95, 0.0, 0.14), (-0.3, 0.1, 0.0), max_speed=1.0,
                        max_acceleration=1.0),),
        dt=0.002))
    out.append(Scenario(
        "slow ball overtaken",
        "a 6 cm ball drifting along the pick motion at 0.1 m/s, 25 cm beyond it: the arm overtakes it",
        (MovingObstacle("drifter", Sphere(0.06), (0.80, 0.5, 0.12), (0.0, -0.1, 0.0), max_speed=1.0,
                        max_acceleration=1.0),),
        duration=10.0))
    out.append(Scenario(
        "person cloud walking",
        "a sensor's point cloud of a person (cylinder r 0.18 m, 1.6 m tall, 187 points of 5 cm) walking "
        "past at 0.8 m/s, a new cloud every tick",
        (MovingObstacle("person", person_cloud(), (1.0, 2.2, 0.0), (0.0, -0.8, 0.0), max_speed=1.0,
                        max_acceleration=1.0, sensed=True),),))
    return out


def run_scenario(scenario: Scenario, *, checker=None, escape: bool = True, **controller_options) -> ScenarioRun:
    """Run ``scenario`` in closed loop, the controller escaping local minima unless told not to;
    ``controller_options`` go to :class:`ReactiveController`."""
    checker = checker or demo_checker(scenario.obstacles)
    scene = checker.scene
    controller = ReactiveController(checker, scenario.goal, escape=escape, **controller_options)
    ticks = int(round(scenario.duration / scenario.dt))
    times = np.arange(ticks + 1) * scenario.dt
    Q = np.empty((ticks + 1, checker.robot.n_dof))
    Q[0] = scenario.start
    positions = {ob.name: np.array([ob.position(t) for t in times]) for ob in scenario.obstacles}
    run = ScenarioRun(scenario, times, Q, positions)
    clearances, horizons, latencies, clocks, separations, protective = [], [], [], [], [], []
    for k in range(ticks):
        for ob in scenario.obstacles:
            if ob.sensed and isinstance(ob.shape, PointCloud):  # a new cloud, its pose kept: the
                shift = positions[ob.name][k] - positions[ob.name][0]  # points shifted since t = 0
                scene.replace(ob.name, PointCloud(ob.shape.points + shift, ob.shape.radius))
            else:
                scene.move(ob.name, position=tuple(positions[ob.name][k]))
        t0 = time.perf_counter()
        step = controller.step(Q[k], scenario.dt)
        latencies.append(time.perf_counter() - t0)
        Q[k + 1] = step.q
        run.statuses.append(step.status)
        clearances.append(step.clearance)
        horizons.append(step.horizon)
        separations.append(step.separation)
        protective.append(step.protective_distance)
        clocks.append(controller.trajectory_time)
    run.clearances = np.array(clearances)
    run.horizons = np.array(horizons)
    run.separations = np.array(separations)
    run.protective_distances = np.array(protective)
    run.trajectory_times = np.array(clocks)
    run.latencies = np.array(latencies)
    return run
