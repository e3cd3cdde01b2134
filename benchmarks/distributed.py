"""fieldplan.distributed on a LocalCluster: 2 workers against 1, and the scheduler's cost per task.

Usage::

    python benchmarks/distributed.py label              # 1,000,000 Panda configurations over 70 MBM scenes
    python benchmarks/distributed.py plan --rounds 0    # all 700 MotionBenchMaker problems, cold runs only
    python benchmarks/distributed.py label --configs 200000 --workers 1 2 --serial

The job is resolved once, on the client, before any timing. One ``LocalCluster``
per worker count (one thread per worker) is started first and kept; the time
to start each is printed apart. The job then runs into a new folder on each
cluster: once on fresh workers (*cold*: each builds its checker), then
``--rounds`` times more on the warm workers (checkers cached), the clusters
taking turns so that load from elsewhere on the machine falls on both.
The peer of every speed-up is the same job on one worker, in the same round.

*Machine ceiling*: in each warm round, the same two clusters also run a
compute-only task (PBKDF2, no memory traffic) split into as many tasks as the
job has chunks; its speed-up is what this machine gave 2 processes at that
moment, whatever fieldplan does.

*Plain processes*: in the same rounds, a ``multiprocessing`` pool of as many
processes as workers runs the same chunks (:func:`chunk_table`, no Dask, no
files): the speed-up the work itself gets from a second process.

*Per-task overhead*: the round trip of trivial tasks through the same cluster
(submit, run, result), divided by the number of tasks and multiplied by the
workers (time a worker spends per task outside the task's own work), set
against the mean chunk's computation time.
"""

import argparse
import contextlib
import dataclasses
import hashlib
import multiprocessing
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

# This file is named like the package it measures: drop its folder from the path, or
# `import distributed` (inside dask) would find this script.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from fieldplan.distributed import (
    LabelJob,
    MBMArchive,
    PlanJob,
    RobotSpec,
    connect,
    resolve_job,
    run_job,
)
from fieldplan.distributed.work import chunk_table
from fieldplan.robot.example_robots import robot_files

MBM_ARCHIVE = Path(__file__).resolve().parents[2] / "shared" / "benchmarks" / "mbm_panda" / "problems.tar.bz2"
NOOP_TASKS = 2000


def _noop(i: int) -> int:
    return i


def _rows(chunk) -> int:
    return chunk_table(chunk).num_rows


def _compute(n: int) -> None:
    """n rounds of PBKDF2-SHA256: compute only, no memory traffic."""
    hashlib.pbkdf2_hmac("sha256", b"fieldplan", b"machine ceiling", n)


def _default_chunk_size(job_type) -> int:
    return next(f.default for f in dataclasses.fields(job_type) if f.name == "chunk_size")


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("work", choices=("label", "plan"))
    p.add_argument("--archive", type=Path, default=MBM_ARCHIVE)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--configs", type=int, default=1_000_000, help="label: configurations in all")
    p.add_argument("--scenes-per-family", type=int, default=10, help="label: first K scenes of each family")
    p.add_argument("--limit", type=int, default=None, help="plan: problems per family (default all 100)")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="rows per chunk (default: the job's own, label "
                        f"{_default_chunk_size(LabelJob)} configurations, plan {_default_chunk_size(PlanJob)} problems)")
    p.add_argument("--time-limit", type=float, default=10.0, help="plan: budget per problem [s]")
    p.add_argument("--rounds", type=int, default=3, help="warm rounds after the cold one (default 3)")
    p.add_argument("--serial", action="store_true", help="also time the serial run in this process")
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args(argv)


