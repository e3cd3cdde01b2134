"""Datasets on a Dask cluster: plan problems and label configurations, chunk by chunk.

Install with ``pip install 'fieldplan[distributed]'`` (dask.distributed,
pyarrow, fsspec). A job is data (:class:`LabelJob`, :class:`PlanJob`); run it
serially or on any Dask cluster, into a dataset of one Parquet file per chunk::

    from fieldplan.distributed import LabelJob, MBMArchive, RobotSpec, connect, run_job

    job = LabelJob(RobotSpec("panda.urdf", srdf="panda.srdf"),
                   scenes=MBMArchive("problems.tar.bz2", limit=2), n=100_000, seed=0)
    with connect(workers=2) as client:          # or connect("tcp://scheduler:8786")
        report = run_job(job, "labels/", client=client)
    table = read_dataset("labels/")             # pyarrow.Table, rows in chunk order

The dask, pyarrow and fsspec modules are imported only when a function needs
them; a missing one raises :class:`~fieldplan.errors.OptionalDependencyError`
naming the extra. See ``docs/distributed.md``.
"""

from .cluster import connect
from .dataset import DatasetStatus, compare_datasets, dataset_status, read_dataset
from .errors import (
    ChunkFailedError,
    DatasetError,
    DatasetMismatchError,
    IncompleteDatasetError,
    JobError,
    JobSpecError,
    SchedulerUnreachableError,
    UnknownSceneError,
)
from .jobs import (
    LabelJob,
    MBMArchive,
    PlanJob,
    RequestFiles,
    RobotSpec,
    SceneFiles,
    job_from_dict,
    job_to_dict,
)
from .resolve import ResolvedJob, resolve_job
from .run import JobReport, missing_chunks, run_job
from .schema import RUN_DEPENDENT_COLUMNS

__all__ = [
    "RUN_DEPENDENT_COLUMNS",
    "ChunkFailedError",
    "DatasetError",
    "DatasetMismatchError",
    "DatasetStatus",
    "IncompleteDatasetError",
    "JobError",
    "JobReport",
    "JobSpecError",
    "LabelJob",
    "MBMArchive",
    "PlanJob",
    "RequestFiles",
    "ResolvedJob",
    "RobotSpec",
    "SceneFiles",
    "SchedulerUnreachableError",
    "UnknownSceneError",
    "compare_datasets",
    "connect",
    "dataset_status",
    "job_from_dict",
    "job_to_dict",
    "missing_chunks",
    "read_dataset",
    "resolve_job",
    "run_job",
]
