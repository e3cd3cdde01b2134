"""Issue 30, points 1-5: what a new user met in the first hour, each now right or refused by name.

1. a request's planning group resolves the MoveIt way against an SRDF;
2. a failed demo writes no path files and never prints certified success; time limits hold;
3. every MoveIt scene field is honoured by every command, or refused naming it;
4. errors point the right way (joint limits, the core's refusals, batch files, dataset mismatch);
5. argument parsing: no abbreviations, suggestions, named options, closed pipes, package folders.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tarfile
import traceback

import numpy as np
import pytest
import yaml
from conftest import MBM_ARCHIVE, erd_path, need, needs_mbm

import fieldplan
from fieldplan import CollisionChecker, plan
from fieldplan.app import cli
from fieldplan.app.demo import save_path_files
from fieldplan.data import demo_request_path, demo_scene_path, demo_srdf_path, demo_urdf_path
from fieldplan.errors import (
    ConfigurationError,
    FieldplanWarning,
    JointLimitError,
    MeshNotFoundError,
    ParameterError,
    SceneError,
)
from fieldplan.io.moveit import load_motion_request, load_planning_scene, load_scene_with_acm
from fieldplan.planning import planner
from fieldplan.planning.groups import resolve_group

URDF = str(demo_urdf_path())
SRDF = str(demo_srdf_path())
SCENE = str(demo_scene_path())
REQUEST = str(demo_request_path())
START = [0.4709, 1.0543, 0.0, 1.1658, 0.0, 0.9215, 0.0]  # beside the bin, free
IN_TABLE = [0.0, 1.76, 0.0, 1.2, 0.0, 0.0, 0.0]  # links 5 and 6 inside the table
OUTSIDE = [0.0, 3.2, 0.0, 1.2, 0.0, 0.0, 0.0]  # joint2 beyond its upper limit 1.7628


def run(capsys, *argv):
    """(exit status, stdout, stderr) of ``main(argv)``."""
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("fieldplan: error: ")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def panda():
    """The example-robot-data Panda and its SRDF (groups 'arm', 'arm_and_hand', 'hand')."""
    return (erd_path("panda_description/urdf/panda.urdf"), erd_path("panda_description/srdf/panda.srdf"))


@pytest.fixture(scope="module")
def panda_checker(panda):
    return CollisionChecker(panda[0], srdf=panda[1])


def mbm_box_problem(folder):
    """scene0001.yaml and request0001.yaml of the MBM box family, read from the archive in place."""
    if MBM_ARCHIVE is None:
        pytest.skip("MotionBenchMaker archive not present (set FIELDPLAN_MBM_ARCHIVE)")
    out = []
    with tarfile.open(MBM_ARCHIVE) as tar:
        for kind in ("scene", "request"):
            member = tar.getmember(f"problems/box_panda/{kind}0001.yaml")
            path = folder / f"{kind}0001.yaml"
            path.write_bytes(tar.extractfile(member).read())
            out.append(path)
    return out


# ------------------------------------------------------------------ 1. planning groups


@needs_mbm
def test_mbm_request_plans_with_the_panda_srdf_its_group_mapped_to_arm(capsys, tmp_path, panda):
    scene, request = mbm_box_problem(tmp_path)
    code, out, err = run(capsys, "plan", panda[0], "--srdf", panda[1], "--scene", scene, "--request", request,
                         "--out", tmp_path / "p")
    assert code == 0, err
    assert "status: success" in out and (tmp_path / "p" / "path.npy").is_file()
    assert "planning group 'panda_arm' is not in the SRDF; planning with its group 'arm'" in err
    assert "panda_finger_joint1: 0.065 -> 0.04" in err  # the start's fingers, fixed as MoveIt does


def test_a_group_the_srdf_lacks_maps_to_the_one_group_of_the_same_joints(panda_checker):
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    with pytest.warns(FieldplanWarning, match="'panda_arm' is not in the SRDF; planning with its group 'arm'"):
        assert resolve_group(panda_checker, "panda_arm", arm) == "arm"
    with pytest.warns(FieldplanWarning, match="group 'arm_and_hand'"):
        assert resolve_group(panda_checker, "everything", [*arm, "panda_finger_joint1"]) == "arm_and_hand"
    assert resolve_group(panda_checker, "hand", arm) == "hand"  # an exact name is taken as it is


def test_an_unresolvable_group_names_the_group_that_would_work(panda_checker):
    with pytest.raises(ParameterError, match=r"unknown planning group 'wrist'.*group='arm' would work"):
        resolve_group(panda_checker, "wrist", ["panda_joint6", "panda_joint7"])
    with pytest.raises(ParameterError, match=r"--group arm would work"):
        resolve_group(panda_checker, "wrist", ["panda_joint6"], hint=lambda g: f"--group {g}")


def test_plan_with_group_panda_arm_as_docs_planner_md_shows(panda_checker):
    q0 = np.zeros(panda_checker.robot.n_dof)
    q0[3], q0[5] = -1.5, 1.5  # inside every limit
    q1 = q0.copy()
    q1[:7] += 0.2
    with pytest.warns(FieldplanWarning, match="planning with its group 'arm'"):
        result = plan(panda_checker, q0, q1, group="panda_arm", seed=0)
    assert result.success and np.all(result.path[:, 7] == q0[7])


def test_cli_group_typo_is_an_error_naming_the_option_that_works(capsys, tmp_path):
    code, _, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE, "--request", REQUEST,
                       "--group", "amr", "--out", tmp_path / "p")
    assert code == 2
    assert "unknown planning group 'amr'" in err and "--group arm would work" in one_error_line(err)


# ------------------------------------------------------------------ 2. failed demo, time limits


def test_demo_that_fails_writes_only_partial_path_files_and_never_claims_certified(capsys, tmp_path):
    out_dir = tmp_path / "d"
    code, out, err = run(capsys, "demo", "--seed", "5", "--time-limit", "1e-9", "--out", out_dir)
    assert code == 1, err
    assert "status: budget_exhausted" in out
    assert "certified collision-free" not in out
    assert "partial_path.npy" in out and "does not reach the goal" in out
    assert sorted(p.name for p in out_dir.iterdir()) == ["partial_path.csv", "partial_path.npy"]
    assert not (out_dir / "path.npy").exists()


def test_the_issues_demo_command_keeps_its_promises_whatever_the_outcome(capsys, tmp_path):
    out_dir = tmp_path / "d"
    code, out, _ = run(capsys, "demo", "--seed", "5", "--time-limit", "0.001", "--out", out_dir, "--json")
    doc = json.loads(out)
    if code == 0:
        assert doc["status"] == "success" and doc["certified"] is True and (out_dir / "path.npy").is_file()
    else:
        assert doc["certified"] is False and not (out_dir / "path.npy").exists()
        assert set(doc["files"]) <= {"partial_path.npy", "partial_path.csv"}


def test_python_setup_of_a_plan_is_charged_to_its_time_limit(monkeypatch):
    """The budget covers the whole call: the core gets what the Python side left of it."""
    checker = CollisionChecker(URDF, srdf=SRDF, scene=load_planning_scene(SCENE))
    clock = iter(np.arange(0.0, 100.0, 1.0))  # each reading of the clock one second later

    class SlowClock:
        @staticmethod
        def perf_counter():
            return float(next(clock))

    request = load_motion_request(REQUEST, checker.robot)  # beside the bin into it: not straight
    monkeypatch.setattr(planner, "time", SlowClock)
    result = plan(checker, request.start, request.goal, time_limit=0.5, seed=0)
    assert result.status is planner.PlanStatus.BUDGET_EXHAUSTED and result.iterations <= 1


def test_a_tiny_time_limit_ends_the_first_plan_of_a_checker_promptly():
    """Generous bound (docs/planner.md: the limit plus one planner step, a few ms on this problem)."""
    checker = CollisionChecker(URDF, srdf=SRDF, scene=load_planning_scene(SCENE), padding=0.01)
    request = load_motion_request(REQUEST, checker.robot)
    result = plan(checker, request.start, request.goal, time_limit=0.001, seed=5)
    assert result.wall_time < 0.5


# ------------------------------------------------------------------ 3. scene fields


def scene_doc(**extra) -> dict:
    doc = yaml.safe_load(demo_scene_path().read_text())
    doc.update(extra)
    return doc


def write(path, doc) -> str:
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def acm(names, allowed) -> dict:
    return {"entry_names": names,
            "entry_values": [[(a, b) in allowed or (b, a) in allowed for b in names] for a in names]}


def test_check_and_plan_honour_the_scenes_allowed_collision_matrix(capsys, tmp_path):
    matrix = acm(["link5", "link6", "table", "base"], {("link5", "table"), ("link6", "table"),
                                                       ("base", "link5")})
    scene = write(tmp_path / "s.yaml", scene_doc(allowed_collision_matrix=matrix))
    code, out, _ = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE, "--q", *IN_TABLE, "--json")
    plain = json.loads(out)
    code, out, _ = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", scene, "--q", *IN_TABLE, "--json")
    honoured = json.loads(out)
    assert plain["in_collision"] and not honoured["in_collision"] and code == 0
    assert honoured["n_pairs"] == plain["n_pairs"] - 3
    ignore = load_scene_with_acm(scene, CollisionChecker(URDF).robot.link_names)[1]
    assert ignore == (("base", "link5"),)
    code, out, _ = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", scene, "--start", *IN_TABLE,
                       "--goal", *START, "--out", tmp_path / "p", "--json", "--time-limit", "2")
    assert json.loads(out)["status"] != "start_in_collision"


@pytest.mark.parametrize("extra, needles", [
    ({"link_padding": [{"link_name": "link7", "padding": 0.01}]}, ["link_padding[0]", "'link7'", "0.02 m", "--padding"]),
    ({"link_scale": [{"link_name": "link3", "scale": 1.1}]}, ["link_scale[0]", "'link3'", "URDF"]),
    ({"robot_state": {"attached_collision_objects": [{"link_name": "tcp"}]}}, ["attached_collision_objects"]),
    ({"fixed_frame_transforms": [{"child_frame_id": "shelf", "transform": {"translation": [0, 0, 1],
                                                                           "rotation": [0, 0, 0, 1]}}]},
     ["fixed_frame_transforms[0]", "'shelf'"]),
    ({"is_diff": True}, ["is_diff"]),
])
def test_scene_fields_fieldplan_does_not_model_are_refused_by_every_command(capsys, tmp_path, extra, needles):
    scene = write(tmp_path / "s.yaml", scene_doc(**extra))
    with pytest.raises(SceneError) as info:
        load_planning_scene(scene)
    for needle in needles:
        assert needle in str(info.value)
    for argv in (["check", URDF, "--scene", scene, "--q", *START],
                 ["plan", URDF, "--scene", scene, "--start", *START, "--goal", *START, "--out", tmp_path / "p"]):
        code, _, err = run(capsys, *argv)
        assert code == 2 and needles[0] in one_error_line(err)


def test_scene_fields_without_effect_load(tmp_path):
    doc = scene_doc(link_padding=[{"link_name": "link7", "padding": 0.0}],
                    link_scale=[{"link_name": "link7", "scale": 1.0}],
                    object_colors=[{"id": "table", "color": {"r": 1, "g": 0, "b": 0, "a": 1}}],
                    fixed_frame_transforms=[{"child_frame_id": "world",
                                             "transform": {"translation": [0, 0, 0], "rotation": [0, 0, 0, 1]}}],
                    robot_state={"joint_state": {"name": ["joint1"], "position": [0.3]}}, is_diff=False,
                    robot_model_name="fieldplan_demo_arm")
    assert len(load_planning_scene(write(tmp_path / "s.yaml", doc))) == len(load_planning_scene(SCENE))


# ------------------------------------------------------------------ 4. errors that point the right way


def test_joint_limit_hint_on_the_command_line_is_the_option(capsys):
    code, _, err = run(capsys, "check", URDF, "--q", *OUTSIDE)
    line = one_error_line(err)
    assert code == 2 and "joint 'joint2'" in line and "--ignore-limits" in line and "joint_limits=" not in line


def _assert_our_error_alone(exc: BaseException) -> None:
    """Neither cause nor shown context: a traceback starts with our error."""
    assert exc.__cause__ is None and (exc.__context__ is None or exc.__suppress_context__)
    assert "RefusedConfiguration" not in "".join(traceback.format_exception(exc))


@pytest.mark.parametrize("query", ["check_collision", "distance", "check_batch", "distance_batch",
                                   "colliding_pairs", "pair_distances"])
def test_joint_limit_error_in_python_names_the_constructor_argument_and_shows_alone(query):
    checker = CollisionChecker(URDF)
    with pytest.raises(JointLimitError) as info:
        getattr(checker, query)(np.array(OUTSIDE))
    message = str(info.value)
    assert "CollisionChecker(..., joint_limits='ignore')" in message and "checker.joint_limits = 'ignore'" in message
    _assert_our_error_alone(info.value)


def test_joint_limits_attribute_is_validated_and_takes_effect():
    checker = CollisionChecker(URDF, scene=load_planning_scene(SCENE))
    with pytest.raises(ParameterError, match="'raise' or 'ignore', got 'typo'"):
        checker.joint_limits = "typo"
    assert checker.joint_limits == "raise"
    checker.joint_limits = "ignore"
    assert isinstance(checker.check_collision(np.array(OUTSIDE)), bool)
    assert checker.check_batch(np.array([OUTSIDE])).shape == (1,)
    assert checker.distance(np.array(OUTSIDE)).pair is not None  # the scene is still there
    checker.joint_limits = "raise"
    with pytest.raises(JointLimitError):
        checker.check_collision(np.array(OUTSIDE))


def test_shortcut_of_a_path_outside_the_limits_raises_our_error_alone():
    checker = CollisionChecker(URDF)
    with pytest.raises(JointLimitError) as info:
        planner.shortcut_path(checker, np.array([START, OUTSIDE, START]))
    _assert_our_error_alone(info.value)


def test_check_batch_reads_the_csv_that_plan_writes(capsys, tmp_path):
    Q = np.array([START, IN_TABLE, START])
    names = CollisionChecker(URDF).robot.actuated_joint_names
    csv = save_path_files(tmp_path, Q, names)["path.csv"]
    code, out, err = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE, "--batch", csv, "--json")
    doc = json.loads(out)
    assert code == 1 and doc["n_configs"] == 3 and list(doc["colliding_indices"]) == [1], err
    shuffled = tmp_path / "shuffled.csv"  # columns named in another order are put in joint order
    order = [6, 0, 1, 2, 3, 4, 5]
    np.savetxt(shuffled, Q[:, order], delimiter=",", header=",".join(names[k] for k in order), comments="")
    code, out, _ = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE, "--batch", shuffled, "--json")
    assert list(json.loads(out)["colliding_indices"]) == [1]
    plain = tmp_path / "plain.txt"  # no header, any name
    np.savetxt(plain, Q, delimiter=",")
    code, out, _ = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE, "--batch", plain, "--json")
    assert json.loads(out)["n_colliding"] == 1


def test_check_batch_refuses_objects_and_bad_csv_saying_what_it_accepts(capsys, tmp_path):
    pickled = tmp_path / "q.npy"
    np.save(pickled, np.array([{"q": 1}], dtype=object), allow_pickle=True)
    bad = tmp_path / "q.csv"
    bad.write_text("joint1,joint2\n0,1\n")
    for path, needle in ((pickled, "Python objects"), (bad, "must name each joint once")):
        code, _, err = run(capsys, "check", URDF, "--batch", path)
        line = one_error_line(err)
        assert code == 2 and needle in line and "allow_pickle" not in line
    code, _, err = run(capsys, "check", URDF, "--batch", pickled)
    assert ".npy file of numbers" in err and "CSV" in err


def test_batch_label_mismatch_names_the_field_before_any_cluster_starts(capsys, tmp_path, monkeypatch):
    need("distributed")
    need("pyarrow")
    from fieldplan.app.commands import batch
    from fieldplan.distributed import LabelJob, RobotSpec, run_job

    out_dir = tmp_path / "labels"
    run_job(LabelJob(RobotSpec(URDF), n=8, seed=0), str(out_dir))

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(batch, "connect", no_cluster)
    code, _, err = run(capsys, "batch", "label", URDF, "--n", "9", "--out", out_dir)
    line = one_error_line(err)
    assert code == 2 and "n: 8 (the dataset's job) vs 9 (this job)" in line


# ------------------------------------------------------------------ 5. argument parsing


@pytest.mark.parametrize("argv, needles", [
    (["check", URDF, "--q", *START, "--pad", "0.01"], ["unrecognized arguments: --pad", "did you mean --padding?"]),
    (["check", URDF, "--q", *START, "--paddng", "0.01"],
     ["--paddng", "did you mean --padding?", "usage: fieldplan check", "see 'fieldplan check --help'"]),
    (["plan", URDF, "--start", *START, "--goal", *START, "--seed", "-1"], ["argument --seed", "-1"]),
    (["demo", "--seed", "-3"], ["argument --seed"]),
    (["plan", URDF, "--start", *START, "--goal", *START, "--seed", "x"],
     ["argument --seed", "'x' is not an integer"]),
    (["batch", "label", URDF, "--n", "0", "--out", "x"], ["argument --n", "must be at least 1, got 0"]),
    (["batch", "label", URDF, "--n", "3", "--out", "x", "--workers", "two"],
     ["argument --workers", "'two' is not an integer"]),
    (["batch", "label", URDF, "--n", "3", "--out", "x", "--sed", "1"], ["did you mean --seed?", "fieldplan batch label"]),
])
def test_parsing_errors_name_the_option_and_the_command(capsys, argv, needles):
    code, _, err = run(capsys, *argv)
    line = one_error_line(err)
    assert code == 2
    for needle in needles:
        assert needle in line, (needle, line)


def test_a_closed_stdout_pipe_ends_quietly_with_status_0(panda):
    proc = subprocess.Popen([sys.executable, "-m", "fieldplan.app.cli", "info", str(panda[0]), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before a line is written, as `| head -1` soon is
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0 and err == ""


def test_package_dir_is_normalised_and_a_copied_urdf_says_how_to_find_its_package(capsys, tmp_path, panda):
    copied = tmp_path / "panda.urdf"
    shutil.copy(panda[0], copied)
    code, _, err = run(capsys, "info", copied)
    line = one_error_line(err)
    assert code == 2 and "--package-dir" in line and "package_dirs=" in line
    share = fieldplan.robot.example_robots.robots_dir()  # .../example-robot-data/robots
    code, out, err = run(capsys, "info", copied, "--package-dir", f"{share}/..")
    assert code == 0, err
    with pytest.raises(MeshNotFoundError, match=r"package_dirs=\[\.\.\.\]"):
        CollisionChecker(copied)
    assert CollisionChecker(copied, package_dirs=[f"{share}/../robots/.."]).robot.name == "panda"


def test_configuration_error_is_still_a_value_error():  # the typed errors stay catchable as before
    assert issubclass(JointLimitError, ConfigurationError) and issubclass(JointLimitError, ValueError)
    assert str(JointLimitError("a problem")) == "a problem" and JointLimitError("p", "fix").problem == "p"
