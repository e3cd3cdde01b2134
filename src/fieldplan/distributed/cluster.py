"""A Dask client: to an existing scheduler by address, or to a new LocalCluster.

The same job runs on both; only the client differs. On a real cluster, start
a scheduler (``dask scheduler``) and workers (``dask worker ADDRESS
--nthreads 1``) on machines that see the robot files and the output location,
then pass the scheduler's address.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

from ..errors import require
from .errors import JobSpecError, SchedulerUnreachableError

#: Seconds to wait for a scheduler to answer before giving up.
CONNECT_TIMEOUT = 10.0


@contextmanager
def connect(scheduler: str | None = None, *, workers: int | None = None, threads_per_worker: int = 1,
            timeout: float = CONNECT_TIMEOUT, dashboard_address: str = ":8787") -> Iterator:
    """Yield a :class:`distributed.Client`; close it (and a cluster it started) on exit.

    ``scheduler``: address such as ``"tcp://10.0.0.5:8786"``; None starts a
    ``LocalCluster`` of ``workers`` processes (default: the number of cores)
    with ``threads_per_worker`` threads each, and its dashboard at
    ``dashboard_address`` (``":0"``: any free port; see ``client.dashboard_link``). Raises
    :class:`SchedulerUnreachableError` when no scheduler answers within
    ``timeout`` [s], :class:`JobSpecError` for a malformed address or count.
    """
    distributed = require("distributed", "distributed")
    if scheduler is not None:
        try:
            client = distributed.Client(scheduler, timeout=timeout)
        except ValueError as exc:
            raise JobSpecError(f"{scheduler!r} is not a Dask scheduler address: {exc}") from exc
        except (OSError, TimeoutError) as exc:
            raise SchedulerUnreachableError(
                f"no Dask scheduler answered at {scheduler!r} within {timeout:g} s ({exc})"
            ) from exc
        with client:
            yield client
        return
    n = (os.cpu_count() or 1) if workers is None else workers
    for name, value in (("workers", n), ("threads_per_worker", threads_per_worker)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise JobSpecError(f"{name} must be a positive integer, got {value!r}")
    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=threads_per_worker, processes=True,
                                       dashboard_address=dashboard_address)
    with cluster, distributed.Client(cluster) as client:
        yield client
