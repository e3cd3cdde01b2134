"""Jobs described by data: which robot, which scenes, which work.

A job holds only paths, names and numbers (never a live checker), so it can be
written to a dataset's manifest as JSON, compared with the job that wrote a
dataset, and sent to any worker. :func:`job_to_dict` / :func:`job_from_dict`
convert both ways.

Sources of scenes and problems:

* :class:`MBMArchive` -- a MotionBenchMaker ``.tar.bz2`` archive; keys
  ``"family/NNNN"`` (e.g. ``"box/0003"``), selected by ``families``,
  ``limit`` (per family) or an explicit list of ``keys``.
* :class:`SceneFiles` -- MoveIt planning-scene YAML files; keys are the file
  stems. No file at all means one empty scene, keyed ``"empty"``
  (self-collision only).
* :class:`RequestFiles` -- for plans: every MoveIt motion request planned in
  every scene file; keys ``"scene_stem/request_stem"``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from .errors import JobSpecError

__all__ = [
    "LabelJob",
    "MBMArchive",
    "PlanJob",
    "RequestFiles",
    "RobotSpec",
    "SceneFiles",
    "job_from_dict",
    "job_to_dict",
]


@dataclass(frozen=True)
class RobotSpec:
    """The robot every worker loads: ``urdf`` path, optional ``srdf`` path,
    ``package_dirs`` for ``package://`` meshes, ``padding`` [m] of the checker."""

    urdf: str
    srdf: str | None = None
    package_dirs: tuple[str, ...] = ()
    padding: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "urdf", str(self.urdf))
        if self.srdf is not None:
            object.__setattr__(self, "srdf", str(self.srdf))
        object.__setattr__(self, "package_dirs", tuple(str(p) for p in self.package_dirs))
        if not (isinstance(self.padding, (int, float)) and math.isfinite(self.padding)
                and self.padding >= 0):
            raise JobSpecError(f"robot padding must be a finite distance >= 0 m, got {self.padding!r}")
        object.__setattr__(self, "padding", float(self.padding))


@dataclass(frozen=True)
class MBMArchive:
    """Problems (or their scenes) of a MotionBenchMaker archive at ``path``.

    ``families``: names without ``_panda`` (default all); ``limit``: at most this
    many per family, lowest indices first; ``keys``: exactly these
    ``"family/NNNN"`` problems (then ``families`` and ``limit`` must be unset).
    """

    path: str
    families: tuple[str, ...] | None = None
    limit: int | None = None
    keys: tuple[str, ...] | None = None

    def __post_init__(self):
        object.__setattr__(self, "path", str(self.path))
        for name in ("families", "keys"):
            value = getattr(self, name)
            if value is not None:
                if isinstance(value, str):
                    value = (value,)
                object.__setattr__(self, name, tuple(str(v) for v in value))
        if self.limit is not None and (isinstance(self.limit, bool) or not isinstance(self.limit, int)
                                       or self.limit < 1):
            raise JobSpecError(f"limit must be a positive number of problems per family, got {self.limit!r}")
        if self.keys is not None and (self.families is not None or self.limit is not None):
            raise JobSpecError("give either keys or families/limit of an MBM archive, not both")


@dataclass(frozen=True)
class SceneFiles:
    """MoveIt planning-scene YAML files (keys: file stems); none means one empty scene."""

    paths: tuple[str, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "paths", tuple(str(p) for p in self.paths))


@dataclass(frozen=True)
class RequestFiles:
    """Every motion request of ``requests`` planned in every scene of ``scenes`` (YAML paths)."""

    scenes: tuple[str, ...]
    requests: tuple[str, ...]

    def __post_init__(self):
        object.__setattr__(self, "scenes", tuple(str(p) for p in self.scenes))
        object.__setattr__(self, "requests", tuple(str(p) for p in self.requests))
        if not self.scenes or not self.requests:
            raise JobSpecError("a plan job from files needs at least one scene and one request")


