"""``fieldplan batch plan`` and ``fieldplan batch label``: datasets on a Dask cluster.

The job is checked completely (robot files, scenes, keys, requests) before a
cluster is started or contacted; then the chunks run on the scheduler given by
``--scheduler``, or on a new ``LocalCluster`` of ``--workers`` processes of one
thread each. The dashboard address is printed, a progress bar counts chunks on
a terminal, and an interrupted run is resumed by running the same command again.
"""

from __future__ import annotations

import argparse
import tarfile
from pathlib import Path

from ...distributed import (
    LabelJob,
    MBMArchive,
    PlanJob,
    RequestFiles,
    RobotSpec,
    SceneFiles,
    connect,
    missing_chunks,
    read_dataset,
    resolve_job,
    run_job,
)
from ...planning.planner import PlanStatus
from .common import EXIT_OK, UsageError, count, seed
from .progress import Progress

_ARCHIVE_SUFFIXES = (".tar", ".tar.bz2", ".tbz2", ".tar.gz", ".tgz", ".tar.xz", ".txz")


def _is_archive(path: str) -> bool:
    p = Path(path)
    if p.name.endswith(_ARCHIVE_SUFFIXES):
        return True
    return p.is_file() and tarfile.is_tarfile(p)


def _robot_spec(args, urdf: str):
    return RobotSpec(urdf, srdf=args.srdf, package_dirs=tuple(args.package_dir), padding=args.padding)


def _archive_source(args, paths: list[str], what: str):
    """An MBMArchive when ``paths`` is one archive, else None (YAML files); mixing raises."""
    archives = [p for p in paths if _is_archive(p)]
    if not archives:
        if args.families or args.limit is not None or args.keys:
            raise UsageError("--families, --limit and --keys select problems of an MBM archive; "
                             f"the {what} given are YAML files")
        return None
    if len(paths) != 1:
        raise UsageError(f"give one MotionBenchMaker archive or YAML files as {what}, not {paths}")
    return MBMArchive(archives[0], families=tuple(args.families) if args.families else None,
                      limit=args.limit, keys=tuple(args.keys) if args.keys else None)


def _chunking(args) -> dict:
    """``chunk_size`` when given; otherwise the job's own default."""
    return {} if args.chunk_size is None else {"chunk_size": args.chunk_size}


def _plan_job(args):
    problems = _archive_source(args, args.source, "ARCHIVE_OR_SCENES")
    if problems is None:
        if not args.request:
            raise UsageError("planning in scene files needs --request REQUEST.yaml (repeat for several)")
        problems = RequestFiles(tuple(args.source), tuple(args.request))
    elif args.request:
        raise UsageError("--request goes with scene files; an MBM archive holds its own requests")
    return PlanJob(_robot_spec(args, args.robot), problems, seed=args.seed, time_limit=args.time_limit,
                   max_iterations=args.max_iterations, **_chunking(args))


def _label_job(args):
    scenes = _archive_source(args, args.scenes, "--scenes") if args.scenes else None
    if scenes is None:
        if not args.scenes and (args.families or args.limit is not None or args.keys):
            raise UsageError("--families, --limit and --keys need an MBM archive as --scenes")
        scenes = SceneFiles(tuple(args.scenes))
    return LabelJob(_robot_spec(args, args.robot), scenes, n=args.n, seed=args.seed, **_chunking(args))


def _dashboard(client) -> str:
    services = client.scheduler_info().get("services", {})
    if "dashboard" not in services:
        return "not running (install bokeh: pip install 'fieldplan[distributed]')"
    return client.dashboard_link


def run(args) -> int:
    job = _plan_job(args) if args.work == "plan" else _label_job(args)
    resolved = resolve_job(job)  # every check, before a cluster is started or contacted
    print(f"{resolved.kind} job: {len(resolved.chunks)} chunks, {resolved.n_rows:,} rows -> {args.out}")
    if not missing_chunks(resolved, args.out):  # the dataset is this job's and complete
        print("every chunk is present: nothing to run, no cluster started")
        report = run_job(resolved, args.out)
    else:
        with connect(args.scheduler, workers=args.workers, timeout=args.connect_timeout) as client:
            n_workers = len(client.scheduler_info().get("workers", {}))
            where = args.scheduler or "a local cluster"
            print(f"scheduler {client.scheduler.address} ({where}), {n_workers} workers; "
                  f"dashboard: {_dashboard(client)}", flush=True)
            with Progress(f"batch {resolved.kind}", total=len(resolved.chunks)) as bar:
                report = run_job(resolved, args.out, client=client,
                                 progress=lambda done, _: bar.update_to(done))
    print(f"done: {report.n_chunks} chunks ({len(report.skipped)} already present, {len(report.ran)} run, "
          f"{len(report.written)} written), {report.rows:,} rows in {report.out}, {report.seconds:.1f} s")
    if resolved.kind == "plan":
        print(f"statuses: {_status_counts(report.out)}")
    return EXIT_OK


