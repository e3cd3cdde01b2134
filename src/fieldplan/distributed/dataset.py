"""Reading a dataset back, and comparing two.

:func:`read_dataset` concatenates the chunks in index order, so the rows of a
dataset come out in the same order however many workers wrote it.
:func:`compare_datasets` lists the differences between two datasets, leaving
out the run-dependent columns (``wall_time``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import require
from .errors import DatasetError, IncompleteDatasetError
from .schema import RUN_DEPENDENT_COLUMNS
from .store import MANIFEST, DatasetStore


@dataclass(frozen=True)
class DatasetStatus:
    """``present`` / ``missing`` chunk indices of the dataset at ``url``; ``complete``
    is the manifest's word that a run finished it."""

    url: str
    kind: str
    n_chunks: int
    present: tuple[int, ...]
    missing: tuple[int, ...]
    complete: bool


def _manifest(store: DatasetStore) -> dict:
    doc = store.read_manifest()
    if doc is None:
        raise DatasetError(f"{store.url} has no {MANIFEST}: not a fieldplan dataset")
    return doc


def dataset_status(url) -> DatasetStatus:
    """Which chunks of the dataset at ``url`` are written."""
    store = DatasetStore(url)
    doc = _manifest(store)
    n = len(doc["chunks"])
    present = store.present_chunks() & set(range(n))
    return DatasetStatus(store.url, doc["kind"], n, tuple(sorted(present)),
                         tuple(sorted(set(range(n)) - present)), bool(doc.get("complete")))


def read_dataset(url, *, columns=None, allow_partial: bool = False):
    """All rows of the dataset at ``url`` as one :class:`pyarrow.Table`, chunk by chunk in order.

    ``columns``: names to read (default all). A dataset with chunks missing
    raises :class:`IncompleteDatasetError` listing them, unless ``allow_partial``.
    """
    pa = require("pyarrow", "distributed")
    store = DatasetStore(url)
    status = dataset_status(url)
    if status.missing and not allow_partial:
        raise IncompleteDatasetError(
            f"{store.url}: {len(status.missing)} of {status.n_chunks} chunks missing "
            f"(first: {list(status.missing[:10])}); rerun the job to complete it"
        )
    tables = [store.read_chunk(i) for i in status.present]
    if not tables:
        raise IncompleteDatasetError(f"{store.url}: no chunk written yet")
    table = pa.concat_tables(tables)
    return table if columns is None else table.select(list(columns))


def compare_datasets(a, b) -> list[str]:
    """Differences between the datasets at ``a`` and ``b`` (empty: the same results).

    Compares the job fingerprints, then every column but the run-dependent ones
    (:data:`~fieldplan.distributed.schema.RUN_DEPENDENT_COLUMNS`) row by row.
    """
    out = []
    docs = [_manifest(DatasetStore(u)) for u in (a, b)]
    if docs[0]["fingerprint"] != docs[1]["fingerprint"]:
        out.append("the datasets come from different jobs (fingerprints differ)")
    ta, tb = read_dataset(a), read_dataset(b)
    if ta.schema != tb.schema:
        return out + [f"schemas differ: {ta.schema} vs {tb.schema}"]
    if ta.num_rows != tb.num_rows:
        return out + [f"row counts differ: {ta.num_rows} vs {tb.num_rows}"]
    for name in ta.column_names:
        if name in RUN_DEPENDENT_COLUMNS:
            continue
        ca, cb = ta.column(name).combine_chunks(), tb.column(name).combine_chunks()
        if not ca.equals(cb):
            differ = [i for i in range(len(ca)) if ca[i] != cb[i]]
            out.append(f"column {name!r} differs in {len(differ)} row(s), first {differ[:5]}")
    return out
