"""fieldplan.distributed: datasets on a Dask LocalCluster equal the serial run, survive a killed
worker and an interrupted client, and bad jobs fail before any work is sent."""

from __future__ import annotations

import os
import signal
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import MBM_ARCHIVE, needs_mbm
from conftest import erd_path as erd_file

from fieldplan import CollisionChecker, FieldplanError, load_planning_scene
from fieldplan.app.cli import main
from fieldplan.distributed import (
    DatasetMismatchError,
    JobSpecError,
    LabelJob,
    MBMArchive,
    PlanJob,
    RobotSpec,
    SceneFiles,
    SchedulerUnreachableError,
    UnknownSceneError,
    compare_datasets,
    connect,
    dataset_status,
    job_from_dict,
    job_to_dict,
    read_dataset,
    resolve_job,
    run_job,
)
from fieldplan.distributed.store import DatasetStore
from fieldplan.io.moveit import iter_mbm_problems

LABEL_KEYS = ("box/0001", "cage/0002", "table_pick/0003")
# Quick problems (solved in < 0.3 s), one whose goal collides, one stopped by max_iterations:
# every outcome is decided by the iteration budget, never by the clock.
PLAN_KEYS = ("bookshelf_small/0001", "bookshelf_tall/0002", "box/0001", "cage/0001",
             "table_pick/0001", "table_under_pick/0001")


@pytest.fixture(scope="module")
def panda() -> RobotSpec:
    return RobotSpec(erd_file("panda_description/urdf/panda.urdf"),
                     srdf=erd_file("panda_description/srdf/panda.srdf"))


@pytest.fixture(scope="module")
def client():
    with connect(workers=2, dashboard_address=":0") as c:
        yield c


@pytest.fixture(scope="module")
def scene_files(tmp_path_factory) -> tuple[str, ...]:
    """Two MotionBenchMaker scenes written as MoveIt YAML files (box/0001, table_pick/0001)."""
    if MBM_ARCHIVE is None:
        pytest.skip("MotionBenchMaker archive not present (set FIELDPLAN_MBM_ARCHIVE)")
    folder = tmp_path_factory.mktemp("scenes")
    out = []
    for p in iter_mbm_problems(MBM_ARCHIVE, families=["box", "table_pick"], limit=1):
        path = folder / f"{p.family}_{p.index:04d}.yaml"
        path.write_text(yaml.safe_dump(p.scene))
        (folder / f"{p.family}_{p.index:04d}_request.yaml").write_text(yaml.safe_dump(p.request))
        out.append(str(path))
    return tuple(out)


def _worker_count(report) -> int:
    return len([w for w in report.workers if w != "local"])


# ------------------------------------------------------------------ serial == distributed


@needs_mbm
def test_label_dataset_on_two_workers_equals_serial_run(panda, client, tmp_path):
    job = resolve_job(LabelJob(panda, MBMArchive(str(MBM_ARCHIVE), keys=LABEL_KEYS), n=1000,
                               chunk_size=250, seed=7))
    serial = run_job(job, tmp_path / "serial")
    spread = run_job(job, tmp_path / "dask", client=client)
    assert serial.workers == ("local",) and _worker_count(spread) == 2  # both workers took chunks
    assert spread.written == tuple(range(12)) and spread.rows == 3000
    assert compare_datasets(tmp_path / "serial", tmp_path / "dask") == []

    table = read_dataset(tmp_path / "dask")
    assert table.column("scene").to_pylist() == [k for k in LABEL_KEYS for _ in range(1000)]
    assert table.column("index").to_pylist() == list(range(1000)) * 3
    hits = np.array(table.column("in_collision"))
    assert 0 < hits.sum() < len(hits)  # both verdicts occur
    # a few rows of cage/0002 against a checker built here with the same scene and allowed pairs
    scene = job.chunks[4].scene
    assert scene.key == "cage/0002"
    checker = CollisionChecker(panda.urdf, srdf=panda.srdf, scene=load_planning_scene(scene.document),
                               ignore_pairs=scene.ignore_pairs)
    rows = table.slice(1000, 50).to_pylist()
    for row in rows:
        d = checker.distance(np.array(row["q"]))
        assert row["in_collision"] == checker.check_collision(np.array(row["q"]))
        assert row["distance"] == d.distance and (row["body_a"], row["body_b"]) == d.pair
        assert row["point_a"] == d.point_a.tolist()


