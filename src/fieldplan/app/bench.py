"""Self-collision benchmark: fieldplan against the installed peers on the same configurations.

Used by ``fieldplan bench``. Every engine answers the same question on the
same N random configurations (uniform within the joint limits) and the same
active pair list:

* ``fieldplan``: :meth:`CollisionChecker.check_batch`,
  :meth:`CollisionChecker.distance_batch` and
  :meth:`CollisionChecker.pair_distances` on one thread, and the first
  two again on all threads (``parallel=True``).
* ``coal``: pinocchio + coal with the *same* bodies
  (:class:`fieldplan.app.peers.CoalPeer`: exact primitives, hulls as
  ``coal.Convex``), a Python loop of ``computeCollisions`` (stop at first)
  and ``computeDistances``.
* ``pybullet``: the robot loaded by pybullet with *its own* collision shapes,
  a loop of ``resetJointState`` + ``getClosestPoints`` over the active pairs.

fieldplan and coal run interleaved, round by round, and ratios are medians
of the per-round ratios, so a change of machine load during the run does not
favour either side. Agreement is the fraction of configurations on which
the peer's colliding/free answer matches fieldplan's. Benchmarks are not tests: this
module only measures and returns plain dicts; it never prints.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FieldplanError, MissingFileError, ParameterError

__all__ = [
    "format_table",
    "interleaved_times",
    "median_ratio",
    "robot_files",
    "robot_names",
    "run_self_collision_bench",
]

def robot_files(robot: str | PathLike) -> tuple[Path, Path | None]:
    """(URDF, SRDF) of a benchmark robot: ``"demo"`` (bundled), a name of
    :data:`fieldplan.robot.example_robots.ROBOTS` (from example-robot-data), or the path of a
    URDF file of your own (no SRDF: give one to :func:`run_self_collision_bench`)."""
    if robot == "demo":
        from ..data import demo_srdf_path, demo_urdf_path

        return demo_urdf_path(), demo_srdf_path()
    from ..robot.example_robots import ROBOTS
    from ..robot.example_robots import robot_files as erd_files

    if robot in ROBOTS:
        return erd_files(str(robot))
    path = Path(robot)
    if path.is_file():
        return path, None
    if path.suffix.lower() == ".urdf":
        raise MissingFileError(f"URDF file not found: {path}")
    raise ParameterError(
        f"unknown benchmark robot {str(robot)!r}; choose one of {list(robot_names())} or give a URDF file"
    )


def robot_names() -> tuple[str, ...]:
    """Robots :func:`robot_files` knows: ``"demo"`` first."""
    from ..robot.example_robots import ROBOTS

    return ("demo", *sorted(ROBOTS))


# ------------------------------------------------------------------ timing


def interleaved_times(fns: Mapping[str, Callable[[], Any]], rounds: int) -> dict[str, np.ndarray]:
    """Wall times [s], shape (rounds,), of each callable of ``fns``.

    Each round calls every callable once, in turn, so a change of machine
    load over the run slows all of them alike; ratios are then taken round
    by round (:func:`median_ratio`).
    """
    times = {name: np.empty(rounds) for name in fns}
    for r in range(rounds):
        for name, fn in fns.items():
            times[name][r] = _timed(fn)[1]
    return times


def median_ratio(slow: np.ndarray, fast: np.ndarray) -> float:
    """Median over rounds of ``slow / fast`` times: how many times faster ``fast`` ran."""
    return float(np.median(np.asarray(slow) / np.asarray(fast)))


def _timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


# ------------------------------------------------------------------ peers


def _coal_calls(checker, Q: np.ndarray, distances: bool) -> dict[str, Callable[[], np.ndarray]]:
    """coal's boolean check (and minimum distance) over ``Q``, one Python loop each."""
    from .peers import CoalPeer

    peer = CoalPeer(checker, scope="self")
    Qp = [peer.configuration(q) for q in Q]  # conversion not timed
    calls = {"check": lambda: np.array([peer.in_collision(q) for q in Qp], dtype=bool)}
    if distances:  # computeDistances evaluates every pair: it is also the all-pairs query
        calls["distance"] = lambda: np.array([peer.min_distance(q)[0] for q in Qp])
    return calls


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


def _pybullet_check(checker, Q: np.ndarray) -> tuple[np.ndarray, float]:
    """pybullet's boolean verdicts on ``Q`` and their wall time [s] (one pass: it is slow)."""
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

        return _timed(collide)
    finally:
        p.disconnect(physicsClientId=cid)


# ------------------------------------------------------------------ runner


