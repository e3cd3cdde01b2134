"""Tracking a timed trajectory among moving obstacles: the reactive controller following a retimed
plan through seeded random crossings, beside the same controller steering to the plan's goal.

    python benchmarks/tracking.py [--crossings 50] [--seed 2027]

The bundled arm's pick motion (START -> GOAL) is planned, retimed within the controller's limits
and tracked (``ReactiveController(checker, trajectory)``) at 500 Hz through the crossings of
``fieldplan.app.crossings`` (a ball that keeps its line; the drawing rule is in its docstring).
coal re-checks every tick and sub-tick against the ball's true trajectory. Per controller: contacts,
goal reached, time to goal (median), the time lost to the ball beyond the trajectory's duration
(median), and the largest joint offset from the trajectory at the clock over the ticks its clock
ran (the tracking error while it follows).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import fieldplan as fp
from fieldplan.app.crossings import judge, random_crossings
from fieldplan.app.scenarios import GOAL, START, demo_checker, run_scenario


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--crossings", type=int, default=50)
    ap.add_argument("--seed", type=int, default=2027, help="the crossings' seed")
    args = ap.parse_args(argv)
    checker = demo_checker()
    limits = fp.ReactiveController(checker, GOAL)
    result = fp.plan(checker, START, GOAL, seed=0)
    traj = fp.retime(result.path, checker, max_velocity=limits.max_velocity, max_acceleration=limits.max_acceleration)
    print(f"pick motion: {len(result.path)} waypoints, retimed to {traj.duration:.3f} s; {args.crossings} random "
          f"crossings, seed {args.seed}, 500 Hz, coal re-check every tick and sub-tick")
    goals = {"tracking the trajectory": traj, "steering to its goal": GOAL}
    print(f"{'controller':<24} {'contacts':>8} {'reached':>9} {'to goal':>8} {'lost':>7} {'offset while following':>22}")
    crossings = random_crossings(args.seed, args.crossings)
    for name, goal in goals.items():
        verdicts, lost, offset = [], [], 0.0
        for c in crossings:
            run = run_scenario(dataclasses.replace(c.scenario, goal=goal), escape=False)
            v = judge(run)
            verdicts.append(v)
            if v.reached:
                lost.append(v.time_to_goal - traj.duration)
            if goal is traj:
                clock = np.concatenate(([0.0], run.trajectory_times))
                ran = np.flatnonzero(np.diff(clock) > 0)
                offset = max(offset, float(np.abs(run.Q[ran] - traj.sample(clock[ran]).positions).max()))
        reached = [v.time_to_goal for v in verdicts if v.reached]
        print(f"{name:<24} {sum(v.contact for v in verdicts):>8} {len(reached):>5}/{len(verdicts):<3}"
              f" {np.median(reached) if reached else np.inf:>7.2f}s {np.median(lost) if lost else np.inf:>6.2f}s"
              f" {f'{offset:.4f} rad' if goal is traj else '-':>22}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
