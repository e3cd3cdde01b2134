"""From a job to its chunks, on the client, before any work is sent.

:func:`resolve_job` checks everything a worker would trip over -- the robot
files load, every scene parses, every requested key exists, every request
maps onto the robot -- and raises a typed error naming the offending element.
It returns a :class:`ResolvedJob`: the chunks as plain data (scene documents,
start/goal vectors, seeds), and the job's fingerprint, which the dataset's
manifest keeps so that a rerun can tell its own chunks from another job's.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..errors import SceneError
from .errors import JobSpecError, UnknownSceneError
from .jobs import (
    LabelJob,
    MBMArchive,
    PlanJob,
    RobotSpec,
    job_kind,
    job_to_dict,
)
from .seeds import derived_seed

__all__ = ["LabelChunk", "PlanChunk", "PlanProblem", "ResolvedJob", "SceneData", "resolve_job"]

#: Key of the one empty scene of a label job without scene files.
EMPTY_SCENE_KEY = "empty"


@dataclass(frozen=True, eq=False)
class SceneData:
    """One scene as data: its ``key``, the parsed planning-scene ``document``
    (``{}``: empty), its ``digest`` (content hash), and its allowed-collision
    matrix split into ``ignore_pairs`` (link, link) and ``allowed`` (link, obstacle)."""

    key: str
    document: Mapping
    digest: str
    ignore_pairs: tuple[tuple[str, str], ...]
    allowed: tuple[tuple[str, str], ...]


@dataclass(frozen=True, eq=False)
class LabelChunk:
    """Configurations ``first .. first + count - 1`` of one scene, sampled with
    the seed derived from ``job_seed`` and the chunk ``index``."""

    index: int
    robot: RobotSpec
    scene: SceneData
    first: int
    count: int
    job_seed: int


@dataclass(frozen=True, eq=False)
class PlanProblem:
    """One planning problem: ``key``, its scene, ``start``/``goal`` (n_dof,) [rad | m]
    (clamped onto the joint limits; ``clamped`` names the joints moved), planner ``seed``."""

    key: str
    scene: SceneData
    start: tuple[float, ...]
    goal: tuple[float, ...]
    seed: int
    clamped: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class PlanChunk:
    """Problems planned by one task, with the planner ``options`` shared by all."""

    index: int
    robot: RobotSpec
    problems: tuple[PlanProblem, ...]
    options: Mapping


Chunk = LabelChunk | PlanChunk


@dataclass(frozen=True, eq=False)
class ResolvedJob:
    """A validated job: ``chunks`` in index order, ``fingerprint`` (hex), ``kind``,
    ``joint_names`` of the robot, ``n_rows`` expected in the whole dataset."""

    job: LabelJob | PlanJob
    kind: str
    chunks: tuple[Chunk, ...]
    fingerprint: str
    joint_names: tuple[str, ...]
    n_rows: int

    def chunk_entries(self) -> list[dict]:
        """The manifest's list of chunks: index, scene keys and row count of each."""
        out = []
        for c in self.chunks:
            scenes = [c.scene.key] if isinstance(c, LabelChunk) else sorted({p.scene.key for p in c.problems})
            out.append({"index": c.index, "scenes": scenes, "rows": chunk_rows(c)})
        return out


def chunk_rows(chunk: Chunk) -> int:
    """Rows ``chunk`` writes: its configurations or its problems."""
    return chunk.count if isinstance(chunk, LabelChunk) else len(chunk.problems)


# ------------------------------------------------------------------ robot


def _robot_checker(robot: RobotSpec):
    """A checker of the job's robot, built once on the client to prove that it loads."""
    from ..collision import CollisionChecker

    if not Path(robot.urdf).is_file():
        raise JobSpecError(f"robot URDF file not found: {robot.urdf}")
    if robot.srdf is not None and not Path(robot.srdf).is_file():
        raise JobSpecError(f"robot SRDF file not found: {robot.srdf}")
    for d in robot.package_dirs:
        if not Path(d).is_dir():
            raise JobSpecError(f"package folder not found: {d}")
    return CollisionChecker(robot.urdf, srdf=robot.srdf, package_dirs=list(robot.package_dirs) or None,
                            padding=robot.padding)