def _fieldplan_calls(checker, Q: np.ndarray, distances: bool, parallel: bool) -> dict[str, Callable[[], Any]]:
    """fieldplan's queries on ``Q``: on one thread (check, distance, all pairs), or with
    ``parallel`` the check and distance on one and on all threads, side by side."""
    calls = {"check": lambda: checker.check_batch(Q, scope="self")}
    if parallel:
        calls["check, threads"] = lambda: checker.check_batch(Q, scope="self", parallel=True)
    if distances:
        calls["distance"] = lambda: checker.distance_batch(Q, scope="self").distances
        if parallel:
            calls["distance, threads"] = lambda: checker.distance_batch(Q, scope="self", parallel=True).distances
        else:
            calls["all_pairs"] = lambda: checker.pair_distances(Q, scope="self")
    for fn in calls.values():  # first touches of the caches outside the timing
        fn()
    return calls


def _compute_loop(n: int) -> None:
    """n rounds of PBKDF2-SHA256: compute only, no memory traffic, and without the GIL."""
    hashlib.pbkdf2_hmac("sha256", b"fieldplan", b"machine ceiling", max(1, n))


def _ceiling_calls(seconds: float, threads: int, pool: ThreadPoolExecutor) -> dict[str, Callable[[], Any]]:
    """A compute-only loop sized to about ``seconds``, on one thread and split over ``threads``."""
    t = time.perf_counter()
    _compute_loop(20000)
    n = max(threads, int(20000 * seconds / max(time.perf_counter() - t, 1e-9)))
    return {"loop": lambda: _compute_loop(n),
            "loop, threads": lambda: list(pool.map(_compute_loop, [n // threads] * threads))}


def run_self_collision_bench(
    *,
    robot: str | PathLike = "demo",
    srdf: str | PathLike | None = None,
    package_dirs: Sequence[str | PathLike] | None = None,
    n: int = 2000,
    seed: int = 0,
    peers: Sequence[str] | None = None,
    distances: bool = True,
    rounds: int = 5,
    thread_rounds: int = 21,
    progress: Callable[[str, float], None] | None = None,
) -> dict[str, Any]:
    """Time self-collision checks of fieldplan and the peers on ``n`` random configurations.

    ``robot``: a name of :func:`robot_names` or a URDF file (see :func:`robot_files`); ``srdf``:
    an SRDF file to use instead of the robot's own (a URDF file has none otherwise);
    ``package_dirs``: folders for its ``package://`` mesh URIs.

    ``peers``: subset of ``("coal", "pybullet")``; None runs every installed
    one. fieldplan and coal run interleaved for ``rounds`` rounds
    (:func:`interleaved_times`); rates are ``n`` / median time and ratios
    the median of the per-round ratios. The all-threads speed-up comes from
    ``thread_rounds`` rounds of its own, each a serial then a parallel call,
    without the peers' long loops in between (on a VM an idle core wakes
    slowly); they are short, so there are more of them, and a burst of load
    from the VM's neighbours moves the median less. pybullet runs once.

    Returns a plain dict: ``robot``, ``n``, ``n_pairs``,
    ``fraction_colliding``, ``rows`` (engine, configs/s of the boolean check,
    the minimum distance and all pair distances, agreement with fieldplan),
    ``ratios`` (fieldplan single-thread / coal, and all threads / one
    thread), ``machine_scaling`` (the same speed-up of a compute-only loop
    in the same rounds: the machine's ceiling; None on one thread),
    ``rounds`` and ``skipped`` peers with the reason.
    """
    from .. import _core
    from ..collision.checker import CollisionChecker

    if n < 1:
        raise ParameterError(f"n must be a positive number of configurations, got {n}")
    if rounds < 1 or thread_rounds < 1:
        raise ParameterError(f"rounds and thread_rounds must be positive numbers, got {rounds}, {thread_rounds}")
    progress = progress or (lambda stage, f: None)
    urdf, own_srdf = robot_files(robot)
    progress("loading", 0.0)
    checker = CollisionChecker(urdf, srdf=own_srdf if srdf is None else srdf,
                               package_dirs=list(package_dirs) if package_dirs else None)
    lo, hi = checker.robot.lower_limits, checker.robot.upper_limits
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    Q = np.random.default_rng(seed).uniform(lo, hi, size=(n, checker.robot.n_dof))

    progress("fieldplan", 0.1)
    threads = _core.num_threads()
    calls = {f"fieldplan {k}": fn for k, fn in _fieldplan_calls(checker, Q, distances, False).items()}
    ours_hits = checker.check_batch(Q, scope="self")
    ours_d = checker.distance_batch(Q, scope="self").distances if distances else None

    wanted = ("coal", "pybullet") if peers is None else tuple(peers)
    skipped, agreement, coal_d, pybullet = {}, {}, None, None
    available = {
        "coal": importlib.util.find_spec("coal") is not None and importlib.util.find_spec("pinocchio") is not None,
        "pybullet": importlib.util.find_spec("pybullet") is not None,
    }
    for k, name in enumerate(wanted):
        progress(name, 0.2 + 0.3 * k / max(len(wanted), 1))
        if not available.get(name, False):
            skipped[name] = "not installed"
            continue
        try:
            if name == "coal":
                coal = _coal_calls(checker, Q, distances)
                agreement["coal"] = float(np.mean(coal["check"]() == ours_hits))
                coal_d = coal["distance"]() if distances else None
                calls.update({f"coal {q}": fn for q, fn in coal.items()})
            else:
                hits, t = _pybullet_check(checker, Q)
                agreement["pybullet"] = float(np.mean(hits == ours_hits))
                pybullet = n / t
        except (FieldplanError, RuntimeError, ValueError, TypeError) as exc:  # peer could not load the robot
            skipped[name] = str(exc)
    progress("timing", 0.5)
    times = interleaved_times(calls, rounds)
    if threads > 1:
        progress("threads", 0.8)
        with ThreadPoolExecutor(threads) as pool:
            ceiling = _ceiling_calls(float(np.median(times["fieldplan check"])), threads, pool)
            scaling = interleaved_times({**_fieldplan_calls(checker, Q, distances, True), **ceiling}, thread_rounds)
    progress("done", 1.0)
    rate = {name: n / float(np.median(t)) for name, t in times.items()}

    one = {"engine": "fieldplan, 1 thread", "check_configs_per_s": rate["fieldplan check"], "agreement": 1.0}
    if distances:
        one.update(distance_configs_per_s=rate["fieldplan distance"],
                   all_pairs_configs_per_s=rate["fieldplan all_pairs"])
    rows = [one]
    ratios = {}
    if threads > 1:
        rows.append({"engine": f"fieldplan, {threads} threads", "agreement": 1.0,
                     "check_configs_per_s": n / float(np.median(scaling["check, threads"])),
                     "distance_configs_per_s": n / float(np.median(scaling["distance, threads"]))
                     if distances else None})
    if "coal check" in times:
        row = {"engine": "coal+pinocchio (same bodies)", "check_configs_per_s": rate["coal check"],
               "agreement": agreement["coal"]}
        ratios["check vs coal"] = median_ratio(times["coal check"], times["fieldplan check"])
        if ours_d is not None and coal_d is not None:
            row["distance_configs_per_s"] = row["all_pairs_configs_per_s"] = rate["coal distance"]
            free = np.isfinite(ours_d) & (ours_d > 0) & (coal_d > 0)
            row["max_distance_difference_m"] = (
                float(np.max(np.abs(ours_d[free] - coal_d[free]))) if free.any() else None
            )
            ratios["distance vs coal"] = median_ratio(times["coal distance"], times["fieldplan distance"])
            ratios["all_pairs vs coal"] = median_ratio(times["coal distance"], times["fieldplan all_pairs"])
        rows.append(row)
    if pybullet is not None:
        rows.append({"engine": "pybullet (own shapes)", "check_configs_per_s": pybullet,
                     "agreement": agreement["pybullet"]})
    if threads > 1:
        ratios["check, all threads vs 1"] = median_ratio(scaling["check"], scaling["check, threads"])
        if distances:
            ratios["distance, all threads vs 1"] = median_ratio(scaling["distance"], scaling["distance, threads"])
    machine = median_ratio(scaling["loop"], scaling["loop, threads"]) if threads > 1 else None
    return {
        "robot": str(robot) if robot in robot_names() else checker.robot.name,
        "urdf": str(urdf),
        "n": n,
        "seed": seed,
        "rounds": rounds,
        "thread_rounds": thread_rounds if threads > 1 else 0,
        "n_pairs": len(checker.pairs("self")),
        "fraction_colliding": float(ours_hits.mean()),
        "rows": rows,
        "ratios": ratios,
        "machine_scaling": machine,
        "skipped": skipped,
    }


def format_table(result: dict[str, Any]) -> str:
    """Human-readable table of :func:`run_self_collision_bench` output."""
    title = (
        f"self-collision benchmark: robot {result['robot']!r}, {result['n']} random configurations "
        f"(seed {result['seed']}), {result['n_pairs']} active pairs, "
        f"median of {result['rounds']} interleaved rounds, "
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
    for name, ratio in result["ratios"].items():  # thread speed-ups with two decimals: their target is 1.7x
        lines.append(f"fieldplan {name}: {ratio:.2f}x" if "threads" in name else f"fieldplan {name}: {ratio:.1f}x")
    if result.get("machine_scaling") is not None:
        lines.append(f"machine ceiling: a compute-only loop as long as the serial check, all threads vs 1: "
                     f"{result['machine_scaling']:.2f}x")
        lines.append(f"(all threads vs 1: median of {result['thread_rounds']} rounds of a serial then a parallel call)")
    for name, why in result["skipped"].items():
        lines.append(f"{name}: skipped ({why})")
    return "\n".join(lines)
