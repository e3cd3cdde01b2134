"""A plan's result as ``plan`` and ``demo`` print it: a JSON document, or summary lines."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .output import fmt_dist


def plan_doc(result, *, path=None) -> dict:
    """Plain dict of a PlanResult (every public field the planner provides)."""
    if dataclasses.is_dataclass(result):
        fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(result)}
    else:  # pragma: no cover - the planner returns a dataclass
        fields = {k: v for k, v in vars(result).items() if not k.startswith("_")}
    doc = {k: v for k, v in fields.items() if k not in ("path", "trajectory")}
    P = np.asarray(result.path if path is None else path)
    doc["n_path_points"] = len(P)
    doc["path"] = P
    return doc


def trajectory_doc(trajectory) -> dict | None:
    """Plain dict of a Trajectory's summary (None for None)."""
    if trajectory is None:
        return None
    blends = trajectory.path.blends[1:-1]
    return {"duration": trajectory.duration, "clearance": trajectory.clearance, "corners": int(blends.size),
            "blended": int((blends > 0).sum()), "stop_waypoints": trajectory.stop_waypoints.tolist(),
            "max_velocity": trajectory.max_velocity, "max_acceleration": trajectory.max_acceleration}


def trajectory_line(trajectory) -> str:
    """One line on a trajectory: duration, corners blended, certified clearance."""
    blends = trajectory.path.blends[1:-1]
    return (f"{trajectory.duration:.3f} s, {int((blends > 0).sum())} of {blends.size} corners blended, "
            f"certified clearance {fmt_dist(trajectory.clearance)}")


def _status_name(status) -> str:
    name = getattr(status, "name", None)
    return str(name if name is not None else status).lower()


def print_plan_summary(result, extra: dict | None = None) -> None:
    def get(name: str, default: Any = None) -> Any:
        return getattr(result, name, default)

    print(f"status: {_status_name(get('status'))}" + (f" ({get('message')})" if get("message") else ""))
    if get("wall_time") is not None:
        print(f"planning time: {get('wall_time'):.3f} s, {get('iterations')} iterations")
    raw, smooth = get("raw_path_length"), get("path_length")
    if plan_succeeded(result):  # a failed plan has no path to measure
        if raw is not None and smooth is not None:
            print(f"path length: {raw:.4f} rad before smoothing, {smooth:.4f} rad after "
                  f"({len(np.asarray(result.path))} points)")
        if get("min_clearance") is not None:
            print(f"minimum clearance: {fmt_dist(get('min_clearance'))}")
    print(f"local minima: met {get('local_minima_met')}, escaped {get('local_minima_escaped')}")
    print(f"queries: {get('n_collision_queries')} collision, {get('n_distance_queries')} distance")
    for k, v in (extra or {}).items():
        print(f"{k}: {v}")


def plan_succeeded(result) -> bool:
    status = getattr(result, "status", None)
    ok = getattr(result, "success", None)
    if ok is not None:
        return bool(ok)
    return _status_name(status) in ("success", "succeeded", "solved", "reached")
