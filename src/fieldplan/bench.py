"""Self-collision benchmark: fieldplan against the installed peers on the same configurations.

Used by ``fieldplan bench``. Every engine answers the same question on the
same N random configurations (uniform within the joint limits) and the same
active pair list:

* ``fieldplan``: :meth:`CollisionChecker.check_batch` and
  :meth:`CollisionChecker.distance_batch` (one call each, serial kernels).
* ``coal``: pinocchio + coal with the *same* bodies
  (:class:`fieldplan.peers.CoalPeer`: exact primitives, hulls as
  ``coal.Convex``), a Python loop of ``computeCollisions`` (stop at first)
  and ``computeDistances``.
* ``pybullet``: the robot loaded by pybullet with *its own* collision shapes,
  a loop of ``resetJointState`` + ``getClosestPoints`` over the active pairs.

Agreement is the fraction of configurations on which the peer's
colliding/free answer matches fieldplan's. Benchmarks are not tests: this
module only measures and returns plain dicts; it never prints.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FieldplanError, ParameterError

__all__ = ["format_table", "robot_files", "robot_names", "run_self_collision_bench"]

def robot_files(robot: str) -> tuple[Path, Path | None]:
    """(URDF, SRDF) of a benchmark robot: ``"demo"`` (bundled) or a name of
    :data:`fieldplan.example_robots.ROBOTS` (from example-robot-data)."""
    if robot == "demo":
        from .demo_data import demo_srdf_path, demo_urdf_path

        return demo_urdf_path(), demo_srdf_path()
    from .example_robots import ROBOTS
    from .example_robots import robot_files as erd_files

    if robot not in ROBOTS:
        raise ParameterError(
            f"unknown benchmark robot {robot!r}; choose one of {['demo', *sorted(ROBOTS)]}"
        )
    return erd_files(robot)


def robot_names() -> tuple[str, ...]:
    """Robots :func:`robot_files` knows: ``"demo"`` first."""
    from .example_robots import ROBOTS

    return ("demo", *sorted(ROBOTS))


def _timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


# ------------------------------------------------------------------ peers


def _coal_peer(checker, Q: np.ndarray, want_distance: bool) -> dict[str, Any]:
    from .peers import CoalPeer

    peer = CoalPeer(checker, scope="self")
    Qp = [peer.configuration(q) for q in Q]  # conversion not timed

    def collide():
        return np.array([peer.in_collision(q) for q in Qp], dtype=bool)

    hits, t = _timed(collide)
    row = {"engine": "coal+pinocchio (same bodies)", "check_s": t, "hits": hits}
    if want_distance:
        d, t = _timed(lambda: np.array([peer.min_distance(q)[0] for q in Qp]))
        row.update(distance_s=t, distances=d)
    return row


@contextlib.contextmanager
def _quiet_fd(*fds: int):
    """Silence C-level streams (pybullet writes straight to file descriptors 1 and 2)."""
    fds = fds or (1, 2)
    saved = []
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        with open(os.devnull, "wb") as null:
            for fd in fds:
                try:
                    saved.append((fd, os.dup(fd)))
                    os.dup2(null.fileno(), fd)
                except OSError:  # no real descriptor: nothing to silence
                    pass
        yield
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


def _pybullet_peer(checker, Q: np.ndarray) -> dict[str, Any]:
    with _quiet_fd():
        import pybullet as p

    robot = checker.robot
    with _quiet_fd():
        cid = p.connect(p.DIRECT)
    try:
        with _quiet_fd():
            body = p.loadURDF(str(robot.source), useFixedBase=True, physicsClientId=cid)
        joint_of, link_of = {}, {robot.root: -1}
        for i in range(p.getNumJoints(body, physicsClientId=cid)):
            info = p.getJointInfo(body, i, physicsClientId=cid)
            joint_of[info[1].decode()] = i
            link_of[info[12].decode()] = i
        names = robot.actuated_joint_names
        missing = [n for n in names if n not in joint_of]
        if missing:
            raise FieldplanError(f"pybullet peer: joints {missing} not found in pybullet's model")
        jidx = [joint_of[n] for n in names]
        pairs = [(link_of[a], link_of[b]) for a, b in checker.pairs("self") if a in link_of and b in link_of]

        def collide():
            out = np.zeros(len(Q), dtype=bool)
            for k, q in enumerate(Q):
                for j, v in zip(jidx, q):
                    p.resetJointState(body, j, float(v), physicsClientId=cid)
                for la, lb in pairs:
                    if p.getClosestPoints(body, body, 0.0, la, lb, physicsClientId=cid):
                        out[k] = True
                        break
            return out

        hits, t = _timed(collide)
    finally:
        p.disconnect(physicsClientId=cid)
    return {"engine": "pybullet (own shapes)", "check_s": t, "hits": hits}


# ------------------------------------------------------------------ runner


def _best(fn: Callable[[], Any], repeats: int = 3) -> tuple[Any, float]:
    """(result, best wall time [s]) of ``repeats`` calls."""
    return min((_timed(fn) for _ in range(repeats)), key=lambda r: r[1])


def _fieldplan_rows(checker, Q: np.ndarray, distances: bool) -> tuple[list[dict], np.ndarray, np.ndarray | None]:
    """fieldplan rows: one thread (check, min distance, all pairs) and all threads."""
    import numba

    n = len(Q)
    for parallel in (False, True):  # compile outside the timing
        checker.check_batch(Q[:8], scope="self", parallel=parallel)
        if distances:
            checker.distance_batch(Q[:8], scope="self", parallel=parallel)
    if distances:
        checker.pair_distances(Q[:8], scope="self")
    threads = numba.get_num_threads()
    rows = []
    numba.set_num_threads(1)
    try:
        hits, t_check = _best(lambda: checker.check_batch(Q, scope="self"))
        row = {"engine": "fieldplan, 1 thread", "check_configs_per_s": n / t_check}
        ours_d = None
        if distances:
            ours_d, t_dist = _best(lambda: checker.distance_batch(Q, scope="self").distances)
            _, t_all = _best(lambda: checker.pair_distances(Q, scope="self"))
            row.update(distance_configs_per_s=n / t_dist, all_pairs_configs_per_s=n / t_all)
        rows.append(row)
    finally:
        numba.set_num_threads(threads)
    if threads > 1:
        _, t_check = _best(lambda: checker.check_batch(Q, scope="self", parallel=True))
        row = {"engine": f"fieldplan, {threads} threads", "check_configs_per_s": n / t_check}
        if distances:
            _, t_dist = _best(lambda: checker.distance_batch(Q, scope="self", parallel=True))
            row["distance_configs_per_s"] = n / t_dist
        rows.append(row)
    return rows, hits, ours_d


def run_self_collision_bench(
    *,
    robot: str = "demo",
    n: int = 2000,
    seed: int = 0,
    peers: Sequence[str] | None = None,
    distances: bool = True,
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, Any]:
    """Time self-collision checks of fieldplan and the peers on ``n`` random configurations.

    ``peers``: subset of ``("coal", "pybullet")``; None runs every installed
    one. Returns a plain dict: ``robot``, ``n``, ``n_pairs``,
    ``fraction_colliding``, ``rows`` (engine, configs/s of the boolean check,
    the minimum distance and all pair distances, agreement with fieldplan),
    ``ratios`` (fieldplan single-thread / coal, and all threads / one thread)
    and ``skipped`` peers with the reason.
    """
    from .collision import CollisionChecker

    if n < 1:
        raise ParameterError(f"n must be a positive number of configurations, got {n}")
    progress = progress or (lambda stage, f: None)
    urdf, srdf = robot_files(robot)
    progress("loading", 0.0)
    checker = CollisionChecker(urdf, srdf=srdf)
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    Q = np.random.default_rng(seed).uniform(lo, hi, size=(n, checker.robot.n_dof))

    progress("fieldplan", 0.1)
    rows, ours_hits, ours_d = _fieldplan_rows(checker, Q, distances)
    for r in rows:
        r["agreement"] = 1.0
    wanted = ("coal", "pybullet") if peers is None else tuple(peers)
    skipped = {}
    available = {
        "coal": importlib.util.find_spec("coal") is not None and importlib.util.find_spec("pinocchio") is not None,
        "pybullet": importlib.util.find_spec("pybullet") is not None,
    }
    for k, name in enumerate(wanted):
        progress(name, 0.2 + 0.8 * k / max(len(wanted), 1))
        if not available.get(name, False):
            skipped[name] = "not installed"
            continue
        try:
            peer = _coal_peer(checker, Q, distances) if name == "coal" else _pybullet_peer(checker, Q)
        except (FieldplanError, RuntimeError, ValueError, TypeError) as exc:  # peer could not load the robot
            skipped[name] = str(exc)
            continue
        row = {
            "engine": peer["engine"],
            "check_configs_per_s": n / peer["check_s"],
            "agreement": float(np.mean(peer["hits"] == ours_hits)),
        }
        if "distance_s" in peer:  # coal's computeDistances evaluates every pair
            row["distance_configs_per_s"] = row["all_pairs_configs_per_s"] = n / peer["distance_s"]
            free = np.isfinite(ours_d) & (ours_d > 0) & (peer["distances"] > 0)
            row["max_distance_difference_m"] = (
                float(np.max(np.abs(ours_d[free] - peer["distances"][free]))) if free.any() else None
            )
        rows.append(row)
    progress("done", 1.0)
    return {
        "robot": robot,
        "urdf": str(urdf),
        "n": n,
        "seed": seed,
        "n_pairs": len(checker.pairs("self")),
        "fraction_colliding": float(ours_hits.mean()),
        "rows": rows,
        "ratios": _ratios(rows),
        "skipped": skipped,
    }


def _ratios(rows: list[dict]) -> dict[str, float]:
    """fieldplan (1 thread) / coal per query, and the all-threads speed-up."""
    by = {r["engine"].split(" (")[0]: r for r in rows}
    one = by["fieldplan, 1 thread"]
    out = {}
    coal = by.get("coal+pinocchio")
    for key in ("check", "distance", "all_pairs"):
        k = f"{key}_configs_per_s"
        if coal and one.get(k) and coal.get(k):
            out[f"{key} vs coal"] = one[k] / coal[k]
    many = next((r for r in rows if r["engine"].startswith("fieldplan, ") and r is not one), None)
    if many:
        out["check, all threads vs 1"] = many["check_configs_per_s"] / one["check_configs_per_s"]
        if many.get("distance_configs_per_s"):
            out["distance, all threads vs 1"] = many["distance_configs_per_s"] / one["distance_configs_per_s"]
    return out


def format_table(result: dict[str, Any]) -> str:
    """Human-readable table of :func:`run_self_collision_bench` output."""
    title = (
        f"self-collision benchmark: robot {result['robot']!r}, {result['n']} random configurations "
        f"(seed {result['seed']}), {result['n_pairs']} active pairs, "
        f"{100 * result['fraction_colliding']:.1f}% colliding"
    )
    header = (
        f"{'engine':<30} {'check [configs/s]':>18} {'min distance [configs/s]':>25} "
        f"{'all pairs [configs/s]':>22} {'agreement':>10}"
    )
    lines = [title, header]

    def num(v):
        return "-" if v is None else format(v, ",.0f")

    for r in result["rows"]:
        lines.append(
            f"{r['engine']:<30} {num(r.get('check_configs_per_s')):>18} "
            f"{num(r.get('distance_configs_per_s')):>25} {num(r.get('all_pairs_configs_per_s')):>22} "
            f"{100 * r['agreement']:>9.1f}%"
        )
    for name, ratio in result["ratios"].items():
        lines.append(f"fieldplan {name}: {ratio:.1f}x")
    for name, why in result["skipped"].items():
        lines.append(f"{name}: skipped ({why})")
    return "\n".join(lines)
