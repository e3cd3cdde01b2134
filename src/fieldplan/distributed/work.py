"""What one task does: compute a chunk's rows and publish them (on a worker, or serially).

:func:`run_chunk` is the function Dask maps over the chunks. It skips a chunk
already published (a retry after the first attempt wrote it), otherwise
computes the rows with the calling thread's cached checker and publishes
them once (see :mod:`fieldplan.distributed.store`). Its rows depend only on
the chunk -- never on the worker or on what the worker ran before.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import require
from .cache import thread_cache
from .resolve import LabelChunk, PlanChunk, chunk_rows
from .schema import label_schema, plan_schema
from .seeds import derived_sequence
from .store import DatasetStore, chunk_path


@dataclass(frozen=True)
class ChunkSummary:
    """What a task reports: chunk ``index``, its ``rows``, whether this task ``written``
    it (False: it was already published), the ``worker`` address, ``seconds`` of
    computation in the task (loading the checker included)."""

    index: int
    rows: int
    written: bool
    worker: str
    seconds: float


def sample_configurations(robot, rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, n_dof) configurations uniform within the joint limits (unlimited joints: [-pi, pi])."""
    lo = np.maximum(robot.lower_limits, -math.pi)
    hi = np.minimum(robot.upper_limits, math.pi)
    return rng.uniform(lo, hi, (count, robot.n_dof))


def _nullable(values: ArrayLike, pa):
    """float64 array with NaN and inf stored as nulls (a dataset never holds NaN)."""
    values = np.asarray(values, dtype=float)
    return pa.array(values, type=pa.float64(), mask=~np.isfinite(values))


def _fixed_lists(values: np.ndarray, width: int, pa, mask=None):
    """(n, width) floats as a fixed-size-list array; rows where ``mask`` is True are null."""
    flat = pa.array(np.ascontiguousarray(values, dtype=float).ravel(), type=pa.float64())
    return pa.FixedSizeListArray.from_arrays(flat, width, mask=None if mask is None else pa.array(mask))


def label_table(chunk: LabelChunk, checker):
    """Rows of a label chunk (see :func:`~fieldplan.distributed.schema.label_schema`)."""
    pa = require("pyarrow", "distributed")
    robot = checker.robot
    rng = np.random.default_rng(derived_sequence(chunk.job_seed, chunk.index))
    Q = sample_configurations(robot, rng, chunk.count)
    verdict = checker.check_batch(Q)
    d = checker.distance_batch(Q)
    no_pair = d.pair_index < 0
    # pair_index -1 (nothing to check) picks the trailing None: a null name
    body_a = np.array([a for a, _ in d.pairs] + [None], dtype=object)[d.pair_index].tolist()
    body_b = np.array([b for _, b in d.pairs] + [None], dtype=object)[d.pair_index].tolist()
    columns = [
        pa.array([chunk.scene.key] * chunk.count, type=pa.string()),
        pa.array(np.arange(chunk.first, chunk.first + chunk.count, dtype=np.int64)),
        _fixed_lists(Q, robot.n_dof, pa),
        pa.array(np.asarray(verdict, dtype=bool)),
        _nullable(d.distances, pa),
        pa.array(body_a, type=pa.string()),
        pa.array(body_b, type=pa.string()),
        _fixed_lists(d.points_a, 3, pa, no_pair),
        _fixed_lists(d.points_b, 3, pa, no_pair),
    ]
    return pa.Table.from_arrays(columns, schema=label_schema(robot.n_dof))


def plan_table(chunk: PlanChunk, cache):
    """Rows of a plan chunk (see :func:`~fieldplan.distributed.schema.plan_schema`)."""
    from ..planning.planner import plan

    pa = require("pyarrow", "distributed")
    rows: dict[str, list] = {name: [] for name in plan_schema(1).names}
    n_dof = 0
    for p in chunk.problems:
        checker = cache.checker(chunk.robot, p.scene)
        n_dof = checker.robot.n_dof
        result = plan(checker, np.array(p.start), np.array(p.goal), seed=p.seed, **chunk.options)
        path = np.asarray(result.path, dtype=float).reshape(-1, n_dof)
        rows["problem"].append(p.key)
        rows["scene"].append(p.scene.key)
        rows["seed"].append(p.seed)
        rows["status"].append(result.status.value)
        rows["path"].append(path.tolist())
        rows["n_waypoints"].append(len(path))
        rows["path_length"].append(result.path_length)
        rows["raw_path_length"].append(result.raw_path_length)
        rows["min_clearance"].append(result.min_clearance)
        rows["iterations"].append(result.iterations)
        rows["used_sampling"].append(bool(result.used_sampling))
        rows["clamped"].append(list(p.clamped))
        rows["message"].append(result.message)
        rows["wall_time"].append(result.wall_time)
    schema = plan_schema(n_dof)
    columns = []
    for f in schema:
        values = rows[f.name]
        columns.append(_nullable(values, pa) if f.type == pa.float64() else pa.array(values, type=f.type))
    return pa.Table.from_arrays(columns, schema=schema)


def chunk_table(chunk, cache=None):
    """The rows of ``chunk`` (a :class:`LabelChunk` or :class:`PlanChunk`) as a pyarrow Table."""
    cache = thread_cache() if cache is None else cache
    if isinstance(chunk, LabelChunk):
        return label_table(chunk, cache.checker(chunk.robot, chunk.scene))
    return plan_table(chunk, cache)


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # not inside a Dask worker: a serial run
        return "local"


def run_chunk(chunk, out: str) -> ChunkSummary:
    """Compute and publish ``chunk`` into the dataset at ``out`` unless it is there already."""
    store = DatasetStore(out)
    t0 = time.perf_counter()
    if store.exists(chunk_path(chunk.index)):
        return ChunkSummary(chunk.index, chunk_rows(chunk), False, _worker_address(), 0.0)
    table = chunk_table(chunk)
    written = store.publish_chunk(chunk.index, table)
    return ChunkSummary(chunk.index, table.num_rows, written, _worker_address(), time.perf_counter() - t0)