def _absolute(robot: RobotSpec) -> RobotSpec:
    """``robot`` with absolute paths, as the workers get it (their working folder may differ)."""
    return RobotSpec(str(Path(robot.urdf).resolve()),
                     srdf=None if robot.srdf is None else str(Path(robot.srdf).resolve()),
                     package_dirs=tuple(str(Path(d).resolve()) for d in robot.package_dirs),
                     padding=robot.padding)


def _file_digest(path: str | None) -> str | None:
    return None if path is None else hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ------------------------------------------------------------------ scenes


def _digest(document) -> str:
    text = json.dumps(document, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def scene_data(key: str, document: Mapping, link_names) -> SceneData:
    """Validate one planning-scene document and split its allowed-collision matrix.

    Link-link entries become ignored pairs of the checker, link-obstacle entries
    allowed contacts of the scene (every shape of a multi-shape object);
    object-object entries do not matter. A name that is neither raises.
    """
    from ..io.moveit import (
        load_allowed_collision_matrix,
        load_planning_scene,
        split_allowed_collisions,
    )

    try:
        scene = load_planning_scene(document)
        ignore, allowed = split_allowed_collisions(load_allowed_collision_matrix(document), scene, link_names)
    except SceneError as exc:
        raise SceneError(f"scene {key!r}: {exc}") from exc
    return SceneData(key, document, _digest(document), ignore, allowed)


def _mbm_problems(source: MBMArchive) -> list:
    """The selected archive problems, in archive order (family, index)."""
    from ..io.moveit import iter_mbm_problems

    problems = list(iter_mbm_problems(source.path))
    present = sorted({p.family for p in problems})
    if source.keys is not None:
        by_key = {f"{p.family}/{p.index:04d}": p for p in problems}
        unknown = [k for k in source.keys if k not in by_key]
        if unknown:
            families = {k.partition("/")[0] for k in unknown}
            examples = sorted(k for k in by_key if k.partition("/")[0] in families)[:3] or sorted(by_key)[:3]
            raise UnknownSceneError(
                f"unknown scene key(s) {unknown} in {source.path}; keys are 'family/NNNN' with "
                f"families {present} (e.g. {examples})"
            )
        if len(set(source.keys)) != len(source.keys):
            raise JobSpecError(f"scene keys given twice: {sorted({k for k in source.keys if source.keys.count(k) > 1})}")
        return [by_key[k] for k in source.keys]
    if source.families is not None:
        unknown = sorted(set(source.families) - set(present))
        if unknown:
            raise UnknownSceneError(f"unknown MotionBenchMaker families {unknown} in {source.path}; "
                                    f"the archive holds {present}")
        problems = [p for p in problems if p.family in set(source.families)]
    if source.limit is not None:
        seen: dict[str, int] = {}
        kept = []
        for p in problems:
            seen[p.family] = seen.get(p.family, 0) + 1
            if seen[p.family] <= source.limit:
                kept.append(p)
        problems = kept
    return problems


def _check_archive(path: str) -> None:
    if not Path(path).is_file():
        raise JobSpecError(f"MotionBenchMaker archive not found: {path}")


def _yaml_files(paths, what: str) -> list[tuple[str, Path]]:
    """(stem, path) of each file; missing files and repeated stems raise."""
    out: list[tuple[str, Path]] = []
    seen: dict[str, Path] = {}
    for p in paths:
        path = Path(p)
        if not path.is_file():
            raise JobSpecError(f"{what} file not found: {path}")
        if path.stem in seen:
            raise JobSpecError(f"{what} files {seen[path.stem]} and {path} have the same name "
                               f"{path.stem!r}, which keys the dataset's rows")
        seen[path.stem] = path
        out.append((path.stem, path))
    return out


def _read_yaml(path: Path, what: str) -> Mapping:
    import yaml

    from ..io.moveit import MAX_FILE_BYTES

    if path.stat().st_size > MAX_FILE_BYTES:
        raise JobSpecError(f"{what} file {path} is above the {MAX_FILE_BYTES}-byte limit")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise SceneError(f"{what} file {path}: not valid YAML: {exc}") from exc
    if not isinstance(doc, Mapping):
        raise SceneError(f"{what} file {path} does not hold a mapping at top level")
    return doc


def _label_scenes(source, link_names) -> list[SceneData]:
    if isinstance(source, MBMArchive):
        _check_archive(source.path)
        return [scene_data(f"{p.family}/{p.index:04d}", p.scene, link_names) for p in _mbm_problems(source)]
    if not source.paths:
        return [scene_data(EMPTY_SCENE_KEY, {"world": {}}, link_names)]
    return [scene_data(stem, _read_yaml(path, "planning scene"), link_names)
            for stem, path in _yaml_files(source.paths, "planning scene")]


# ------------------------------------------------------------------ problems


def _plan_problems(job: PlanJob, robot) -> list[PlanProblem]:
    from ..io.moveit import load_motion_request

    source = job.problems
    raw = []  # (key, SceneData, request document)
    if isinstance(source, MBMArchive):
        _check_archive(source.path)
        for p in _mbm_problems(source):
            key = f"{p.family}/{p.index:04d}"
            raw.append((key, scene_data(key, p.scene, robot.link_names), p.request))
    else:
        requests = [(stem, _read_yaml(path, "motion request"))
                    for stem, path in _yaml_files(source.requests, "motion request")]
        for s_stem, s_path in _yaml_files(source.scenes, "planning scene"):
            scene = scene_data(s_stem, _read_yaml(s_path, "planning scene"), robot.link_names)
            raw.extend((f"{s_stem}/{r_stem}", scene, doc) for r_stem, doc in requests)
    problems = []
    for position, (key, scene, request) in enumerate(raw):
        try:
            req = load_motion_request(request, robot, clamp=True)
        except SceneError as exc:
            raise SceneError(f"problem {key!r}: {exc}") from exc
        problems.append(PlanProblem(key, scene, tuple(map(float, req.start)), tuple(map(float, req.goal)),
                                    derived_seed(job.seed, position), tuple(req.clamped)))
    return problems


def _check_plan_options(job: PlanJob) -> dict:
    from ..errors import ParameterError
    from ..planning.planner import PlanOptions

    options = job.plan_options()
    for name, value in options.items():
        if not isinstance(value, (bool, int, float)) or (isinstance(value, float) and not math.isfinite(value)):
            raise JobSpecError(f"plan option {name}={value!r} must be a finite number or a boolean")
    try:
        PlanOptions(**options).validated()
    except TypeError as exc:
        raise JobSpecError(f"unknown plan option in {sorted(options)}: {exc}") from exc
    except ParameterError as exc:
        raise JobSpecError(f"plan options: {exc}") from exc
    return options


# ------------------------------------------------------------------ resolve


def resolve_job(job) -> ResolvedJob:
    """Validate ``job`` and cut it into chunks; raises before any work is sent.

    Errors: :class:`JobSpecError` (missing files, bad options),
    :class:`UnknownSceneError` (a key or family the archive lacks),
    :class:`~fieldplan.errors.SceneError` (a scene or request that does not parse
    or does not fit the robot), the robot loaders' errors (URDF, SRDF, meshes).
    """
    kind = job_kind(job)
    checker = _robot_checker(job.robot)
    robot = checker.robot
    spec = _absolute(job.robot)
    chunks: list[Chunk] = []
    if isinstance(job, LabelJob):
        labels: list[LabelChunk] = []
        for scene in _label_scenes(job.scenes, robot.link_names):
            for first in range(0, job.n, job.chunk_size):
                labels.append(LabelChunk(len(labels), spec, scene, first,
                                         min(job.chunk_size, job.n - first), job.seed))
        items = [[c.index, c.scene.key, c.scene.digest, c.first, c.count] for c in labels]
        chunks.extend(labels)
    else:
        options = _check_plan_options(job)
        problems = _plan_problems(job, robot)
        if not problems:
            raise JobSpecError(f"the plan job selects no problem from {job.problems}")
        plans = [PlanChunk(i, spec, tuple(problems[s:s + job.chunk_size]), options)
                 for i, s in enumerate(range(0, len(problems), job.chunk_size))]
        items = [[c.index, [[p.key, p.scene.digest, p.start, p.goal, p.seed] for p in c.problems]]
                 for c in plans]
        chunks.extend(plans)
    identity = {
        "fieldplan": __version__,
        "job": job_to_dict(job),
        "urdf": _file_digest(job.robot.urdf),
        "srdf": _file_digest(job.robot.srdf),
        "items": items,
    }
    fingerprint = hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()
    return ResolvedJob(job, kind, tuple(chunks), fingerprint, tuple(robot.actuated_joint_names),
                       sum(chunk_rows(c) for c in chunks))
