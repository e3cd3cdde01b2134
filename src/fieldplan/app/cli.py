"""The ``fieldplan`` command line: ``demo``, ``info``, ``check``, ``plan``, ``bench``, ``batch``.

Split for testing: :func:`parse_args` builds the namespace, :func:`main`
runs one command and returns the exit status, :func:`run` is the console
entry point (``sys.exit(main())``).

Exit status, as grep and diff use it: 0 the answer is yes (``check``: no
collision; ``plan``/``demo``: a path was found; ``demo --moving``: the arm is
at the goal at the end), 1 the answer is no (``check``: a configuration
collides; ``plan``/``demo``: no path; ``demo --moving``: not at the goal), 2 no
answer: a usage error (unknown option, unparsable number) or an error of the
input (missing or invalid file, bad configuration). Errors print one line
``fieldplan: error: ...`` to stderr (with ``--json`` also a JSON object
``{"error": {"type": ..., "message": ...}}`` on stdout); ``--debug`` adds the
traceback. The library's warnings are shown on stderr as
``fieldplan: warning: ...``. This is the only fieldplan module that prints.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
import traceback
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

import numpy as np

PROG = "fieldplan"

#: Exit status: the answer is yes (no collision, a path found).
EXIT_OK = 0
#: Exit status: the answer is no (a collision, no path).
EXIT_NO = 1
#: Exit status: no answer (usage error, or an error of the input).
EXIT_ERROR = 2


class UsageError(Exception):
    """Bad command-line usage (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse that raises :class:`UsageError` instead of printing usage and exiting."""

    def error(self, message: str):
        raise UsageError(f"{message} (see '{self.prog} --help')")


# ------------------------------------------------------------------ helpers


def _floats(tokens: Sequence[str] | None, what: str) -> np.ndarray | None:
    """Numbers from ``--q 0.1 0.2`` or ``--q "0.1,0.2"`` (or a mix), as float64."""
    if tokens is None:
        return None
    parts = [p for tok in tokens for p in tok.replace(",", " ").split()]
    if not parts:
        raise UsageError(f"{what} needs at least one number")
    try:
        values = np.array([float(p) for p in parts], dtype=float)
    except ValueError:
        bad = next(p for p in parts if not _is_float(p))
        raise UsageError(f"{what}: {bad!r} is not a number") from None
    return values


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _joint_dict(text: str, what: str) -> dict[str, float]:
    """``"joint1=0.1,joint2=-0.3"`` -> ``{"joint1": 0.1, "joint2": -0.3}``."""
    out: dict[str, float] = {}
    for item in (t for t in text.replace(" ", ",").split(",") if t):
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{what}: expected joint=value, got {item!r}")
        if not _is_float(value):
            raise UsageError(f"{what}: value {value!r} of joint {name!r} is not a number")
        if name in out:
            raise UsageError(f"{what}: joint {name!r} given twice")
        out[name] = float(value)
    if not out:
        raise UsageError(f"{what} needs at least one joint=value")
    return out


def _configuration(robot, values: np.ndarray | None, mapping: dict | None, what: str) -> np.ndarray:
    """One configuration (n_dof,) from a value list or a name -> value mapping."""
    from ..errors import ConfigurationError

    if mapping is not None:
        q = robot.kinematics.as_configuration(mapping)
    elif values is None:
        raise UsageError(f"{what} needs joint values")
    else:
        if values.shape != (robot.n_dof,):
            raise ConfigurationError(
                f"{what} has {values.size} value(s); robot {robot.name!r} needs {robot.n_dof}, "
                f"for joints {list(robot.actuated_joint_names)}"
            )
        q = robot.kinematics.as_configuration(values)
    if q.shape != (robot.n_dof,):
        raise ConfigurationError(
            f"{what} must give {robot.n_dof} values for joints {list(robot.actuated_joint_names)}, "
            f"got {q.size}"
        )
    return q


def _plain(x: Any) -> Any:
    """``x`` with numpy types, paths, enums and tuples turned into JSON-ready Python values."""
    import enum

    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, set, frozenset)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return _plain(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, enum.Enum):
        return x.name.lower() if not isinstance(x.value, str) else x.value
    if isinstance(x, Path):
        return str(x)
    return x


def _print_json(doc: dict) -> None:
    print(json.dumps(_plain(doc), indent=2))


def _fmt_vec(v, digits: int = 4) -> str:
    return "(" + ", ".join(f"{float(x):.{digits}f}" for x in v) + ")"


def _fmt_dist(d: float) -> str:
    return "inf (nothing to check)" if not math.isfinite(d) else f"{d:.4f} m"


class Progress:
    """A progress bar on stderr: tqdm when importable, else a small built-in one.

    Silent unless ``enabled`` (by default: stderr is a terminal).
    """

    def __init__(self, desc: str, total: float = 1.0, enabled: bool | None = None):
        self.enabled = _stderr_is_tty() if enabled is None else enabled
        self.total = total
        self.n = 0.0
        self.desc = desc
        self._bar = None
        self._last = -1
        if self.enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self._bar = tqdm(total=total, desc=desc, file=sys.stderr, leave=False,
                                 bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}")

    def update_to(self, value: float, stage: str | None = None) -> None:
        if not self.enabled:
            return
        value = min(max(value, self.n), self.total)
        if self._bar is not None:
            if stage:
                self._bar.set_description_str(f"{self.desc}: {stage}", refresh=False)
            self._bar.update(value - self.n)
        else:
            pct = int(100 * value / self.total) if self.total else 100
            if pct != self._last:
                width = 30
                fill = int(width * pct / 100)
                label = f"{self.desc}: {stage}" if stage else self.desc
                sys.stderr.write(f"\r{label[:40]:<40} [{'#' * fill}{'.' * (width - fill)}] {pct:3d}%")
                sys.stderr.flush()
                self._last = pct
        self.n = value

    def callback(self, stage: str, fraction: float) -> None:
        self.update_to(fraction * self.total, stage)

    def close(self) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        else:
            sys.stderr.write("\r" + " " * 80 + "\r")
            sys.stderr.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def _existing(path, what: str) -> Path:
    """``path`` as a Path, or :class:`~fieldplan.errors.MissingFileError` naming ``what``."""
    from ..errors import MissingFileError

    p = Path(path)
    if not p.is_file():
        raise MissingFileError(f"{what} file not found: {p}")
    return p


def _checker(args, scene=None, *, joint_limits: Literal["raise", "ignore"] = "raise"):
    from ..collision.checker import CollisionChecker

    robot = _existing(args.robot, "URDF")
    srdf = getattr(args, "srdf", None)
    return CollisionChecker(
        robot,
        package_dirs=getattr(args, "package_dir", None) or None,
        srdf=None if srdf is None else _existing(srdf, "SRDF"),
        padding=getattr(args, "padding", 0.0) or 0.0,
        scene=scene,
        joint_limits=joint_limits,
        strict=getattr(args, "strict", False),
    )


def _scene(path):
    if path is None:
        return None
    from ..io.moveit import load_planning_scene

    return load_planning_scene(_existing(path, "scene"))


# ------------------------------------------------------------------ info


def cmd_info(args) -> int:
    checker = _checker(args)
    robot = checker.robot
    report = checker.report()
    doc = {
        "robot": robot.name,
        "source": robot.source,
        "root": robot.root,
        "n_dof": robot.n_dof,
        "links": list(robot.link_names),
        "joints": [
            {
                "name": j.name,
                "type": j.type.value,
                "parent": j.parent,
                "child": j.child,
                "axis": list(j.axis),
                "lower": None if j.limit is None else j.limit.lower,
                "upper": None if j.limit is None else j.limit.upper,
                "actuated": j.is_actuated,
                "mimic": None if j.mimic is None else {
                    "joint": j.mimic.joint, "multiplier": j.mimic.multiplier, "offset": j.mimic.offset
                },
            }
            for j in robot.joints
        ],
        "geometry": [
            {
                "link": g.link,
                "source": g.source,
                "kinds": list(g.kinds),
                "hull_vertices": g.n_hull_vertices,
                "degenerate": g.degenerate,
                "skipped": list(g.skipped),
            }
            for g in report.links
        ],
        "without_geometry": list(report.without_geometry),
        "active_pairs": [list(p) for p in report.active_pairs],
        "skipped_pairs": [
            {"a": s.a, "b": s.b, "reason": s.reason.value, "detail": s.detail}
            for s in report.skipped_pairs
        ],
    }
    if args.json:
        _print_json(doc)
        return EXIT_OK
    print(f"robot {robot.name!r} from {robot.source}")
    print(f"  root link {robot.root!r}, {len(robot.links)} links, {len(robot.joints)} joints, "
          f"{robot.n_dof} actuated (joint order of every q)")
    print(f"links: {', '.join(robot.link_names)}")
    print("joints:")
    for j in doc["joints"]:
        unit = "m" if j["type"] == "prismatic" else "rad"
        if j["type"] == "fixed":
            lim = "-"
        elif j["type"] == "continuous" or j["lower"] is None:
            lim = "unlimited"
        else:
            lim = f"[{j['lower']:.4f}, {j['upper']:.4f}] {unit}"
        extra = "" if j["actuated"] or j["type"] == "fixed" else f" (mimics {j['mimic']['joint']})"
        axis = _fmt_vec(j["axis"], 3) if j["type"] != "fixed" else "-"
        print(f"  {j['name']:<22} {j['type']:<10} axis {axis:<22} limits {lim:<26} "
              f"{j['parent']} -> {j['child']}{extra}")
    print("collision geometry (one convex hull per link):")
    for g in doc["geometry"]:
        kinds = ", ".join(g["kinds"]) or "-"
        notes = [g["degenerate"]] if g["degenerate"] else []
        notes += [f"skipped {s}" for s in g["skipped"]]
        verts = f"{g['hull_vertices']:>4} hull vertices" if g["source"] != "none" else "   no geometry (not checked)"
        print(f"  {g['link']:<22} {g['source']:<9} {kinds:<28} {verts}"
              + (f"  [{'; '.join(notes)}]" if notes else ""))
    print(f"active collision pairs ({len(doc['active_pairs'])}):")
    for a, b in doc["active_pairs"]:
        print(f"  {a} - {b}")
    print(f"skipped collision pairs ({len(doc['skipped_pairs'])}):")
    for s in doc["skipped_pairs"]:
        detail = f": {s['detail']}" if s["detail"] else ""
        print(f"  {s['a']} - {s['b']}  ({s['reason']}{detail})")
    if doc["without_geometry"]:
        print(f"links without collision geometry: {', '.join(doc['without_geometry'])}")
    return EXIT_OK


# ------------------------------------------------------------------ check


def _distance_doc(d) -> dict:
    return {
        "distance": d.distance,
        "pair": list(d.pair) if d.pair else None,
        "point_a": d.point_a,
        "point_b": d.point_b,
        "in_collision": d.in_collision,
    }


def cmd_check(args) -> int:
    has_q = args.q is not None or args.q_dict is not None
    if has_q == (args.batch is not None):
        raise UsageError("give exactly one of --q / --q-dict (one configuration) or --batch FILE.npy")
    if args.q is not None and args.q_dict is not None:
        raise UsageError("give --q or --q-dict, not both")
    values = _floats(args.q, "--q")
    mapping = _joint_dict(args.q_dict, "--q-dict") if args.q_dict is not None else None
    Q = _load_batch(args.batch) if args.batch is not None else None
    scene = _scene(args.scene)
    checker = _checker(args, scene, joint_limits="ignore" if args.ignore_limits else "raise")
    robot = checker.robot
    head = {
        "robot": robot.name,
        "joint_names": list(robot.actuated_joint_names),
        "scene": args.scene,
        "n_obstacles": 0 if scene is None else len(scene),
        "padding": checker.padding,
        "n_pairs": len(checker.pairs()),
    }
    if Q is None:
        return _check_one(args, checker, _configuration(robot, values, mapping, "--q"), head)
    return _check_many(args, checker, Q, head)


def _load_batch(path) -> np.ndarray:
    from ..errors import ConfigurationError

    p = _existing(path, "batch")
    try:
        Q = np.load(p, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ConfigurationError(f"cannot read {p} as a .npy array: {exc}") from None
    if not np.issubdtype(Q.dtype, np.number):
        raise ConfigurationError(f"{p} holds {Q.dtype} data, expected numbers")
    return np.asarray(Q, dtype=float)


def _check_one(args, checker, q: np.ndarray, head: dict) -> int:
    hit = checker.check_collision(q)
    pairs = checker.colliding_pairs(q)
    d = checker.distance(q)
    doc = {**head, "q": q, "in_collision": hit, "colliding_pairs": [list(p) for p in pairs],
           "min_distance": _distance_doc(d)}
    status = EXIT_NO if hit else EXIT_OK
    if args.json:
        _print_json(doc)
        return status
    scene = f"{head['n_obstacles']} obstacles from {head['scene']}" if head["scene"] else "no scene"
    print(f"robot {head['robot']!r}, {len(q)} joints, {scene}, padding {checker.padding:.4f} m, "
          f"{head['n_pairs']} pairs checked")
    print(f"q [rad] = {_fmt_vec(q)}")
    print(f"in collision: {'YES' if hit else 'no'}")
    if pairs:
        print(f"colliding pairs ({len(pairs)}): " + ", ".join(f"{a} - {b}" for a, b in pairs))
    print(f"minimum distance: {_fmt_dist(d.distance)}"
          + (f" between {d.pair[0]} and {d.pair[1]}" if d.pair else ""))
    if d.pair:
        print(f"  witness on {d.pair[0]}: {_fmt_vec(d.point_a)} m (world)")
        print(f"  witness on {d.pair[1]}: {_fmt_vec(d.point_b)} m (world)")
    return status


def _check_many(args, checker, Q: np.ndarray, head: dict) -> int:
    from ..errors import ConfigurationError

    n_dof = checker.robot.n_dof
    if Q.ndim == 1 and Q.shape == (n_dof,):
        Q = Q[None]
    if Q.ndim != 2 or Q.shape[1] != n_dof:
        raise ConfigurationError(
            f"--batch array has shape {Q.shape}; expected (N, {n_dof}) for joints "
            f"{list(checker.robot.actuated_joint_names)}"
        )
    checker.check_batch(Q[:1])  # warm caches outside the timing
    checker.distance_batch(Q[:1])
    chunk = 2048
    starts = range(0, len(Q), chunk)
    hits = np.zeros(len(Q), dtype=bool)
    dists = np.full(len(Q), np.inf)
    t_check = t_dist = 0.0
    with Progress("check", total=len(Q)) as bar:
        for s in starts:
            part = Q[s : s + chunk]
            t0 = time.perf_counter()
            hits[s : s + len(part)] = checker.check_batch(part)
            t1 = time.perf_counter()
            dists[s : s + len(part)] = checker.distance_batch(part).distances
            t2 = time.perf_counter()
            t_check += t1 - t0
            t_dist += t2 - t1
            bar.update_to(s + len(part))
    n = len(Q)
    finite = dists[np.isfinite(dists)]
    doc = {
        **head,
        "batch": args.batch,
        "n_configs": n,
        "n_colliding": int(hits.sum()),
        "n_free": int(n - hits.sum()),
        "fraction_colliding": float(hits.mean()) if n else 0.0,
        "min_distance": float(finite.min()) if len(finite) else None,
        "median_distance": float(np.median(finite)) if len(finite) else None,
        "check_seconds": t_check,
        "distance_seconds": t_dist,
        "check_configs_per_s": n / t_check if t_check > 0 else None,
        "distance_configs_per_s": n / t_dist if t_dist > 0 else None,
        "colliding_indices": np.flatnonzero(hits)[:100],
    }
    status = EXIT_NO if hits.any() else EXIT_OK
    if args.json:
        _print_json(doc)
        return status
    print(f"robot {head['robot']!r}, {n} configurations from {args.batch}, "
          f"{head['n_obstacles']} obstacles, padding {checker.padding:.4f} m, {head['n_pairs']} pairs")
    pct = 100.0 * doc["fraction_colliding"]
    print(f"in collision: {doc['n_colliding']} ({pct:.1f}%), free: {doc['n_free']}")
    if doc["min_distance"] is not None:
        print(f"minimum distance: {doc['min_distance']:.4f} m, median {doc['median_distance']:.4f} m")
    if doc["check_configs_per_s"]:
        print(f"throughput: check_batch {doc['check_configs_per_s']:,.0f} configs/s, "
              f"distance_batch {doc['distance_configs_per_s']:,.0f} configs/s")
    return status


# ------------------------------------------------------------------ plan / demo


def _plan_doc(result, *, path=None) -> dict:
    """Plain dict of a PlanResult (every public field the planner provides)."""
    import dataclasses

    if dataclasses.is_dataclass(result):
        fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(result)}
    else:  # pragma: no cover - the planner returns a dataclass
        fields = {k: v for k, v in vars(result).items() if not k.startswith("_")}
    doc = {k: v for k, v in fields.items() if k != "path"}
    P = np.asarray(result.path if path is None else path)
    doc["n_path_points"] = len(P)
    doc["path"] = P
    return doc


def _status_name(status) -> str:
    name = getattr(status, "name", None)
    return str(name if name is not None else status).lower()


def _print_plan_summary(result, extra: dict | None = None) -> None:
    def get(name: str, default: Any = None) -> Any:
        return getattr(result, name, default)

    print(f"status: {_status_name(get('status'))}" + (f" ({get('message')})" if get("message") else ""))
    if get("wall_time") is not None:
        print(f"planning time: {get('wall_time'):.3f} s, {get('iterations')} iterations")
    raw, smooth = get("raw_path_length"), get("path_length")
    if _plan_succeeded(result):  # a failed plan has no path to measure
        if raw is not None and smooth is not None:
            print(f"path length: {raw:.4f} rad before smoothing, {smooth:.4f} rad after "
                  f"({len(np.asarray(result.path))} points)")
        if get("min_clearance") is not None:
            print(f"minimum clearance: {_fmt_dist(get('min_clearance'))}")
    print(f"local minima: met {get('local_minima_met')}, escaped {get('local_minima_escaped')}")
    print(f"queries: {get('n_collision_queries')} collision, {get('n_distance_queries')} distance")
    for k, v in (extra or {}).items():
        print(f"{k}: {v}")


def _plan_succeeded(result) -> bool:
    status = getattr(result, "status", None)
    ok = getattr(result, "success", None)
    if ok is not None:
        return bool(ok)
    return _status_name(status) in ("success", "succeeded", "solved", "reached")


def _clamped(robot, q: np.ndarray, what: str) -> np.ndarray:
    """``q`` moved onto the joint limits it exceeds, with a warning naming each joint moved."""
    from ..errors import warn

    lo, hi = robot.lower_limits, robot.upper_limits
    out = np.clip(q, lo, hi)
    moved = [f"{n}: {a:.6g} -> {b:.6g}" for n, a, b in zip(robot.actuated_joint_names, q, out) if a != b]
    if moved:
        warn(f"{what} clamped onto the joint limits: {', '.join(moved)}")
    return out


def _plan_endpoints(args, robot, srdf) -> tuple[np.ndarray, np.ndarray, str | list[str] | None]:
    """Start and goal (n_dof,) from --request or --start/--goal, clamped with --clamp-limits,
    and the planning group: --group (a name, or joint names with commas), else the request's."""
    group: str | list[str] | None = None
    if args.request is not None:
        from ..io.moveit import load_motion_request

        req = load_motion_request(_existing(args.request, "motion request"), robot)
        start, goal = np.array(req.start), np.array(req.goal)
        group = req.group_name
        if group is not None and srdf is None:
            from ..errors import FieldplanWarning

            warnings.warn(f"the request's group {group!r} needs --srdf to be resolved; "
                          "planning with every actuated joint", FieldplanWarning, stacklevel=2)
            group = None
    else:
        start = _configuration(robot, _floats(args.start, "--start"), None, "--start")
        goal = _configuration(robot, _floats(args.goal, "--goal"), None, "--goal")
    if args.group is not None:
        names = [n.strip() for n in args.group.split(",") if n.strip()]
        if not names:
            raise UsageError(f"--group needs a planning group name or joint names, got {args.group!r}")
        groups = {g.name for g in srdf.groups} if srdf is not None else set()
        one_joint = len(names) == 1 and names[0] not in groups and names[0] in robot.actuated_joint_names
        group = names if "," in args.group or one_joint else names[0]
    if args.clamp_limits:
        start, goal = _clamped(robot, start, "start"), _clamped(robot, goal, "goal")
    return start, goal, group


def cmd_plan(args) -> int:
    from .demo import certify, run_planner, write_path_outputs

    if args.request is not None and (args.start is not None or args.goal is not None):
        raise UsageError("give --request or --start/--goal, not both")
    if args.request is None and (args.start is None or args.goal is None):
        raise UsageError("give --start and --goal, or --request REQUEST.yaml")
    if args.time_limit is not None and not args.time_limit > 0:
        raise UsageError(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    checker = _checker(args, _scene(args.scene))
    robot = checker.robot
    start, goal, group = _plan_endpoints(args, robot, checker.srdf)
    out = Path(args.out)
    cert: dict | None = None
    files: dict[str, Path] = {}
    with Progress("plan", total=1.0) as bar:
        bar.update_to(0.0, "planning")
        result = run_planner(checker, start, goal, seed=args.seed, time_limit=args.time_limit, group=group)
        ok = _plan_succeeded(result)
        path = np.atleast_2d(np.asarray(result.path, dtype=float))
        if ok:  # a failed plan's path is not a path to the goal: nothing is written
            bar.update_to(0.6, "certifying")
            cert = certify(checker, path)
            bar.update_to(0.7, "writing outputs")
            files = write_path_outputs(out, checker, path, title=f"fieldplan: {robot.name}",
                                       progress=lambda s, f: bar.update_to(0.7 + 0.3 * f, s))["files"]
    if args.json:
        doc = _plan_doc(result, path=path)
        doc.update(certified=None if cert is None else cert["collision_free"], certificate=cert,
                   files=files, start=start, goal=goal, joint_names=list(robot.actuated_joint_names))
        _print_json(doc)
    else:
        if cert is not None:
            _print_plan_summary(result, {"certified collision-free": _yes(cert["collision_free"])})
            print(f"wrote {', '.join(sorted(files))} into {out}")
        else:
            _print_plan_summary(result)
            print("no path files written (the plan failed)")
    return EXIT_OK if ok else EXIT_NO


def _yes(flag: bool) -> str:
    return "yes" if flag else "NO"


#: Options of the planning demo and of ``demo --moving`` only (argparse dests); their
#: defaults are None so that giving one to the other kind of demo is a usage error.
_PLAN_DEMO_ONLY = ("seed", "time_limit", "grid")
_MOVING_DEMO_ONLY = ("scenario", "duration")
#: The ``demo --moving`` scenario by default: the arm gives way to the sphere, then reaches the goal.
DEFAULT_SCENARIO = "sphere 0.5 m/s"


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def cmd_demo(args) -> int:
    mine, others = (_MOVING_DEMO_ONLY, _PLAN_DEMO_ONLY) if args.moving else (_PLAN_DEMO_ONLY, _MOVING_DEMO_ONLY)
    given = [_option(d) for d in others if getattr(args, d) is not None]
    if given:
        kind = "the planning demo (without --moving)" if args.moving else "--moving"
        raise UsageError(f"{', '.join(given)} only applies to {kind}")
    return _moving_demo(args) if args.moving else _plan_demo(args)


def _plan_demo(args) -> int:
    from .demo import LANDSCAPE_GRID, run_demo

    grid = LANDSCAPE_GRID if args.grid is None else args.grid
    if grid < 2:
        raise UsageError(f"--grid must be at least 2, got {grid}")
    out = args.out or "fieldplan-demo"
    with Progress("demo", total=1.0) as bar:
        res = run_demo(out, seed=0 if args.seed is None else args.seed, grid=grid, max_frames=args.frames,
                       time_limit=args.time_limit, progress=bar.callback)
    result = res.plan
    ok = _plan_succeeded(result)
    if args.json:
        doc = _plan_doc(result, path=res.path)
        doc.update(
            certified=res.certified, certificate=res.certificate, files=res.files,
            timings=res.timings, demo_wall_time=res.wall_time, joint_names=list(res.joint_names),
            path_min_clearance=float(np.min(res.clearance)) if len(res.clearance) else None,
        )
        _print_json(doc)
    else:
        print("fieldplan demo: 7-DOF arm, table and open bin; start beside the bin, goal inside it")
        _print_plan_summary(result, {"certified collision-free": _yes(res.certified)})
        print(f"total demo time: {res.wall_time:.2f} s ("
              + ", ".join(f"{k} {v:.2f} s" for k, v in res.timings.items()) + ")")
        print(f"wrote {len(res.files)} files into {Path(out)}: {', '.join(sorted(res.files))}")
    return EXIT_OK if ok else EXIT_NO


def _scenario(name: str, duration: float | None):
    """The scenario called ``name``, run for ``duration`` [s] when given."""
    import dataclasses

    from .scenarios import scenarios

    sc = {s.name: s for s in scenarios()}[name]  # argparse checked the name
    if duration is None:
        return sc
    if not math.isfinite(duration) or duration < sc.dt:
        raise UsageError(f"--duration must be at least one control period ({sc.dt:g} s), got {duration:g}")
    return dataclasses.replace(sc, duration=duration)


def _goal_line(summary: dict) -> str:
    t, final = summary["time_to_goal"], summary["final_status"].replace("_", " ")
    if summary["reached"]:
        return f"goal reached: yes, first at {t:.2f} s"
    if math.isfinite(t):
        return f"goal reached: no (at the goal at {t:.2f} s, {final} at the end)"
    return f"goal reached: no ({final} at the end)"


def _clearance_line(summary: dict) -> str:
    line = (f"min certified clearance: {summary['min_clearance']:.4f} m at "
            f"{summary['min_clearance_time']:.2f} s ({summary['min_clearance_status'].replace('_', ' ')})")
    if summary["min_clearance_status"] == "blocked":
        # a blocked arm rests: its clearance shrinks only because an obstacle drives into it
        line += f"; over the ticks not blocked: {_fmt_dist(summary['min_clearance_unblocked'])}"
    return line


def _moving_demo(args) -> int:
    from .demo import run_moving_demo, scenario_summary

    scenario = _scenario(args.scenario or DEFAULT_SCENARIO, args.duration)
    out = args.out or "fieldplan-demo-moving"
    with Progress("demo --moving", total=1.0) as bar:
        res = run_moving_demo(out, scenario, max_frames=args.frames, progress=bar.callback)
    summary = scenario_summary(res.run)
    if args.json:
        _print_json({**summary, "files": res.files, "viewer_frames": len(res.ticks),
                     "timings": res.timings, "demo_wall_time": res.wall_time})
    else:
        counts = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in summary["status_counts"].items())
        print(f"fieldplan demo --moving: scenario {scenario.name!r}: {scenario.description}")
        print(f"closed loop: {summary['duration']:.2f} s at {1 / scenario.dt:g} Hz, "
              f"{summary['n_ticks']} ticks ({counts})")
        print(_goal_line(summary))
        print(_clearance_line(summary))
        print(f"blocked ticks: {summary['blocked_ticks']} of {summary['n_ticks']}")
        print(f"total demo time: {res.wall_time:.2f} s ("
              + ", ".join(f"{k} {v:.2f} s" for k, v in res.timings.items()) + ")")
        print(f"wrote {len(res.files)} files into {Path(out)}: {', '.join(sorted(res.files))} "
              f"({len(res.ticks)} viewer frames)")
    return EXIT_OK if summary["reached"] else EXIT_NO


# ------------------------------------------------------------------ bench


def cmd_bench(args) -> int:
    from .bench import format_table, run_self_collision_bench

    if args.n < 1:
        raise UsageError(f"--n must be a positive number of configurations, got {args.n}")
    with Progress("bench", total=1.0) as bar:
        res = run_self_collision_bench(robot=args.robot, n=args.n, seed=args.seed,
                                       peers=args.peers, progress=bar.callback)
    if args.json:
        _print_json(res)
    else:
        print(format_table(res))
    return EXIT_OK


# ------------------------------------------------------------------ parser


def _common() -> _Parser:
    p = _Parser(add_help=False)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show the full traceback on errors")
    return p


def _robot_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", metavar="ROBOT.urdf", help="URDF file of the robot")
    p.add_argument("--strict", action="store_true",
                   help="treat URDF/SRDF problems that otherwise only warn as errors (unknown "
                        "elements or attributes, SRDF entries naming links the robot lacks)")
    p.add_argument("--srdf", metavar="FILE", help="SRDF whose <disable_collisions> pairs are not checked")
    p.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                   help="folder holding ROS packages (or a package itself) for package:// "
                        "mesh URIs; repeat for several")


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = _Parser(
        prog=PROG,
        description="Exact convex-hull collision checking, distances and potential-field "
                    "planning for URDF robot manipulators. Units: joint values in rad "
                    "(prismatic: m), lengths in m, times in s.",
        epilog="Run 'fieldplan COMMAND --help' for the options of a command.",
        parents=[common],
    )
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"fieldplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    from .scenarios import scenarios

    names = [s.name for s in scenarios()]
    p = sub.add_parser("demo", parents=[common], help="plan the bundled demo and write pictures",
                       description="Plan the bundled 7-DOF arm from beside an open bin into it, "
                                   "certify the path and write path.npy, path.csv, landscape.png, "
                                   "joints.png, clearance.png, snapshot.png and viewer.html. With "
                                   "--moving: run a moving-obstacle scenario with the reactive "
                                   "controller and write viewer.html and clearance.png.",
                       epilog="Exit status: 0 a path was found (--moving: the arm is at the goal at "
                              "the end), 1 no path (--moving: not at the goal), 2 usage error.")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: ./fieldplan-demo, with --moving "
                        "./fieldplan-demo-moving)")
    p.add_argument("--frames", type=int, default=60, metavar="N",
                   help="most frames in viewer.html (default 60)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    g = p.add_argument_group("the planning demo (without --moving)")
    g.add_argument("--seed", type=int, default=None, help="random seed of the planner (default 0)")
    g.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="planner time budget in seconds (default: the planner's)")
    g.add_argument("--grid", type=int, default=None, metavar="N",
                   help="landscape grid points per axis (default 60; N*N field evaluations)")
    g = p.add_argument_group("the moving-obstacle demo")
    g.add_argument("--moving", action="store_true",
                   help="run a moving-obstacle scenario in closed loop with the reactive controller "
                        "(200 Hz) and write viewer.html (arm and obstacles over time) and "
                        "clearance.png (certified clearance [m] over time [s])")
    g.add_argument("--scenario", metavar="NAME", choices=names, default=None,
                   help="the scenario, one of: " + ", ".join(repr(n) for n in names)
                        + f" (default {DEFAULT_SCENARIO!r})")
    g.add_argument("--duration", type=float, default=None, metavar="S",
                   help="closed-loop time in seconds (default: the scenario's own, 8 s or more)")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("info", parents=[common], help="links, joints, hulls and collision pairs",
                       description="Print the links, joints (type, axis, limits in rad or m), "
                                   "per-link collision geometry (source, kinds, hull vertex count, "
                                   "degenerate notes) and the active and skipped collision pairs "
                                   "with reasons.")
    _robot_options(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("check", parents=[common], help="collision and distance at configurations",
                       description="Is a configuration in collision (self and scene), which pairs "
                                   "collide, and the minimum signed distance [m] with its pair and "
                                   "witness points (world frame, m). With --batch: counts and "
                                   "throughput over many configurations.",
                       epilog="Exit status: 0 no collision, 1 in collision (with --batch: at least "
                              "one configuration), 2 usage or input error.")
    _robot_options(p)
    g = p.add_argument_group("configuration (one of)")
    g.add_argument("--q", nargs="+", metavar="V",
                   help="joint values in rad (prismatic: m) in actuated-joint order "
                        "('fieldplan info' lists it): '--q 0.1 0.2 ...' or '--q \"0.1,0.2,...\"'")
    g.add_argument("--q-dict", metavar="J=V,...",
                   help="joint values by name: 'joint1=0.1,joint2=-0.3,...' (every actuated joint)")
    g.add_argument("--batch", metavar="FILE.npy",
                   help="(N, n_dof) array of configurations [rad]: counts and configs/s")
    p.add_argument("--scene", metavar="SCENE.yaml", help="MoveIt planning-scene YAML of obstacles")
    p.add_argument("--padding", type=float, default=0.0, metavar="M",
                   help="safety margin in m: closer than this counts as collision (default 0)")
    p.add_argument("--ignore-limits", action="store_true",
                   help="evaluate configurations outside the joint limits instead of failing")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("plan", parents=[common], help="plan a path with the potential-field planner",
                       description="Plan a collision-free joint-space path, print the result and, "
                                   "when a path was found, write path.npy, path.csv, joints.png, "
                                   "clearance.png and viewer.html into --out. A start or goal "
                                   "outside the joint limits gives the status out_of_joint_limits "
                                   "naming the joint.",
                       epilog="Exit status: 0 a path was found, 1 no path (the status says why; "
                              "nothing is written), 2 usage or input error.")
    _robot_options(p)
    p.add_argument("--scene", metavar="SCENE.yaml", help="MoveIt planning-scene YAML of obstacles")
    p.add_argument("--start", nargs="+", metavar="V", help="start configuration [rad], like --q of check")
    p.add_argument("--goal", nargs="+", metavar="V", help="goal configuration [rad], like --q of check")
    p.add_argument("--request", metavar="REQUEST.yaml",
                   help="MoveIt motion-plan request YAML with start state and joint goal "
                        "(instead of --start/--goal)")
    p.add_argument("--group", metavar="NAME",
                   help="plan for this SRDF planning group, or these (comma-separated) joints, "
                        "holding the others at their start values (default: the request's "
                        "group_name, else every actuated joint)")
    p.add_argument("--clamp-limits", action="store_true",
                   help="move a start or goal that lies outside the joint limits onto the "
                        "nearest limit (a warning names each joint moved) instead of failing "
                        "with out_of_joint_limits; a path outside the limits is never planned")
    p.add_argument("--out", metavar="DIR", default="fieldplan-plan",
                   help="output folder (default: ./fieldplan-plan)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the planner (default 0)")
    p.add_argument("--time-limit", type=float, default=None, metavar="S",
                   help="planner time budget in seconds (default: the planner's)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("bench", parents=[common], help="self-collision benchmark against peers",
                       description="Time fieldplan check_batch and distance_batch on N random "
                                   "configurations (one thread) against the installed peers on the "
                                   "same configurations and hulls: coal + pinocchio, pybullet. "
                                   "Prints configs/s, ratios and agreement.")
    p.add_argument("--n", type=int, default=2000, metavar="N",
                   help="random configurations within the joint limits (default 2000)")
    from .bench import robot_names

    p.add_argument("--robot", choices=robot_names(), default="demo",
                   help="demo: the bundled arm (default); panda, ur5: from example-robot-data "
                        "(with their SRDF)")
    p.add_argument("--peers", nargs="*", choices=("coal", "pybullet"), default=None,
                   help="peers to run (default: every installed one)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the configurations")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_bench)

    from .batch_cli import add_batch_parser

    add_batch_parser(sub, common)
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse ``argv`` (default ``sys.argv[1:]``); raises :class:`UsageError` on bad usage."""
    parser = build_parser()
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if getattr(args, "command", None) is None:
        raise UsageError("a command is required: demo, info, check, plan, bench or batch (see 'fieldplan --help')")
    if not hasattr(args, "debug"):
        args.debug = False
    return args


def _error(message: str) -> None:
    text = " ".join(str(message).split()) or "unknown error"
    print(f"{PROG}: error: {text}", file=sys.stderr)


@contextmanager
def _library_warnings_on_stderr() -> Iterator[None]:
    """Show the library's warnings and log records (WARNING and up) on stderr, each one."""
    from ..errors import FieldplanWarning

    class _Format(logging.Formatter):
        def format(self, record: logging.LogRecord) -> str:
            return f"{PROG}: {record.levelname.lower()}: {record.getMessage()}"

    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(logging.WARNING)
    handler.setFormatter(_Format())
    logger = logging.getLogger("fieldplan")
    logger.addHandler(handler)
    with warnings.catch_warnings():  # restores the filters and showwarning on exit
        warnings.simplefilter("always", FieldplanWarning)
        default_show = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, FieldplanWarning):
                print(f"{PROG}: warning: {message}", file=sys.stderr)
            else:
                default_show(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        try:
            yield
        finally:
            logger.removeHandler(handler)


def _report(exc: BaseException, *, debug: bool, as_json: bool) -> None:
    """One ``fieldplan: error: ...`` line on stderr; with ``--json`` also a JSON object on stdout."""
    if debug:
        traceback.print_exc()
    message = " ".join(_describe(exc).split()) or type(exc).__name__
    _error(message)
    if as_json:
        print(json.dumps({"error": {"type": type(exc).__name__, "message": message}}, indent=2))


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``fieldplan`` command; return the exit status (0 yes, 1 no, 2 error)."""
    from ..errors import FieldplanError

    argv = list(sys.argv[1:] if argv is None else argv)
    debug, as_json = "--debug" in argv, "--json" in argv
    with _library_warnings_on_stderr():
        try:
            args = parse_args(argv)
            return int(args.func(args))
        except SystemExit as exc:  # --help / --version
            return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_ERROR
        except BrokenPipeError:  # e.g. `fieldplan info ... --json | head`: stop quietly
            import os

            try:
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            except (OSError, ValueError):
                pass
            return EXIT_ERROR
        except (UsageError, FieldplanError, OSError, ValueError, ImportError) as exc:
            # OSError, ValueError: what numpy, yaml or the file system raise past the library
            _report(exc, debug=debug, as_json=as_json)
            return EXIT_ERROR
        except KeyboardInterrupt:
            _error("interrupted")
            return 130


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.strerror or 'cannot open file'}: {exc.filename}"
    return str(exc) or type(exc).__name__


def run() -> None:
    """Console entry point: ``sys.exit(main())``."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    run()
