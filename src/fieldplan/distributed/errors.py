"""Errors of distributed jobs: all :class:`~fieldplan.errors.FieldplanError` subclasses.

Every one of them is raised on the client before any work is sent, except
:class:`ChunkFailedError`, which reports a chunk that failed on a worker.
"""

from __future__ import annotations

from ..errors import FieldplanError


class JobError(FieldplanError):
    """Root of the errors of :mod:`fieldplan.distributed`."""


class JobSpecError(JobError, ValueError):
    """A job description is invalid: a missing file, a bad count or option (names it)."""


class UnknownSceneError(JobSpecError, KeyError):
    """A scene or problem key that the job's source does not hold; lists the valid keys."""

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0]) if self.args else ""


class SchedulerUnreachableError(JobError, ConnectionError):
    """No Dask scheduler answered at the given address within the timeout."""


class DatasetError(JobError):
    """An output dataset cannot be used: another job's, unreadable, or incomplete."""


class DatasetMismatchError(DatasetError):
    """The output folder holds a dataset of a different job (its fingerprint differs)."""


class IncompleteDatasetError(DatasetError):
    """Chunks of the dataset are missing; the message lists them."""


class ChunkFailedError(JobError):
    """A chunk raised on a worker; chunks already written stay, a rerun resumes."""
