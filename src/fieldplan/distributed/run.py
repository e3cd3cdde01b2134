"""Running a job: resolve it, open its dataset, run the missing chunks, seal the manifest.

:func:`run_job` runs serially in this process without a client, and on a Dask
cluster with one; both call the same :func:`~fieldplan.distributed.work.run_chunk`,
so they write the same rows. Chunks already in the dataset are skipped, so
rerunning an interrupted job runs only what is missing.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

from .. import __version__
from ..errors import require
from .errors import ChunkFailedError, DatasetError, DatasetMismatchError
from .jobs import job_to_dict
from .resolve import ResolvedJob, resolve_job
from .schema import label_schema, plan_schema
from .store import DatasetStore
from .work import ChunkSummary, run_chunk

#: Format of the manifest written by this version.
FORMAT = "fieldplan-dataset"
FORMAT_VERSION = 1

#: Tries of a chunk whose task raised (a worker that dies is handled by the scheduler itself).
RETRIES = 2


@dataclass(frozen=True)
class JobReport:
    """What one call of :func:`run_job` did.

    ``skipped``: chunks already in the dataset; ``ran``: chunks this run sent
    out; ``written``: those its tasks published (a retried chunk found already
    written is in ``ran`` but not ``written``); ``rows``: rows of the whole
    dataset; ``seconds``: wall time of the run [s] (resolution included);
    ``compute_seconds``: sum of the tasks' computation [s]; ``workers``: the
    addresses that ran chunks; ``summaries``: one per chunk run, in index order.
    """

    out: str
    fingerprint: str
    n_chunks: int
    skipped: tuple[int, ...]
    ran: tuple[int, ...]
    written: tuple[int, ...]
    rows: int
    seconds: float
    compute_seconds: float
    workers: tuple[str, ...]
    summaries: tuple[ChunkSummary, ...]


def _manifest(resolved: ResolvedJob, complete: bool) -> dict:
    n_dof = len(resolved.joint_names)
    schema = label_schema(n_dof) if resolved.kind == "label" else plan_schema(n_dof)
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "fieldplan": __version__,
        "kind": resolved.kind,
        "fingerprint": resolved.fingerprint,
        "job": job_to_dict(resolved.job),
        "joint_names": list(resolved.joint_names),
        "columns": {f.name: str(f.type) for f in schema},
        "run_dependent_columns": ["wall_time"] if resolved.kind == "plan" else [],
        "n_rows": resolved.n_rows,
        "chunks": resolved.chunk_entries(),
        "complete": complete,
    }


def open_dataset(store: DatasetStore, resolved: ResolvedJob) -> None:
    """Write the manifest of a new dataset, or check that an existing one is this job's."""
    doc = store.read_manifest()
    if doc is None:
        if store.present_chunks():
            raise DatasetError(f"{store.url} holds chunk files but no manifest: not a dataset to resume")
        store.write_manifest(_manifest(resolved, complete=False))
        return
    _check_same_job(store, doc, resolved)


def _check_same_job(store: DatasetStore, doc: dict, resolved: ResolvedJob) -> None:
    """:class:`DatasetMismatchError` naming the job fields that differ when the manifest ``doc``
    is another job's."""
    if doc.get("fingerprint") != resolved.fingerprint:
        differ = job_differences(doc.get("job"), job_to_dict(resolved.job))
        what = "; ".join(differ) if differ else "the same job fields, but the files it reads have changed"
        raise DatasetMismatchError(
            f"{store.url} holds the dataset of another job: {what}; "
            f"write to a new folder, or rerun the dataset's own job to resume it"
        )


def job_differences(theirs, ours, where: str = "") -> list[str]:
    """``"field: VALUE (the dataset's job) vs VALUE (this job)"`` for each field of two job
    documents (:func:`~fieldplan.distributed.jobs.job_to_dict`) that differs, nested fields
    dotted (``robot.padding``), values in full."""
    if isinstance(theirs, dict) and isinstance(ours, dict):
        out = []
        for key in [*theirs, *(k for k in ours if k not in theirs)]:
            name = f"{where}.{key}" if where else str(key)
            out += job_differences(theirs.get(key), ours.get(key), name)
        return out
    if theirs == ours:
        return []
    return [f"{where or 'job'}: {theirs!r} (the dataset's job) vs {ours!r} (this job)"]


