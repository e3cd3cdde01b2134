"""Reactive controller: per-tick latency from Python, the scenario table and the random crossings
re-checked with coal.

    python benchmarks/reactive.py [--ticks 3000] [--archive PATH] [--no-scenarios]
                                  [--crossings 200] [--seed 2026] [--no-latency]
                                  [--rules backup stop none]

1. Panda + SRDF in the first MotionBenchMaker scene, heading for the problem's goal, with 3
   spheres (max_speed 0.5 m/s, max_acceleration 1 m/s^2) circling near the arm and moved every
   tick: the latency (wall clock and the thread's CPU time) of
   ``ReactiveController.step`` (the scene's edits handed to the core first, by
   ``checker.native_world()``, timed apart as the scene update) and of the whole tick (3
   ``Scene.move``, the update and the step), beside one
   pinocchio + coal ``computeDistances`` on the same hulls (the least a coal-based controller
   computes per tick).
2. The same with a 10,000-point cloud replaced every tick (``Scene.replace``; the points are
   drawn before the tick starts, as a sensor would deliver them), and the cost of a new cloud of
   1,000 to 100,000 points per tick beside coal given the same points.
3. The scenario suite on the bundled arm (``fieldplan.app.scenarios``): goal reached, time to
   goal, ticks blocked, seconds evading, and coal's dense re-check against the obstacles' true
   trajectories (collisions and least clearance).
4. Seeded random crossings (``fieldplan.app.crossings``: the drawing rule is in its docstring),
   each run by the backup rule, the rule before it (rest when blocked) and the plain field
   (nothing certified), side by side: contacts under coal's dense check, goal reached, time to
   goal, least separation and seconds evading.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import MBM_ARCHIVE  # noqa: E402

from fieldplan import CollisionChecker, PointCloud, Scene, Sphere  # noqa: E402
from fieldplan.app.peers import CoalPeer, dense_trajectory_clearance  # noqa: E402
from fieldplan.app.scenarios import demo_checker, run_scenario, scenarios  # noqa: E402
from fieldplan.io.moveit import iter_mbm_problems, load_motion_request, load_planning_scene  # noqa: E402
from fieldplan.planning.reactive import ReactiveController  # noqa: E402
from fieldplan.robot.example_robots import robot_files  # noqa: E402

DT = 0.001  # [s] 1 kHz
CLOUD_POINTS = 10_000


def orbit(k: int, i: int) -> tuple[float, float, float]:
    """Where sphere i is at tick k: circling 0.35 m around the arm's base at 0.5 m/s."""
    phase = 2 * np.pi * i / 3 + 0.5 * k * DT / 0.7
    return (0.7 * np.cos(phase), 0.7 * np.sin(phase), 0.4 + 0.1 * i)


def percentiles(samples) -> str:
    a = np.asarray(samples) * 1e6
    return f"median {np.median(a):7.1f} us  p99 {np.percentile(a, 99):7.1f} us"


