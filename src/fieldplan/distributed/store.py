"""A dataset folder: a manifest and one Parquet file per chunk, on any fsspec file system.

Layout under the output location (a local folder or an fsspec URL such as
``s3://bucket/run1``)::

    manifest.json                 the job, its fingerprint, the list of chunks, complete: bool
    chunks/chunk-000000.parquet   rows of chunk 0
    chunks/chunk-000001.parquet   ...

Every file is first written under a temporary name (``chunks/.chunk-....tmp``,
unique per writer) and then published under its final name, so a reader
never sees half a file. On a local file system a chunk is published with a
hard link, which fails when the name exists: two writers of the same chunk
(a task retried after its worker was presumed dead but was not) publish it
once, and the second one's file is discarded. On other file systems (object
stores) the check and the move are two steps; a chunk written twice there holds
the same bytes both times, since its rows are a function of the job.
"""

from __future__ import annotations

import errno
import io
import json
import os
import re
import uuid

from ..errors import require
from .errors import DatasetError

MANIFEST = "manifest.json"
CHUNK_DIR = "chunks"
_CHUNK_NAME = re.compile(r"^chunk-(\d{6,})\.parquet$")
# File systems that refuse hard links; there a chunk is published by a checked rename.
_NO_LINKS = {errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EMLINK}


def chunk_path(index: int) -> str:
    """Path of chunk ``index`` relative to the dataset root."""
    return f"{CHUNK_DIR}/chunk-{index:06d}.parquet"


class DatasetStore:
    """The files of one dataset at ``url`` (local path or fsspec URL)."""

    def __init__(self, url):
        fsspec = require("fsspec", "distributed")
        self.url = str(url)
        self.fs, self.root = fsspec.core.url_to_fs(self.url)
        self.root = self.root.rstrip("/") or "/"
        from fsspec.implementations.local import LocalFileSystem

        self.local = isinstance(self.fs, LocalFileSystem)
        if self.local:  # workers get the absolute path: their working folder may differ
            self.url = self.root

    def _full(self, rel: str) -> str:
        return f"{self.root}/{rel}"

    # ---------------------------------------------------------------- reading

    def exists(self, rel: str) -> bool:
        return self.fs.exists(self._full(rel))

    def read_bytes(self, rel: str) -> bytes:
        return self.fs.cat_file(self._full(rel))

    def present_chunks(self) -> set[int]:
        """Indices of the chunks published so far."""
        folder = self._full(CHUNK_DIR)
        if not self.fs.isdir(folder):
            return set()
        out = set()
        for path in self.fs.ls(folder, detail=False):
            m = _CHUNK_NAME.match(path.rstrip("/").rsplit("/", 1)[-1])
            if m:
                out.add(int(m.group(1)))
        return out

    def read_manifest(self) -> dict | None:
        """The manifest, or None when there is none yet."""
        if not self.exists(MANIFEST):
            return None
        try:
            doc = json.loads(self.read_bytes(MANIFEST))
        except ValueError as exc:
            raise DatasetError(f"{self.url}/{MANIFEST} is not valid JSON: {exc}") from exc
        if not isinstance(doc, dict) or "fingerprint" not in doc:
            raise DatasetError(f"{self.url}/{MANIFEST} is not a fieldplan dataset manifest")
        return doc

    def read_chunk(self, index: int):
        """The rows of chunk ``index`` as a :class:`pyarrow.Table`.

        Read on the calling thread, without pyarrow's thread pool: twice in about twenty runs, a
        client that had run a Dask cluster and then read its dataset aborted at exit with
        "terminate called without an active exception", the failure of pyarrow's threads at exit
        in apache/arrow#34314 (a mitigation, not a proven cause). A chunk is small: the threads
        gained nothing."""
        pq = require("pyarrow.parquet", "distributed")
        return pq.read_table(io.BytesIO(self.read_bytes(chunk_path(index))), use_threads=False)

    # ---------------------------------------------------------------- writing

    def write_manifest(self, doc: dict) -> None:
        """Write (or replace) the manifest atomically."""
        data = json.dumps(doc, indent=1, sort_keys=True).encode()
        self._publish(MANIFEST, data, replace=True)

    def publish_chunk(self, index: int, table) -> bool:
        """Write chunk ``index`` once: True if this call wrote it, False if it was there."""
        pa = require("pyarrow", "distributed")
        pq = require("pyarrow.parquet", "distributed")
        buf = io.BytesIO()
        # Dictionaries for the names only: trying them on float columns took most of the write.
        names = [f.name for f in table.schema if pa.types.is_string(f.type)]
        pq.write_table(table, buf, use_dictionary=names)
        return self._publish(chunk_path(index), buf.getvalue(), replace=False)

    def _publish(self, rel: str, data: bytes, *, replace: bool) -> bool:
        folder, _, name = rel.rpartition("/")
        folder_full = self._full(folder) if folder else self.root
        tmp = f"{folder_full}/.{name}.{uuid.uuid4().hex}.tmp"
        final = self._full(rel)
        self.fs.makedirs(folder_full, exist_ok=True)
        if self.local:
            return _publish_local(tmp, final, data, replace)
        self.fs.pipe_file(tmp, data)
        if not replace and self.fs.exists(final):
            self.fs.rm(tmp)
            return False
        self.fs.mv(tmp, final)
        return True

    def remove_temporaries(self) -> int:
        """Delete leftover temporary files (of writers that died); returns how many."""
        removed = 0
        for folder in (self.root, self._full(CHUNK_DIR)):
            if not self.fs.isdir(folder):
                continue
            for path in self.fs.ls(folder, detail=False):
                name = path.rstrip("/").rsplit("/", 1)[-1]
                if name.startswith(".") and name.endswith(".tmp"):
                    self.fs.rm(path)
                    removed += 1
        return removed


def _publish_local(tmp: str, final: str, data: bytes, replace: bool) -> bool:
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())  # the bytes are on disk before the name points at them
    try:
        if replace:
            os.replace(tmp, final)
            return True
        try:
            os.link(tmp, final)  # atomic and never overwrites: the chunk is published once
            return True
        except FileExistsError:
            return False
        except OSError as exc:
            if exc.errno not in _NO_LINKS:
                raise
            if os.path.exists(final):
                return False
            os.replace(tmp, final)
            return True
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