def _status_counts(out) -> str:
    """``"success 5, start_in_collision 1"``: the plan dataset's rows by status, in PlanStatus order."""
    statuses = read_dataset(out, columns=["status"]).column("status").to_pylist()
    counts = {s.value: statuses.count(s.value) for s in PlanStatus}
    return ", ".join(f"{name} {n:,}" for name, n in counts.items() if n) or "no rows"


def _shared_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", required=True,
                   help="dataset folder or fsspec URL (s3://..., reachable by every worker); "
                        "rerunning the same job there resumes it")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask scheduler address (tcp://host:8786); default: start a local cluster")
    p.add_argument("--workers", type=count, default=None, metavar="N",
                   help="processes of the local cluster, one thread each (default: number of cores)")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for --scheduler to answer (default 10)")
    p.add_argument("--seed", type=seed, default=0, help="job seed; every chunk's seed derives from it")
    p.add_argument("--chunk-size", type=count, default=None, metavar="K",
                   help="rows per chunk and task (default: 16 problems, 20000 configurations)")
    p.add_argument("--srdf", metavar="FILE", help="SRDF whose <disable_collisions> pairs are not checked")
    p.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                   help="folder holding ROS packages for package:// mesh URIs; repeat for several")
    p.add_argument("--padding", type=float, default=0.0, metavar="M", help="safety margin in m (default 0)")
    g = p.add_argument_group("MotionBenchMaker archive selection")
    g.add_argument("--families", nargs="+", metavar="NAME", help="families to use (default all)")
    g.add_argument("--limit", type=count, default=None, metavar="K", help="at most K problems per family")
    g.add_argument("--keys", nargs="+", metavar="FAMILY/NNNN", help="exactly these problems, e.g. box/0003")


def add_parser(sub, parents: list[argparse.ArgumentParser]) -> None:
    """Register ``batch plan`` and ``batch label`` on the ``fieldplan`` subcommand parser ``sub``."""
    p = sub.add_parser("batch", parents=parents, help="plan or label datasets on a Dask cluster",
                       description="Run a planning or labelling job in chunks on a Dask cluster; "
                                   "results go to one Parquet file per chunk plus a manifest. "
                                   "Needs: pip install 'fieldplan[distributed]'.")
    work = p.add_subparsers(dest="work", metavar="WORK", parser_class=type(p), required=True)

    q = work.add_parser("plan", parents=parents, help="plan every problem of an archive or of scene files",
                        description="Plan every MotionBenchMaker problem of ARCHIVE, or every --request "
                                    "in every scene YAML, with fieldplan.plan.")
    q.add_argument("source", nargs="+", metavar="ARCHIVE_OR_SCENES",
                   help="a MotionBenchMaker .tar.bz2 archive, or MoveIt planning-scene YAML files")
    q.add_argument("--robot", metavar="URDF", required=True, help="URDF file of the robot")
    q.add_argument("--request", metavar="REQUEST.yaml", action="append", default=[],
                   help="MoveIt motion request planned in every scene file; repeat for several")
    q.add_argument("--time-limit", type=float, default=10.0, metavar="S",
                   help="planner wall-clock budget per problem (default 10; a run it cuts short "
                        "is not reproducible)")
    q.add_argument("--max-iterations", type=count, default=100_000, metavar="K",
                   help="planner iteration budget per problem (default 100000)")
    _shared_options(q)
    q.set_defaults(func=run)

    q = work.add_parser("label", parents=parents, help="label N sampled configurations per scene",
                        description="Sample N configurations per scene (uniform within the joint limits, "
                                    "seeded) and record collision verdict, minimum signed distance, "
                                    "its pair of bodies and witness points.")
    q.add_argument("robot", metavar="URDF", help="URDF file of the robot")
    q.add_argument("--scenes", nargs="+", default=[], metavar="ARCHIVE_OR_SCENE",
                   help="a MotionBenchMaker archive or MoveIt planning-scene YAML files "
                        "(default: the robot alone)")
    q.add_argument("--n", type=count, required=True, metavar="N", help="configurations per scene")
    _shared_options(q)
    q.set_defaults(func=run)