def latency(archive: Path, ticks: int, cloud: bool, cloud_speed: float = 0.0) -> None:
    urdf, srdf = robot_files("panda")
    problem = next(iter_mbm_problems(archive, limit=1))
    scene = load_planning_scene(problem.scene)
    checker = CollisionChecker(urdf, srdf=srdf, scene=scene)
    request = load_motion_request(problem.request, checker.robot)
    for i in range(3):
        scene.add(f"mover{i}", Sphere(0.05), position=orbit(0, i), max_speed=0.5, max_acceleration=1.0)
    rng = np.random.default_rng(0)
    if cloud:
        scene.add("cloud", PointCloud(rng.uniform((0.3, -0.6, 0.0), (0.9, 0.6, 0.02), (CLOUD_POINTS, 3)), 0.01),
                  max_speed=cloud_speed)
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    # the requests open the fingers past their URDF limit: clamped
    goal, q = np.clip(request.goal, lo, hi), np.clip(request.start, lo, hi)
    controller = ReactiveController(checker, goal, group="arm")  # the SRDF names it "arm"
    peer = CoalPeer(checker) if not cloud else None
    step_times, cpu_times, tick_times, coal_times, update_times = [], [], [], [], []
    by_status: dict[str, list[float]] = {}  # CPU time per status
    for k in range(ticks):
        if cloud:
            points = rng.uniform((0.3, -0.6, 0.0), (0.9, 0.6, 0.02), (CLOUD_POINTS, 3))
        positions = [orbit(k, i) for i in range(3)]  # as a tracker would deliver them
        t0 = time.perf_counter()
        for i in range(3):
            scene.move(f"mover{i}", position=positions[i])
        if cloud:
            scene.replace("cloud", PointCloud(points, 0.01))
        u0 = time.thread_time()
        checker.native_world()  # the edits reach the core here (step() would do it first)
        update_times.append(time.thread_time() - u0)
        t1, c1 = time.perf_counter(), time.thread_time()
        step = controller.step(q, DT)
        t2, c2 = time.perf_counter(), time.thread_time()
        step_times.append(t2 - t1)
        cpu_times.append(c2 - c1)
        by_status.setdefault(step.status.value, []).append(c2 - c1)
        tick_times.append(t2 - t0)
        q = step.q
        if peer is not None and k % 10 == 0:
            q_pin = peer.configuration(q)
            t3 = time.perf_counter()
            peer.min_distance(q_pin)
            coal_times.append(time.perf_counter() - t3)
    what = "+ 3 moving spheres"
    if cloud:
        what += f" + {CLOUD_POINTS:,}-point cloud replaced every tick" + (
            f" (declared moving at {cloud_speed:g} m/s)" if cloud_speed else " (declared static)")
    print(f"Panda, MBM {problem.family} scene {what}, {ticks} ticks at 1 kHz, single thread")
    print(f"  step():          {percentiles(step_times)}")
    print(f"  step() CPU time: {percentiles(cpu_times)}")
    print(f"  scene update CPU time: {percentiles(update_times)}")
    print(f"  whole tick:      {percentiles(tick_times)}")
    print("  CPU time by status: " + ", ".join(
        f"{status} {len(t)} ticks median {np.median(t) * 1e6:.0f} us" for status, t in sorted(by_status.items())))
    if coal_times:
        ratio = np.median(coal_times) / np.median(step_times)
        print(f"  coal distances:  {percentiles(coal_times)}   (one computeDistances;"
              f" fieldplan's whole step is {ratio:.1f}x faster)")


def cloud_replacement(archive: Path) -> None:
    """A new cloud of n points per tick: Scene.replace + one check_collision(q), against coal
    given the same points (each sphere moved, the broad-phase tree updated, one check)."""
    from world_collision import CoalCloudPeer, floor_and_wall

    urdf, srdf = robot_files("panda")
    checker = CollisionChecker(urdf, srdf=srdf)
    self_peer = CoalPeer(checker, scope="self")
    q = np.clip(load_motion_request(next(iter_mbm_problems(archive, limit=1)).request, checker.robot).start,
                checker.robot.lower_limits, checker.robot.upper_limits)
    rng = np.random.default_rng(1)
    print("a new cloud every tick (1 cm spheres; Scene.replace + check_collision(q) / coal: move every"
          " sphere, update the tree, check), single thread:")
    for n, ticks in ((1_000, 50), (10_000, 20), (100_000, 5)):
        base = floor_and_wall(n)
        clouds = [base + rng.normal(0.0, 2e-3, base.shape) for _ in range(ticks)]  # a sensor's jitter
        scene = Scene()
        scene.add("cloud", PointCloud(clouds[0], 0.01))
        checker.set_scene(scene)
        checker.check_collision(q)
        fp = []
        for points in clouds:
            t = time.perf_counter()
            scene.replace("cloud", PointCloud(points, 0.01))
            checker.check_collision(q)
            fp.append(time.perf_counter() - t)
        peer = CoalCloudPeer(self_peer, checker, clouds[0], 0.01)
        q_pin = peer.peer.configuration(q)
        co = []
        for points in clouds:
            t = time.perf_counter()
            for sphere, p in zip(peer._spheres, points):
                sphere.setTranslation(p)
                sphere.computeAABB()
            peer.manager.update()
            peer.in_collision(q_pin)
            co.append(time.perf_counter() - t)
        f, c = np.median(fp), np.median(co)
        print(f"  {n:>7,} points: fieldplan {f * 1e3:8.2f} ms ({f / n * 1e9:5.0f} ns/point)   coal {c * 1e3:8.2f} ms"
              f"   {c / f:5.1f}x")