@needs_mbm
def test_plan_dataset_on_two_workers_equals_serial_run(panda, client, tmp_path):
    job = resolve_job(PlanJob(panda, MBMArchive(str(MBM_ARCHIVE), keys=PLAN_KEYS), chunk_size=2,
                              seed=3, time_limit=600.0, max_iterations=2000))
    serial = run_job(job, tmp_path / "serial")
    spread = run_job(job, tmp_path / "dask", client=client)
    assert _worker_count(spread) == 2 and spread.written == (0, 1, 2)
    assert serial.rows == spread.rows == len(PLAN_KEYS)
    assert compare_datasets(tmp_path / "serial", tmp_path / "dask") == []

    table = read_dataset(tmp_path / "dask")
    rows = {r["problem"]: r for r in table.to_pylist()}
    assert list(rows) == list(PLAN_KEYS)
    statuses = {k: r["status"] for k, r in rows.items()}
    assert statuses["cage/0001"] == "goal_in_collision"
    assert statuses["bookshelf_tall/0002"] == "budget_exhausted"  # needs ~7000 iterations
    problems = {p.key: p for c in job.chunks for p in c.problems}
    for key, row in rows.items():
        assert row["seed"] == problems[key].seed
        if row["status"] == "success":
            path = np.array(row["path"])
            assert path.shape == (row["n_waypoints"], 8)
            np.testing.assert_allclose(path[0], problems[key].start, atol=1e-12)
            np.testing.assert_allclose(path[-1], problems[key].goal, atol=1e-12)
            assert row["min_clearance"] > 0
        else:
            assert row["min_clearance"] is None  # a null, never NaN
    assert len({r["seed"] for r in rows.values()}) == len(rows)  # one seed per problem


def test_label_job_over_scene_files_and_an_fsspec_url(panda, scene_files, tmp_path):
    job = resolve_job(LabelJob(panda, SceneFiles(scene_files), n=300, chunk_size=100, seed=1))
    run_job(job, tmp_path / "local")
    url = f"memory://fieldplan-test-{os.getpid()}/labels"
    report = run_job(job, url)
    assert report.written == tuple(range(6))
    assert compare_datasets(tmp_path / "local", url) == []
    assert read_dataset(url).column("scene").unique().to_pylist() == ["box_0001", "table_pick_0001"]


# ------------------------------------------------------------------ failures


def _idle(client, limit_s: float = 30.0) -> None:
    """Wait until no worker holds a task (cancelled chunks still running have finished)."""
    for _ in range(int(limit_s / 0.05)):
        if not any(client.run(lambda dask_worker: len(dask_worker.state.tasks)).values()):
            return
        time.sleep(0.05)
    raise AssertionError("workers still busy")


def test_interrupted_client_rerun_runs_only_missing_chunks(panda, scene_files, client, tmp_path):
    job = resolve_job(LabelJob(panda, SceneFiles(scene_files), n=20_000, chunk_size=1000, seed=2))
    out = tmp_path / "dask"

    def interrupt(done, total):
        if done >= 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_job(job, out, client=client, progress=interrupt)
    _idle(client)
    before = dataset_status(out)
    assert 0 < len(before.present) < 40 and not before.complete
    stamps = {i: os.stat(out / "chunks" / f"chunk-{i:06d}.parquet").st_mtime_ns for i in before.present}

    report = run_job(job, out, client=client)
    assert report.skipped == before.present
    assert report.ran == before.missing == report.written
    assert {i: os.stat(out / "chunks" / f"chunk-{i:06d}.parquet").st_mtime_ns for i in before.present} == stamps
    assert dataset_status(out).complete
    run_job(job, tmp_path / "serial")
    assert compare_datasets(tmp_path / "serial", out) == []
    assert run_job(job, out, client=client).ran == ()  # a third run has nothing left to do


# ------------------------------------------------------------------ CLI