def _positive_int(value, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise JobSpecError(f"{what} must be a positive integer, got {value!r}")
    return value


def _seed(value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise JobSpecError(f"seed must be a non-negative integer, got {value!r}")
    return value


@dataclass(frozen=True)
class LabelJob:
    """Label ``n`` configurations per scene, drawn uniformly within the joint limits.

    Each label: collision verdict, minimum signed distance [m], the pair of
    bodies realising it and its witness points. ``chunk_size``: configurations
    per chunk (one Parquet file, one task); ``seed``: the job's seed, from which
    every chunk's sampling seed is derived with the chunk's index.
    """

    robot: RobotSpec
    scenes: MBMArchive | SceneFiles = field(default_factory=SceneFiles)
    n: int = 1000
    seed: int = 0
    chunk_size: int = 20_000

    def __post_init__(self):
        _positive_int(self.n, "n (configurations per scene)")
        _positive_int(self.chunk_size, "chunk_size")
        _seed(self.seed)
        if not isinstance(self.scenes, (MBMArchive, SceneFiles)):
            raise JobSpecError(f"scenes of a label job must be MBMArchive or SceneFiles, got {self.scenes!r}")


@dataclass(frozen=True)
class PlanJob:
    """Plan every problem of ``problems`` with :func:`fieldplan.plan`.

    ``chunk_size``: problems per chunk; ``seed``: the job's seed, from which each
    problem's planner seed is derived with the problem's position in the job.
    ``time_limit`` [s] and ``max_iterations``: the planner's budget per problem
    (a run stopped by the clock is the one kind that may differ between runs:
    datasets meant to be reproduced should let ``max_iterations`` bind).
    ``options``: further keyword options of :func:`fieldplan.plan`, as
    ``((name, value), ...)`` of plain numbers and booleans.
    """

    robot: RobotSpec
    problems: MBMArchive | RequestFiles
    seed: int = 0
    chunk_size: int = 16
    time_limit: float = 10.0
    max_iterations: int = 100_000
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self):
        _positive_int(self.chunk_size, "chunk_size")
        _positive_int(self.max_iterations, "max_iterations")
        _seed(self.seed)
        if not (isinstance(self.time_limit, (int, float)) and not isinstance(self.time_limit, bool)
                and math.isfinite(self.time_limit) and self.time_limit > 0):
            raise JobSpecError(f"time_limit must be a positive number of seconds, got {self.time_limit!r}")
        if not isinstance(self.problems, (MBMArchive, RequestFiles)):
            raise JobSpecError(f"problems of a plan job must be MBMArchive or RequestFiles, got {self.problems!r}")
        opts = dict(self.options)
        reserved = sorted({"seed", "time_limit", "max_iterations"} & set(opts))
        if reserved:
            raise JobSpecError(f"plan options {reserved} are fields of the job itself, not options")
        object.__setattr__(self, "options", tuple(sorted(opts.items())))

    def plan_options(self) -> dict[str, Any]:
        """Keyword options of :func:`fieldplan.plan` shared by every problem (no seed)."""
        return {"time_limit": float(self.time_limit), "max_iterations": self.max_iterations,
                **dict(self.options)}


_SOURCES = {cls.__name__: cls for cls in (MBMArchive, SceneFiles, RequestFiles)}
_JOBS = {"label": LabelJob, "plan": PlanJob}


def job_kind(job) -> str:
    """``"label"`` or ``"plan"``."""
    for kind, cls in _JOBS.items():
        if isinstance(job, cls):
            return kind
    raise JobSpecError(f"not a fieldplan job: {job!r} (expected LabelJob or PlanJob)")


def job_to_dict(job) -> dict:
    """The job as plain JSON-ready data: ``{"kind": ..., ...fields, source with its "type"}``."""
    doc = {"kind": job_kind(job)}
    for f in fields(job):
        value = getattr(job, f.name)
        if isinstance(value, RobotSpec):
            value = asdict(value)
        elif type(value).__name__ in _SOURCES:
            value = {"type": type(value).__name__, **asdict(value)}
        elif f.name == "options":
            value = [list(kv) for kv in value]
        doc[f.name] = value
    return doc


def job_from_dict(doc: dict):
    """Inverse of :func:`job_to_dict`; :class:`JobSpecError` naming what is malformed."""
    if not isinstance(doc, dict) or doc.get("kind") not in _JOBS:
        raise JobSpecError(f"a job document needs kind 'label' or 'plan', got {doc!r:.200}")
    cls = _JOBS[doc["kind"]]
    kwargs = {}
    try:
        for f in fields(cls):
            if f.name not in doc:
                continue
            value = doc[f.name]
            if f.name == "robot":
                value = RobotSpec(**{**value, "package_dirs": tuple(value.get("package_dirs", ()))})
            elif f.name in ("scenes", "problems"):
                kind = value.get("type")
                if kind not in _SOURCES:
                    raise JobSpecError(f"{f.name}: unknown source type {kind!r}; known: {sorted(_SOURCES)}")
                value = _SOURCES[kind](**{k: v for k, v in value.items() if k != "type"})
            elif f.name == "options":
                value = tuple(tuple(kv) for kv in value)
            kwargs[f.name] = value
        return cls(**kwargs)
    except TypeError as exc:
        raise JobSpecError(f"malformed {doc['kind']} job document: {exc}") from exc