def missing_chunks(resolved: ResolvedJob, out) -> list[int]:
    """Indices of the chunks of ``resolved`` not yet in the dataset at ``out`` (all of them when
    there is none; nothing is written). Another job's dataset there raises
    :class:`DatasetMismatchError`. Empty: a run would only seal the manifest, so the caller needs
    no cluster for it."""
    store = DatasetStore(out)
    doc = store.read_manifest()
    if doc is None:
        return [c.index for c in resolved.chunks]
    _check_same_job(store, doc, resolved)
    present = store.present_chunks()
    return [c.index for c in resolved.chunks if c.index not in present]


def _task_key(resolved: ResolvedJob, index: int, run: str) -> str:
    # unique per run: a scheduler still holding a failed task of an earlier run under the same key
    # would hand its error back instead of running the chunk again
    return f"fieldplan-{resolved.kind}-{resolved.fingerprint[:12]}-{run}-{index:06d}"


def run_job(job, out, *, client=None, progress: Callable[[int, int], None] | None = None,
            retries: int = RETRIES) -> JobReport:
    """Run ``job`` (a job or a :class:`ResolvedJob`) into the dataset at ``out``.

    ``out``: local folder or fsspec URL, reachable by every worker.
    ``client``: a :class:`distributed.Client` (see :func:`connect`), or None to
    run serially here. ``progress(done, total)`` is called with chunk counts
    (chunks already present count as done) after each chunk. Everything that
    can be checked is checked before the first task is sent; a chunk that
    raises is retried ``retries`` times, then :class:`ChunkFailedError`
    (chunks already written stay: rerun to resume). An interruption (e.g.
    ``KeyboardInterrupt``) cancels the chunks not started and re-raises.
    """
    t0 = time.perf_counter()
    resolved = job if isinstance(job, ResolvedJob) else resolve_job(job)
    store = DatasetStore(out)
    open_dataset(store, resolved)
    present = store.present_chunks()
    pending = [c for c in resolved.chunks if c.index not in present]
    total = len(resolved.chunks)
    done = total - len(pending)
    if progress is not None:
        progress(done, total)
    summaries = []
    if client is None:
        for chunk in pending:
            summaries.append(run_chunk(chunk, store.url))
            done += 1
            if progress is not None:
                progress(done, total)
    else:
        summaries = _run_on_cluster(client, resolved, pending, store.url, retries, progress, done, total)
    missing = sorted(set(range(total)) - store.present_chunks())
    if missing:
        raise DatasetError(f"{store.url}: chunks {missing[:10]} missing after the run")
    store.remove_temporaries()
    store.write_manifest(_manifest(resolved, complete=True))
    summaries.sort(key=lambda s: s.index)
    return JobReport(
        out=store.url,
        fingerprint=resolved.fingerprint,
        n_chunks=total,
        skipped=tuple(sorted(present & set(range(total)))),
        ran=tuple(c.index for c in pending),
        written=tuple(s.index for s in summaries if s.written),
        rows=resolved.n_rows,
        seconds=time.perf_counter() - t0,
        compute_seconds=sum(s.seconds for s in summaries),
        workers=tuple(sorted({s.worker for s in summaries})),
        summaries=tuple(summaries),
    )


def _run_on_cluster(client, resolved, pending, url, retries, progress, done, total) -> list[ChunkSummary]:
    distributed = require("distributed", "distributed")
    run = uuid.uuid4().hex[:8]
    # One message submits every chunk, and the summaries come back in one gather at the end: on
    # a machine whose cores all run workers, the client's work per chunk is taken from them.
    futures = client.map(run_chunk, pending, [url] * len(pending), retries=retries, pure=False,
                         key=[_task_key(resolved, chunk.index, run) for chunk in pending])
    chunk_of = dict(zip(futures, pending))
    try:
        for future in distributed.as_completed(futures):
            if future.status != "finished":  # an error after its retries, or cancelled
                chunk, exc = chunk_of[future], future.exception()
                why = (f"failed after {retries} retries: {type(exc).__name__}: {exc}" if exc is not None
                       else f"was {future.status} on the cluster")
                raise ChunkFailedError(
                    f"chunk {chunk.index} ({resolved.chunk_entries()[chunk.index]['scenes'][:3]}) {why}; "
                    f"chunks already written stay, rerun the job to resume"
                ) from exc
            done += 1
            if progress is not None:
                progress(done, total)
        return client.gather(futures)
    finally:
        unfinished = [f for f in futures if not f.done()]
        if unfinished:
            client.cancel(unfinished)