def test_cli_batch_label_on_a_scheduler(panda, scene_files, client, tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["batch", "label", panda.urdf, "--srdf", panda.srdf, "--scenes", scene_files[0],
            "--n", "2000", "--chunk-size", "500", "--out", str(out), "--seed", "9",
            "--scheduler", client.scheduler.address]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "2 workers; dashboard: http" in printed and "4 written" in printed
    run_job(LabelJob(panda, SceneFiles(scene_files[:1]), n=2000, chunk_size=500, seed=9), tmp_path / "api")
    assert compare_datasets(tmp_path / "api", out) == []
    assert main(args) == 0 and "4 already present, 0 run" in capsys.readouterr().out


def test_cli_batch_plan_of_scene_files_on_a_scheduler(panda, scene_files, client, tmp_path):
    out = tmp_path / "plans"
    request = scene_files[0].replace(".yaml", "_request.yaml")
    args = ["batch", "plan", scene_files[0], "--request", request, "--robot", panda.urdf, "--srdf", panda.srdf,
            "--out", str(out), "--scheduler", client.scheduler.address, "--time-limit", "600",
            "--max-iterations", "5000"]
    assert main(args) == 0
    (row,) = read_dataset(out).to_pylist()
    assert row["problem"] == "box_0001/box_0001_request" and row["status"] == "success"


@pytest.mark.parametrize("extra", [["--families", "box"], ["--keys", "box/0001"]])
def test_cli_batch_archive_selection_on_yaml_is_a_usage_error(extra, panda, scene_files, tmp_path, capsys):
    args = ["batch", "label", panda.urdf, "--scenes", scene_files[0], "--n", "5", "--out", str(tmp_path / "x")]
    assert main(args + extra) == 2 and "MBM archive" in capsys.readouterr().err
    assert main(["batch", "plan", scene_files[0], "--robot", panda.urdf, "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_chunk_failing_on_the_workers_raises_chunk_failed_and_resumes(panda, client, tmp_path):
    import shutil

    from fieldplan.distributed import ChunkFailedError

    srdf = tmp_path / "panda.srdf"
    shutil.copy(panda.srdf, srdf)
    job = resolve_job(LabelJob(RobotSpec(panda.urdf, srdf=srdf), n=40, chunk_size=10))
    srdf.unlink()  # gone after the client's checks: every worker's checker build now fails
    with pytest.raises(ChunkFailedError, match="failed after 0 retries") as info:
        run_job(job, tmp_path / "out", client=client, retries=0)
    assert isinstance(info.value, FieldplanError)
    assert not dataset_status(tmp_path / "out").complete
    shutil.copy(panda.srdf, srdf)  # the cause fixed, a rerun completes the dataset
    assert run_job(job, tmp_path / "out", client=client).written != ()
    assert dataset_status(tmp_path / "out").complete


async def _kill_if_executing(record: str, dask_worker=None):
    """Run inside a worker process (on its event loop, hence async): if it is executing a chunk,
    note the chunk and die at once."""
    keys = [ts.key for ts in dask_worker.state.executing]
    if not keys:
        return False
    Path(record).write_text(dask_worker.address + "\n" + "\n".join(keys))
    os.kill(os.getpid(), signal.SIGKILL)
    return True


# Kills a worker of the module's cluster (its nanny starts a new one): keep it the last test using it.
def test_killed_worker_costs_only_its_chunks(panda, scene_files, client, tmp_path):
    job = resolve_job(LabelJob(panda, SceneFiles(scene_files), n=40_000, chunk_size=5000, seed=5))
    record = tmp_path / "killed.txt"

    def kill_one(done, total):
        for _ in range(500):  # until one worker is caught executing a chunk
            if done == 0 or record.exists():
                return
            for address in client.scheduler_info()["workers"]:
                client.run(_kill_if_executing, str(record), workers=[address], wait=False)
                time.sleep(0.01)
                if record.exists():
                    return

    report = run_job(job, tmp_path / "dask", client=client, progress=kill_one)
    assert record.exists(), "no worker was killed: the test would prove nothing"
    killed_address, *killed_keys = record.read_text().split("\n")
    killed = {int(k.rsplit("-", 1)[1]) for k in killed_keys}  # keys end in the chunk index
    by_index = {s.index: s for s in report.summaries}
    assert killed and all(by_index[i].worker != killed_address for i in killed)  # re-run elsewhere

    chunk_dir = tmp_path / "dask" / "chunks"
    assert sorted(p.name for p in chunk_dir.iterdir()) == [f"chunk-{i:06d}.parquet" for i in range(16)]
    rows = [(r["scene"], r["index"]) for i in range(16)
            for r in pq.read_table(chunk_dir / f"chunk-{i:06d}.parquet", columns=["scene", "index"]).to_pylist()]
    assert len(rows) == len(set(rows)) == 80_000  # every chunk once, none twice or half
    run_job(job, tmp_path / "serial")
    assert compare_datasets(tmp_path / "serial", tmp_path / "dask") == []


class _RecordingClient:
    """Stands in for a Dask client: records whatever would be sent to the cluster."""

    def __init__(self):
        self.sent = []

    def submit(self, *args, **kwargs):
        self.sent.append((args, kwargs))
        raise AssertionError("work was sent")


@pytest.mark.parametrize("case", ["missing_urdf", "missing_srdf", "unknown_scene_key", "missing_scene_file"])
def test_bad_job_raises_before_any_work_is_sent(case, panda, tmp_path):
    if case == "missing_urdf":
        job, error = LabelJob(RobotSpec(tmp_path / "nope.urdf"), n=10), JobSpecError
    elif case == "missing_srdf":
        job, error = LabelJob(RobotSpec(panda.urdf, srdf=tmp_path / "nope.srdf"), n=10), JobSpecError
    elif case == "unknown_scene_key":
        if MBM_ARCHIVE is None:
            pytest.skip("MotionBenchMaker archive not present")
        job = PlanJob(panda, MBMArchive(str(MBM_ARCHIVE), keys=("box/0001", "box/9999")))
        error = UnknownSceneError
    else:
        job, error = LabelJob(panda, SceneFiles([tmp_path / "nope.yaml"]), n=10), JobSpecError
    fake = _RecordingClient()
    with pytest.raises(error) as info:
        run_job(job, tmp_path / "out", client=fake)
    assert isinstance(info.value, FieldplanError)
    assert "nope" in str(info.value) or "box/9999" in str(info.value)  # names the offending element
    assert fake.sent == [] and not (tmp_path / "out").exists()


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_raises_typed_error():
    with pytest.raises(SchedulerUnreachableError) as info, connect(f"tcp://127.0.0.1:{_closed_port()}", timeout=1.0):
        pass
    assert isinstance(info.value, FieldplanError) and "127.0.0.1" in str(info.value)


def test_cli_unreachable_scheduler_fails_before_writing(panda, tmp_path, capsys):
    out = tmp_path / "out"
    status = main(["batch", "label", panda.urdf, "--srdf", panda.srdf, "--n", "10", "--out", str(out),
                   "--scheduler", f"tcp://127.0.0.1:{_closed_port()}", "--connect-timeout", "1"])
    assert status == 2 and "no Dask scheduler answered" in capsys.readouterr().err  # an input error
    assert not out.exists()


def test_rerun_into_another_jobs_dataset_raises(panda, tmp_path):
    run_job(LabelJob(panda, n=20, chunk_size=10, seed=0), tmp_path)
    with pytest.raises(DatasetMismatchError, match="another job"):
        run_job(LabelJob(panda, n=20, chunk_size=10, seed=1), tmp_path)


def test_chunk_is_published_once(panda, tmp_path):
    run_job(LabelJob(panda, n=20, chunk_size=10), tmp_path)
    store = DatasetStore(tmp_path)
    path = tmp_path / "chunks" / "chunk-000000.parquet"
    before = path.read_bytes()
    assert store.publish_chunk(0, store.read_chunk(1)) is False  # a second writer is turned away
    assert path.read_bytes() == before
    assert [p.name for p in (tmp_path / "chunks").iterdir() if p.name.startswith(".")] == []


def test_job_round_trips_through_its_manifest(panda):
    jobs = [
        LabelJob(panda, MBMArchive("a.tar.bz2", families=("box",), limit=2), n=5, seed=4, chunk_size=3),
        PlanJob(panda, MBMArchive("a.tar.bz2", keys=("box/0001",)), time_limit=3.0,
                options=(("smoothing", False),)),
    ]
    for job in jobs:
        assert job_from_dict(job_to_dict(job)) == job


@pytest.mark.parametrize("bad", [{"n": 0}, {"chunk_size": -1}, {"seed": -3}, {"n": 2.5}])
def test_label_job_raises_on_bad_counts(panda, bad):
    with pytest.raises(JobSpecError):
        LabelJob(panda, **bad)


@pytest.mark.parametrize("module", ["pyarrow", "distributed", "fsspec"])
def test_missing_extra_raises_import_error_naming_it(module, panda, tmp_path, monkeypatch):
    from fieldplan.errors import OptionalDependencyError

    monkeypatch.setitem(sys.modules, module, None)  # import of it now fails
    monkeypatch.setitem(sys.modules, f"{module}.parquet", None)
    with pytest.raises(OptionalDependencyError, match=r"fieldplan\[distributed\]") as info:
        if module == "distributed":
            with connect(workers=1):
                pass
        else:
            run_job(LabelJob(panda, n=10), tmp_path)
    assert isinstance(info.value, ImportError)


def test_chunks_cancelled_on_the_cluster_raise_chunk_failed_and_resume(panda, client, tmp_path):
    """Another client cancelling the job's tasks: a typed error naming the chunk, not Dask's."""
    import distributed

    from fieldplan.distributed import ChunkFailedError

    # chunks of about 0.1 s: when the first is in, most of the others have not started
    job = resolve_job(LabelJob(panda, n=100_000, chunk_size=10_000, seed=3))

    def cancel_the_rest(done, total):
        if done == 1:
            client.cancel([distributed.Future(key, client) for key in list(client.futures)])

    with pytest.raises(ChunkFailedError, match="was cancelled on the cluster"):
        run_job(job, tmp_path / "out", client=client, progress=cancel_the_rest)
    assert not dataset_status(tmp_path / "out").complete
    assert run_job(job, tmp_path / "out", client=client).written != ()
    assert dataset_status(tmp_path / "out").complete


@needs_mbm
def test_cli_batch_plan_counts_rows_by_status_and_a_complete_rerun_starts_no_cluster(panda, client, tmp_path,
                                                                                  capsys):
    out = tmp_path / "plans"
    args = ["batch", "plan", str(MBM_ARCHIVE), "--robot", panda.urdf, "--srdf", panda.srdf, "--out", str(out),
            "--keys", *PLAN_KEYS, "--time-limit", "600", "--max-iterations", "5000"]
    assert main([*args, "--scheduler", client.scheduler.address]) == 0
    printed = capsys.readouterr().out
    statuses = read_dataset(out, columns=["status"]).column("status").to_pylist()
    counts = {s: statuses.count(s) for s in dict.fromkeys(statuses)}
    line = next(ln for ln in printed.splitlines() if ln.startswith("statuses: "))
    assert dict((k, int(v)) for k, v in (part.split() for part in line[len("statuses: "):].split(", "))) == counts
    assert sum(counts.values()) == len(PLAN_KEYS) and counts.get("success", 0) >= 4
    # complete: a rerun needs no cluster, so a scheduler that does not answer is never contacted
    assert main([*args, "--scheduler", f"tcp://127.0.0.1:{_closed_port()}", "--connect-timeout", "1"]) == 0
    again = capsys.readouterr().out
    assert "every chunk is present: nothing to run, no cluster started" in again
    assert "0 run" in again and line in again


def test_a_rerun_into_another_jobs_dataset_fails_before_any_cluster(panda, tmp_path, capsys):
    run_job(LabelJob(panda, n=20, chunk_size=10, seed=0), tmp_path / "d")
    status = main(["batch", "label", panda.urdf, "--n", "20", "--chunk-size", "10", "--seed", "1",
                   "--out", str(tmp_path / "d"), "--scheduler", f"tcp://127.0.0.1:{_closed_port()}",
                   "--connect-timeout", "1"])
    err = capsys.readouterr().err
    assert status == 2 and "another job" in err and "no Dask scheduler answered" not in err