def make_job(args):
    urdf, srdf = robot_files("panda")
    robot = RobotSpec(urdf, srdf=srdf)
    sizing = {} if args.chunk_size is None else {"chunk_size": args.chunk_size}  # else the jobs' defaults
    if args.work == "label":
        n_scenes = 7 * args.scenes_per_family
        per_scene = -(-args.configs // n_scenes)
        return LabelJob(robot, MBMArchive(str(args.archive), limit=args.scenes_per_family), n=per_scene,
                        seed=args.seed, **sizing)
    return PlanJob(robot, MBMArchive(str(args.archive), limit=args.limit), seed=args.seed,
                   time_limit=args.time_limit, **sizing)


def timed_run(resolved, client, scratch: Path, name: str):
    out = scratch / name
    t = time.perf_counter()
    report = run_job(resolved, out, client=client)
    wall = time.perf_counter() - t
    shutil.rmtree(out)
    return wall, report


def task_overhead(client) -> float:
    """Seconds a worker spends per trivial task (scheduler round trip), measured over NOOP_TASKS."""
    n_workers = len(client.scheduler_info()["workers"])
    client.gather(client.map(_noop, range(100), pure=False))  # connections made, functions shipped
    t = time.perf_counter()
    client.gather(client.map(_noop, range(NOOP_TASKS), pure=False))
    return (time.perf_counter() - t) * n_workers / NOOP_TASKS


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if not args.archive.is_file():
        print(f"archive not found: {args.archive}", file=sys.stderr)
        return 2
    t = time.perf_counter()
    resolved = resolve_job(make_job(args))
    resolve_s = time.perf_counter() - t
    sizes = [resolved.chunk_entries()[i]["rows"] for i in range(len(resolved.chunks))]
    print(f"{resolved.kind} job: {resolved.n_rows:,} rows in {len(resolved.chunks)} chunks of <= {max(sizes):,} "
          f"(resolved on the client in {resolve_s:.1f} s: archive, scenes, robot)")
    scratch = Path(tempfile.mkdtemp(prefix="fieldplan-bench-"))
    serial = None
    cold, warm, ceiling, plain, reports, started, overhead = {}, {}, {}, {}, {}, {}, {}
    try:
        if args.serial:
            serial, _ = timed_run(resolved, None, scratch, "serial")
        with contextlib.ExitStack() as stack:
            clients = {}
            for n in args.workers:
                t = time.perf_counter()
                clients[n] = stack.enter_context(connect(workers=n, dashboard_address=":0"))
                started[n] = time.perf_counter() - t
            for n, client in clients.items():
                cold[n], reports[n] = timed_run(resolved, client, scratch, f"cold{n}")
            pools = {n: stack.enter_context(multiprocessing.get_context("spawn").Pool(n)) for n in args.workers}
            for n, pool in pools.items():
                pool.map(_rows, resolved.chunks[:n], chunksize=1)  # each process builds its checker
            loop_n = _loop_rounds(reports[args.workers[0]])
            for r in range(args.rounds):
                order = list(clients) if r % 2 == 0 else list(clients)[::-1]
                for n in order:
                    warm.setdefault(n, []).append(timed_run(resolved, clients[n], scratch, f"warm{n}-{r}")[0])
                    t = time.perf_counter()
                    clients[n].gather(clients[n].map(_compute, [loop_n] * len(resolved.chunks), pure=False))
                    ceiling.setdefault(n, []).append(time.perf_counter() - t)
                    t = time.perf_counter()
                    pools[n].map(_rows, resolved.chunks, chunksize=1)
                    plain.setdefault(n, []).append(time.perf_counter() - t)
            for n, client in clients.items():
                overhead[n] = task_overhead(client)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)

    base = args.workers[0]
    print(f"{'run':<10} {'cluster s':>9} {'cold s':>7} {'speed-up':>8} {'warm s':>7} {'speed-up':>8} "
          f"{'ceiling':>7} {'processes':>9} {'rows/s warm':>11} {'chunk s':>7} {'overhead/task':>13} {'share':>6}")
    if serial is not None:
        print(f"{'serial':<10} {'-':>9} {serial:7.2f} {cold[base] / serial:7.2f}x")
    for n in args.workers:
        chunk_s = statistics.fmean(s.seconds for s in reports[n].summaries)
        if warm:
            w = statistics.median(warm[n])
            ratio = statistics.median(b / x for b, x in zip(warm[base], warm[n]))
            ceil = statistics.median(b / x for b, x in zip(ceiling[base], ceiling[n]))
            procs = statistics.median(b / x for b, x in zip(plain[base], plain[n]))
            warm_cols = f"{w:7.2f} {ratio:7.2f}x {ceil:6.2f}x {procs:8.2f}x {resolved.n_rows / w:11,.0f}"
        else:
            warm_cols = f"{'-':>7} {'-':>8} {'-':>7} {'-':>9} {'-':>11}"
        print(f"{n} worker{'s' if n > 1 else ' ':<3}  {started[n]:9.1f} {cold[n]:7.2f} {cold[base] / cold[n]:7.2f}x "
              f"{warm_cols} {chunk_s:7.3f} {overhead[n] * 1e3:10.2f} ms {overhead[n] / chunk_s:6.2%}")
    print(f"cold: fresh workers, each building its checker; warm: median of {args.rounds} runs on warm workers, "
          f"speed-up = median of the per-round ratios; ceiling: compute-only tasks, same rounds; "
          f"processes: the same chunks in a plain process pool, same rounds; "
          f"chunk s: mean computation per chunk (cold run); share: per-task overhead / chunk s.")
    return 0


def _loop_rounds(report) -> int:
    """PBKDF2 rounds that take about as long as the mean chunk of ``report``."""
    target = statistics.fmean(s.seconds for s in report.summaries)
    t = time.perf_counter()
    _compute(20000)
    return max(1, int(20000 * target / max(time.perf_counter() - t, 1e-9)))


if __name__ == "__main__":
    sys.exit(main())