def scenario_table() -> None:
    print("scenario suite, bundled arm at 200 Hz, coal re-check every 1 mm / 1 mrad along the true trajectories")
    print(f"{'scenario':<20} {'reached':>7} {'to goal':>8} {'evading':>8} {'blocked':>8} {'collisions':>10}"
          f" {'in taken ticks':>14} {'min clearance':>13} {'certified':>10}")
    for scenario in scenarios():
        run = run_scenario(scenario)
        peer = CoalPeer(demo_checker(scenario.obstacles))
        dense = dense_trajectory_clearance(peer, run)
        taken = np.array([s.value != "blocked" for s in run.statuses])
        print(f"{scenario.name:<20} {'yes' if run.reached else 'no':>7} {run.time_to_goal:>7.2f}s"
              f" {run.evading_time():>7.2f}s {run.blocked_ticks():>8} {int((dense <= 0).sum()):>10}"
              f" {int((dense[taken] <= 0).sum()):>14} {dense.min():>12.4f}m {run.clearances.min():>9.4f}m")


#: The controllers compared on the crossings: rule -> name in the table.
RULES = {"backup": "backup rule", "stop": "stop when blocked", "none": "plain field"}


def crossing_table(seed: int, count: int, rules=tuple(RULES)) -> None:
    from fieldplan.app.crossings import judge, random_crossings

    crossings = random_crossings(seed, count)
    redrawn = sum(c.redrawn for c in crossings)
    print(f"{count} random crossings, seed {seed} ({redrawn} unfair draws replaced), bundled arm at 500 Hz,"
          " coal re-check every tick and sub-tick against the ball's true trajectory")
    results: dict[str, list] = {rule: [] for rule in rules}
    for c in crossings:
        for rule in rules:
            results[rule].append(judge(run_scenario(c.scenario, rule=rule, escape=False)))
    print(f"{'controller':<18} {'contacts':>8} {'reached':>8} {'to goal (median)':>16} {'min separation':>14}"
          f" {'evading (mean)':>14}")
    for rule in rules:
        name = RULES[rule]
        J = results[rule]
        ttg = [j.time_to_goal for j in J if j.reached]
        print(f"{name:<18} {sum(j.contact for j in J):>8} {sum(j.reached for j in J):>5}/{count:<3}"
              f" {np.median(ttg) if ttg else np.inf:>15.2f}s {min(j.min_separation for j in J):>13.4f}m"
              f" {np.mean([j.evading for j in J]):>13.2f}s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--archive", type=Path, default=MBM_ARCHIVE, help="MBM problems.tar.bz2")
    ap.add_argument("--no-scenarios", action="store_true")
    ap.add_argument("--no-latency", action="store_true")
    ap.add_argument("--crossings", type=int, default=200, help="random crossings (0: none)")
    ap.add_argument("--seed", type=int, default=2026, help="the crossings' seed")
    ap.add_argument("--rules", nargs="+", choices=list(RULES), default=list(RULES),
                    help="the controllers run on the crossings (default all three)")
    args = ap.parse_args(argv)
    if not args.no_latency:
        latency(args.archive, args.ticks, cloud=False)
        latency(args.archive, max(100, args.ticks // 10), cloud=True)
        latency(args.archive, max(100, args.ticks // 10), cloud=True, cloud_speed=0.5)
        cloud_replacement(args.archive)
    if not args.no_scenarios:
        scenario_table()
    if args.crossings:
        crossing_table(args.seed, args.crossings, tuple(args.rules))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
