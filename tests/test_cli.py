"""The ``fieldplan`` command line: every command, its JSON form and its error paths."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from conftest import need

from fieldplan.app import cli
from fieldplan.data import demo_request_path, demo_scene_path, demo_srdf_path, demo_urdf_path

URDF = str(demo_urdf_path())
SRDF = str(demo_srdf_path())
SCENE = str(demo_scene_path())
REQUEST = str(demo_request_path())
JOINTS = [f"joint{i}" for i in range(1, 8)]
START = [0.4709, 1.0543, 0.0, 1.1658, 0.0, 0.9215, 0.0]  # beside the bin, free
IN_TABLE = [0.0, 1.76, 0.0, 1.2, 0.0, 0.0, 0.0]  # links 5 and 6 inside the table


def run(capsys, *argv):
    """(exit status, stdout, stderr) of ``main(argv)``."""
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err: str, *needles: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("fieldplan: error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


# ------------------------------------------------------------------ parser / help


def test_help_lists_every_command(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0
    for name in ("demo", "info", "check", "plan", "bench"):
        assert name in out


@pytest.mark.parametrize(
    "command, needles",
    [
        ("demo", ["--out", "--seed", "--json", "seconds"]),
        ("info", ["--srdf", "--package-dir", "--json", "rad or m"]),
        ("check", ["--q", "--q-dict", "--batch", "--padding", "in m", "rad"]),
        ("plan", ["--start", "--goal", "--request", "--time-limit", "seconds", "[rad]"]),
        ("bench", ["--n", "--robot", "configs/s"]),
    ],
)
def test_each_command_help_explains_its_options_with_units(capsys, command, needles):
    code, out, _ = run(capsys, command, "--help")
    assert code == 0
    flat = " ".join(out.split())
    for n in needles:
        assert n in flat, (command, n)


def test_no_command_is_a_usage_error(capsys):
    code, out, err = run(capsys)
    assert code == 2 and out == ""
    assert_one_line_error(err, "command is required")


def test_unknown_option_is_a_usage_error_in_one_line(capsys):
    code, _, err = run(capsys, "info", URDF, "--bogus")
    assert code == 2
    assert_one_line_error(err, "--bogus")


def test_parse_args_returns_a_namespace():
    args = cli.parse_args(["check", URDF, "--q", "0.1,0.2", "0.3", "--padding", "0.01"])
    assert args.command == "check" and args.q == ["0.1,0.2", "0.3"] and args.padding == 0.01
    assert args.debug is False
    assert cli.parse_args(["--debug", "info", URDF]).debug is True
    assert cli.parse_args(["info", URDF, "--debug"]).debug is True


def test_run_exits_with_the_status_of_main(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["fieldplan", "info", "no-such-robot.urdf"])
    with pytest.raises(SystemExit) as exc:
        cli.run()
    assert exc.value.code == 2
    assert_one_line_error(capsys.readouterr().err, "no-such-robot.urdf")


# ------------------------------------------------------------------ info


def test_info_lists_links_joints_geometry_and_pairs(capsys):
    code, out, err = run(capsys, "info", URDF, "--srdf", SRDF)
    assert code == 0, err
    assert "fieldplan_demo_arm" in out
    for j in JOINTS:
        assert j in out
    assert "revolute" in out and "[-2.8973, 2.8973] rad" in out
    lines = {line.split()[0]: line for line in out.splitlines() if "checked as" in line}
    assert lines["link7"].endswith("checked as hull of 43 vertices")  # a mesh: its hull
    assert lines["link2"].endswith("checked as exact cylinder")  # a cylinder: exactly, not a sampled hull
    assert "hull vertices" not in out
    assert "active collision pairs (9)" in out
    assert "(srdf: Never)" in out and "(adjacent)" in out
    assert "links without collision geometry: tcp" in out


def test_info_json(capsys):
    code, out, _ = run(capsys, "info", URDF, "--srdf", SRDF, "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["n_dof"] == 7
    assert [j["name"] for j in doc["joints"] if j["actuated"]] == JOINTS
    j1 = doc["joints"][0]
    assert j1["type"] == "revolute" and j1["axis"] == [0.0, 0.0, 1.0] and j1["upper"] == pytest.approx(2.8973)
    geo = {g["link"]: g for g in doc["geometry"]}
    assert geo["link7"]["kinds"] == ["mesh"] and geo["link7"]["hull_vertices"] > 4
    assert geo["link7"]["checked_as"] == ["hull of 43 vertices"]
    assert geo["base"]["checked_as"] == ["exact box", "exact cylinder"]
    assert geo["tcp"]["source"] == "none"
    assert len(doc["active_pairs"]) == 9
    reasons = {s["reason"] for s in doc["skipped_pairs"]}
    assert reasons == {"adjacent", "srdf"}


def test_info_without_srdf_checks_more_pairs(capsys):
    code, out, _ = run(capsys, "info", URDF, "--json")
    assert code == 0
    assert len(json.loads(out)["active_pairs"]) > 9


def test_info_missing_robot_file(capsys, tmp_path):
    code, out, err = run(capsys, "info", str(tmp_path / "missing.urdf"))
    assert code == 2 and out == ""
    assert_one_line_error(err, "missing.urdf")


def test_info_missing_srdf_file(capsys, tmp_path):
    code, _, err = run(capsys, "info", URDF, "--srdf", str(tmp_path / "none.srdf"))
    assert code == 2
    assert_one_line_error(err, "none.srdf")


def test_info_malformed_urdf(capsys, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    code, _, err = run(capsys, "info", str(bad))
    assert code == 2
    assert_one_line_error(err)


def test_debug_shows_the_traceback(capsys, tmp_path):
    code, _, err = run(capsys, "--debug", "info", str(tmp_path / "missing.urdf"))
    assert code == 2
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("fieldplan: error:")


# ------------------------------------------------------------------ check


def test_check_free_configuration(capsys):
    code, out, err = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE,
                         "--q", *map(str, START))
    assert code == 0, err
    assert "in collision: no" in out
    assert "minimum distance: 0.04" in out and "witness on" in out


def test_check_colliding_configuration_json(capsys):
    code, out, _ = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE,
                       "--q", ",".join(map(str, IN_TABLE)), "--json")
    assert code == 1  # in collision
    doc = json.loads(out)
    assert doc["in_collision"] is True
    assert ["link5", "table"] in doc["colliding_pairs"]
    md = doc["min_distance"]
    assert md["distance"] < 0 and md["in_collision"] is True
    assert len(md["point_a"]) == 3 and len(md["point_b"]) == 3
    assert set(md["pair"]) & {"table"}


def test_check_comma_space_and_dict_forms_agree(capsys):
    base = ["check", URDF, "--srdf", SRDF, "--scene", SCENE, "--json"]
    docs = []
    for form in (
        ["--q", *map(str, START)],
        ["--q", ",".join(map(str, START))],
        ["--q-dict", ",".join(f"{j}={v}" for j, v in zip(JOINTS, START))],
    ):
        code, out, _ = run(capsys, *base, *form)
        assert code == 0
        docs.append(json.loads(out)["min_distance"]["distance"])
    assert docs[0] == docs[1] == docs[2]


def test_check_without_scene_ignores_obstacles(capsys):
    code, out, _ = run(capsys, "check", URDF, "--srdf", SRDF, "--q", *map(str, IN_TABLE), "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["in_collision"] is False and doc["n_obstacles"] == 0


def test_check_padding_turns_near_into_collision(capsys):
    base = ["check", URDF, "--srdf", SRDF, "--scene", SCENE, "--q", *map(str, START), "--json"]
    assert json.loads(run(capsys, *base)[1])["in_collision"] is False
    code, out, _ = run(capsys, *base, "--padding", "0.05")
    assert code == 1 and json.loads(out)["in_collision"] is True


def test_check_wrong_q_length(capsys):
    code, out, err = run(capsys, "check", URDF, "--q", "0.1", "0.2")
    assert code == 2 and out == ""
    assert_one_line_error(err, "2 value(s)", "needs 7", "joint1")


def test_check_unknown_joint_name(capsys):
    code, _, err = run(capsys, "check", URDF, "--q-dict", "joint1=0,elbow=1")
    assert code == 2
    assert_one_line_error(err, "elbow", "joint7")


def test_check_q_dict_missing_joints(capsys):
    code, _, err = run(capsys, "check", URDF, "--q-dict", "joint1=0.2")
    assert code == 2
    assert_one_line_error(err, "missing", "joint2")


def test_check_non_numeric_q_is_a_usage_error(capsys):
    code, _, err = run(capsys, "check", URDF, "--q", "0.1", "abc")
    assert code == 2
    assert_one_line_error(err, "'abc' is not a number")


def test_check_malformed_q_dict_is_a_usage_error(capsys):
    code, _, err = run(capsys, "check", URDF, "--q-dict", "joint1:0.3")
    assert code == 2
    assert_one_line_error(err, "joint=value")


def test_check_needs_exactly_one_configuration_source(capsys, tmp_path):
    code, _, err = run(capsys, "check", URDF)
    assert code == 2
    assert_one_line_error(err, "--batch")
    np.save(tmp_path / "q.npy", np.zeros((2, 7)))
    code, _, err = run(capsys, "check", URDF, "--q", *["0"] * 7, "--batch", str(tmp_path / "q.npy"))
    assert code == 2


def test_check_outside_joint_limits(capsys):
    q = list(START)
    q[1] = 3.0
    code, _, err = run(capsys, "check", URDF, "--q", *map(str, q))
    assert code == 2
    assert_one_line_error(err, "joint2", "limits")
    code, out, _ = run(capsys, "check", URDF, "--q", *map(str, q), "--ignore-limits")
    assert code == (1 if "in collision: YES" in out else 0) and "in collision" in out


def test_check_missing_scene_file(capsys, tmp_path):
    code, _, err = run(capsys, "check", URDF, "--scene", str(tmp_path / "nope.yaml"),
                       "--q", *map(str, START))
    assert code == 2
    assert_one_line_error(err, "nope.yaml")


@pytest.mark.parametrize(
    "text, needle",
    [
        ("world: [unclosed", "YAML"),
        ("- just\n- a list\n", "mapping"),
        (
            (
                "world:\n  collision_objects:\n    - id: box\n      primitives:\n"
                "        - {type: box, dimensions: [0.1, -0.2, 0.3]}\n"
                "      primitive_poses:\n        - {position: [0, 0, 0], orientation: [0, 0, 0, 1]}\n"
            ),
            "box",
        ),
    ],
)
def test_check_bad_scene_file(capsys, tmp_path, text, needle):
    bad = tmp_path / "scene.yaml"
    bad.write_text(text)
    code, _, err = run(capsys, "check", URDF, "--scene", str(bad), "--q", *map(str, START))
    assert code == 2
    assert_one_line_error(err, needle)


def test_check_batch_counts_and_throughput(capsys, tmp_path):
    Q = np.array([START, IN_TABLE, START])
    f = tmp_path / "q.npy"
    np.save(f, Q)
    code, out, err = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE, "--batch", str(f))
    assert code == 1, err  # one configuration collides
    assert "3 configurations" in out and "in collision: 1 (33.3%), free: 2" in out
    assert "configs/s" in out
    code, out, _ = run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE, "--batch", str(f), "--json")
    doc = json.loads(out)
    assert doc["n_configs"] == 3 and doc["n_colliding"] == 1 and doc["colliding_indices"] == [1]
    assert {"check_configs_per_s", "distance_configs_per_s"} <= set(doc)
    assert doc["min_distance"] < 0
    np.save(f, Q[[0, 2]])
    assert run(capsys, "check", URDF, "--srdf", SRDF, "--scene", SCENE, "--batch", str(f))[0] == 0


def test_check_batch_wrong_shape(capsys, tmp_path):
    f = tmp_path / "q.npy"
    np.save(f, np.zeros((4, 3)))
    code, _, err = run(capsys, "check", URDF, "--batch", str(f))
    assert code == 2
    assert_one_line_error(err, "(4, 3)", "(N, 7)")


def test_check_batch_not_an_npy_file(capsys, tmp_path):
    f = tmp_path / "q.npy"
    f.write_text("not numpy")
    code, _, err = run(capsys, "check", URDF, "--batch", str(f))
    assert code == 2
    assert_one_line_error(err, "q.npy")


def test_check_batch_missing_file(capsys, tmp_path):
    code, _, err = run(capsys, "check", URDF, "--batch", str(tmp_path / "none.npy"))
    assert code == 2
    assert_one_line_error(err, "none.npy")


# ------------------------------------------------------------------ bench


def test_bench_fieldplan_only(capsys):
    code, out, err = run(capsys, "bench", "--n", "50", "--peers")
    assert code == 0, err
    assert "fieldplan" in out and "configs/s" in out
    code, out, _ = run(capsys, "bench", "--n", "50", "--peers", "--json")
    doc = json.loads(out)
    assert doc["n"] == 50 and doc["rows"][0]["engine"] == "fieldplan, 1 thread"
    assert "check_configs_per_s" in doc["rows"][0]


def test_bench_with_coal_agrees_with_fieldplan(capsys):
    need("coal")
    need("pinocchio")
    code, out, err = run(capsys, "bench", "--n", "200", "--robot", "panda", "--peers", "coal", "--json")
    assert code == 0, err
    doc = json.loads(out)
    if doc["skipped"]:
        pytest.fail(f"coal peer skipped: {doc['skipped']}")
    coal_row = next(r for r in doc["rows"] if r["engine"].startswith("coal"))
    assert coal_row["agreement"] >= 0.99
    assert coal_row["max_distance_difference_m"] < 1e-5
    assert "check vs coal" in doc["ratios"]


def test_bench_bad_n(capsys):
    code, _, err = run(capsys, "bench", "--n", "0")
    assert code == 2
    assert_one_line_error(err, "--n")


# ------------------------------------------------------------------ helpers


def test_plain_converts_numpy_and_non_finite_values():
    doc = cli._plain({"a": np.arange(3), "b": np.float64(np.inf), "c": (1, np.int64(2)), "d": np.bool_(True)})
    assert doc == {"a": [0, 1, 2], "b": None, "c": [1, 2], "d": True}
    json.dumps(doc)


def test_progress_bar_is_silent_when_disabled(capsys):
    with cli.Progress("x", total=10, enabled=False) as bar:
        bar.update_to(5)
    assert capsys.readouterr().err == ""


def test_progress_bar_fallback_draws_when_enabled(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)  # import fails -> built-in bar
    with cli.Progress("work", total=4, enabled=True) as bar:
        bar.update_to(2, "half")
    err = capsys.readouterr().err
    assert "50%" in err and "work: half" in err


# ------------------------------------------------------------------ plan


def _check_png(path, min_std=0.03):
    import matplotlib.image as mpimg

    assert path.is_file(), path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] >= 300 and img.shape[1] >= 500, img.shape
    assert img[..., :3].std() > min_std, path
    return img


def test_plan_from_request_writes_path_and_pictures(capsys, tmp_path):
    need("matplotlib")
    need("plotly")
    out = tmp_path / "plan"
    code, stdout, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE,
                            "--request", REQUEST, "--out", str(out), "--seed", "1", "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["status"] == "success" and doc["certified"] is True
    P = np.load(out / "path.npy")
    assert P.shape == (doc["n_path_points"], 7)
    assert np.allclose(P[0], START, atol=1e-9)
    header = (out / "path.csv").read_text().splitlines()[0]
    assert header.split(",") == JOINTS
    assert np.allclose(np.loadtxt(out / "path.csv", delimiter=",", skiprows=1), P, atol=1e-8)
    for name in ("joints.png", "clearance.png"):
        _check_png(out / name)
    html = (out / "viewer.html").read_text()
    assert "fieldplan-status" in html and len(html) > 100_000


def test_plan_with_start_and_goal_prints_summary(capsys, tmp_path):
    goal = list(START)
    goal[0] = 0.2
    code, out, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE,
                         "--start", *map(str, START), "--goal", ",".join(map(str, goal)),
                         "--out", str(tmp_path / "p"), "--time-limit", "5")
    assert code == 0, err
    assert "status: success" in out and "minimum clearance" in out and "local minima: met" in out
    assert "certified collision-free: yes" in out


def test_plan_group_holds_the_other_joints(capsys, tmp_path):
    goal = list(START)
    goal[0] = 0.2
    out = tmp_path / "p"
    code, _, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE, "--group", "joint1,joint2",
                       "--start", *map(str, START), "--goal", *map(str, goal), "--out", str(out))
    assert code == 0, err
    P = np.load(out / "path.npy")
    assert np.array_equal(P[:, 2:], np.broadcast_to(np.asarray(START)[2:], P[:, 2:].shape))
    code, _, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE, "--group", "joint2",
                       "--start", *map(str, START), "--goal", *map(str, goal), "--out", str(out))
    assert code == 2 and "outside group" in err and "joint1" in err


def test_plan_request_group_needs_the_srdf(capsys, tmp_path):
    code, _, err = run(capsys, "plan", URDF, "--scene", SCENE, "--request", REQUEST,
                       "--out", str(tmp_path / "p"), "--time-limit", "5")
    assert code == 0 and "group 'arm' needs --srdf" in err
    code, _, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE, "--request", REQUEST,
                       "--group", "hand", "--out", str(tmp_path / "p"))
    assert code == 2 and "unknown planning group 'hand'" in err


def test_plan_start_in_collision_exits_1_with_status(capsys, tmp_path):
    code, out, _ = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE,
                       "--start", *map(str, IN_TABLE), "--goal", *map(str, START),
                       "--out", str(tmp_path / "p"), "--json")
    assert code == 1
    assert json.loads(out)["status"] == "start_in_collision"


def test_plan_needs_start_and_goal_or_request(capsys):
    code, _, err = run(capsys, "plan", URDF, "--start", *map(str, START))
    assert code == 2
    assert_one_line_error(err, "--goal")
    code, _, err = run(capsys, "plan", URDF, "--request", REQUEST, "--start", *map(str, START))
    assert code == 2
    assert_one_line_error(err, "not both")


def test_plan_wrong_goal_length(capsys):
    code, _, err = run(capsys, "plan", URDF, "--start", *map(str, START), "--goal", "0", "1")
    assert code == 2
    assert_one_line_error(err, "--goal", "needs 7")


def test_plan_bad_request_file(capsys, tmp_path):
    bad = tmp_path / "req.yaml"
    bad.write_text("start_state:\n  joint_state:\n    name: [joint1, elbow]\n    position: [0, 1]\n"
                   "goal_constraints: []\n")
    code, _, err = run(capsys, "plan", URDF, "--request", str(bad))
    assert code == 2
    assert_one_line_error(err, "elbow")
    code, _, err = run(capsys, "plan", URDF, "--request", str(tmp_path / "none.yaml"))
    assert code == 2
    assert_one_line_error(err, "none.yaml")


def test_plan_bad_time_limit(capsys):
    code, _, err = run(capsys, "plan", URDF, "--request", REQUEST, "--time-limit", "-1")
    assert code == 2
    assert_one_line_error(err, "--time-limit")


# ------------------------------------------------------------------ demo


DEMO_FILES = ("path.npy", "path.csv", "landscape.png", "joints.png", "clearance.png",
              "snapshot.png", "viewer.html", "trajectory.json", "trajectory.csv", "trajectory.png")


def test_demo_default_settings_write_every_artefact(capsys, tmp_path):
    """The real default path (60 x 60 landscape, 60 frames) once."""
    need("matplotlib")
    need("plotly")
    out = tmp_path / "demo"
    code, stdout, err = run(capsys, "demo", "--out", str(out))
    assert code == 0, err
    for needle in ("status: success", "planning time", "before smoothing", "after",
                   "minimum clearance", "local minima: met", "escaped", "queries:",
                   "certified collision-free: yes"):
        assert needle in stdout, needle
    for name in DEMO_FILES:
        assert (out / name).is_file(), name
    for name in ("landscape.png", "joints.png", "clearance.png", "snapshot.png"):
        _check_png(out / name)
    P = np.load(out / "path.npy")
    assert P.ndim == 2 and P.shape[1] == 7 and len(P) >= 2
    import re

    html = (out / "viewer.html").read_text()
    frames = int(re.search(r'data-frames="(\d+)"', html).group(1))
    assert 2 <= frames <= 60


def test_demo_json_small_grid(capsys, tmp_path):
    out = tmp_path / "demo"
    code, stdout, err = run(capsys, "demo", "--out", str(out), "--grid", "12", "--frames", "8",
                            "--seed", "3", "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["status"] == "success" and doc["certified"] is True
    assert set(doc["files"]) == set(DEMO_FILES)
    assert doc["raw_path_length"] >= doc["path_length"] > 0
    assert doc["local_minima_met"] >= doc["local_minima_escaped"] >= 0
    assert doc["n_distance_queries"] > 0
    assert 'data-frames="8"' in (out / "viewer.html").read_text()
    assert {"load", "plan", "certify", "figures", "landscape", "snapshot"} == set(doc["timings"])


def test_demo_bad_grid_is_a_usage_error(capsys, tmp_path):
    code, _, err = run(capsys, "demo", "--out", str(tmp_path), "--grid", "1")
    assert code == 2
    assert_one_line_error(err, "--grid")


def test_run_demo_library_function_does_not_print(capsys, tmp_path):
    from fieldplan.app.demo import run_demo

    stages = []
    res = run_demo(tmp_path / "d", grid=8, max_frames=4, progress=lambda s, f: stages.append(f))
    out, err = capsys.readouterr()
    assert out == "" and err == ""
    assert stages[0] == 0.0 and stages[-1] == 1.0 and stages == sorted(stages)
    assert res.certified and set(res.files) == set(DEMO_FILES)


# ------------------------------------------------------------------ exit codes, JSON errors, warnings


def test_check_exit_status_is_0_free_1_collision_2_error(capsys, tmp_path):
    base = ["check", URDF, "--srdf", SRDF, "--scene", SCENE]
    assert run(capsys, *base, "--q", *map(str, START))[0] == 0
    assert run(capsys, *base, "--q", *map(str, IN_TABLE))[0] == 1
    assert run(capsys, *base, "--q", "0.1")[0] == 2  # wrong length: input error
    assert run(capsys, *base, "--bogus")[0] == 2  # usage error
    assert run(capsys, "check", str(tmp_path / "none.urdf"), "--q", "0")[0] == 2


@pytest.mark.parametrize(
    "argv, error_type, needle",
    [
        (["info", "missing.urdf", "--json"], "MissingFileError", "missing.urdf"),
        (["check", URDF, "--q", "0.1", "--json"], "ConfigurationError", "needs 7"),
        (["check", URDF, "--q", "0.1", "abc", "--json"], "UsageError", "'abc' is not a number"),
        (["check", URDF, "--json"], "UsageError", "--batch"),
    ],
)
def test_json_errors_print_a_json_object_with_type_and_message(capsys, argv, error_type, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    doc = json.loads(out)
    assert doc["error"]["type"] == error_type and needle in doc["error"]["message"]
    assert_one_line_error(err, needle)


def misspelt_demo_arm(tmp_path):
    """A copy of the demo arm (with its meshes) whose first <limit> says lowr= for lower=."""
    import shutil

    folder = shutil.copytree(demo_urdf_path().parent, tmp_path / "data")
    urdf = folder / demo_urdf_path().name
    urdf.write_text(urdf.read_text().replace("<limit lower=", "<limit lowr=", 1))
    return urdf


def test_library_warnings_are_shown_on_stderr(capsys, tmp_path):
    urdf = misspelt_demo_arm(tmp_path)
    code, out, err = run(capsys, "info", str(urdf))
    assert code == 0 and "robot 'fieldplan_demo_arm'" in out
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fieldplan: warning: ")
    assert "unknown attribute 'lowr' in <limit> of <joint name='joint1'>" in lines[0]


def test_info_strict_turns_warnings_into_errors(capsys, tmp_path):
    urdf = misspelt_demo_arm(tmp_path)
    code, out, err = run(capsys, "info", str(urdf), "--strict")
    assert code == 2 and out == ""
    assert_one_line_error(err, "'lowr'", "strict mode")
    assert run(capsys, "info", URDF, "--srdf", SRDF, "--strict")[0] == 0


def test_srdf_entry_naming_an_unknown_link_warns_in_info_and_fails_when_strict(capsys, tmp_path):
    srdf = tmp_path / "arm.srdf"
    srdf.write_text(demo_srdf_path().read_text().replace("</robot>",
                    '<disable_collisions link1="link1" link2="ghost" reason="Never"/></robot>'))
    code, _, err = run(capsys, "info", URDF, "--srdf", str(srdf))
    assert code == 0 and "fieldplan: warning:" in err and "'ghost'" in err and "entry skipped" in err
    code, _, err = run(capsys, "info", URDF, "--srdf", str(srdf), "--strict")
    assert code == 2
    assert_one_line_error(err, "ghost", "strict mode")


# ------------------------------------------------------------------ plan failures


def test_failed_plan_writes_no_path_file(capsys, tmp_path):
    out = tmp_path / "p"
    code, stdout, _ = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE,
                          "--start", *map(str, IN_TABLE), "--goal", *map(str, START), "--out", str(out))
    assert code == 1
    assert "status: start_in_collision" in stdout and "no path files written" in stdout
    assert not (out / "path.csv").exists() and not (out / "path.npy").exists()


def test_goal_outside_joint_limits_reports_the_status_naming_the_joint(capsys, tmp_path):
    goal = list(START)
    goal[1] = 3.2  # joint2 is limited to +-1.7628
    out = tmp_path / "p"
    code, stdout, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE, "--start",
                            *map(str, START), "--goal", *map(str, goal), "--out", str(out), "--json")
    assert code == 1, err
    doc = json.loads(stdout)
    assert doc["status"] == "out_of_joint_limits" and "joint2=3.2" in doc["message"]
    assert doc["files"] == {} and not out.exists()
    code, stdout, _ = run(capsys, "plan", URDF, "--start", *map(str, START), "--goal", *map(str, goal),
                          "--out", str(out))
    assert code == 1 and "status: out_of_joint_limits (goal is outside the joint limits: joint2=3.2" in stdout


def test_clamp_limits_moves_the_goal_onto_the_limit_with_a_warning(capsys, tmp_path):
    goal = list(START)
    goal[0] = 3.0  # joint1 is limited to +-2.8973
    code, stdout, err = run(capsys, "plan", URDF, "--srdf", SRDF, "--scene", SCENE, "--start",
                            *map(str, START), "--goal", *map(str, goal), "--clamp-limits",
                            "--out", str(tmp_path / "p"), "--json")
    assert "fieldplan: warning: goal clamped onto the joint limits: joint1: 3 -> 2.8973" in err
    doc = json.loads(stdout)
    assert doc["goal"][0] == pytest.approx(2.8973) and doc["status"] != "out_of_joint_limits"
    assert code == (0 if doc["status"] == "success" else 1)


# ------------------------------------------------------------------ view


def test_view_writes_the_viewer_of_configurations_over_the_scene(capsys, tmp_path):
    out = tmp_path / "view"
    code, stdout, err = run(capsys, "view", URDF, "--srdf", SRDF, "--scene", SCENE,
                            "--q", "0", "1.76", "0", "1.2", "0", "0", "0", "--q", "0,0,0,0,0,0,0", "--out", str(out))
    assert code == 0, err
    assert stdout.splitlines() == [
        "robot 'fieldplan_demo_arm', 2 configuration(s), 6 obstacles",
        "  q 1: in collision: link5 - table, link6 - table",
        "  q 2: free, minimum distance 0.0800 m",
        f"wrote viewer.html into {out}",
    ]
    page = (out / "viewer.html").read_text()
    assert "fieldplan view: fieldplan_demo_arm" in page and '"q 2"' in page  # the second frame's label


def test_view_without_q_shows_the_robot_at_zero_and_refuses_a_wrong_q(capsys, tmp_path):
    code, stdout, _ = run(capsys, "view", URDF, "--out", str(tmp_path))
    assert code == 0 and "1 configuration(s), 0 obstacles" in stdout and (tmp_path / "viewer.html").is_file()
    code, _, err = run(capsys, "view", URDF, "--q", "0.1", "0.2", "--out", str(tmp_path / "bad"))
    assert code == 2 and "--q number 1 has 2 value(s); robot 'fieldplan_demo_arm' needs 7" in err
    assert not (tmp_path / "bad").exists()


def test_bench_takes_a_urdf_file_as_robot(capsys, tmp_path):
    code, stdout, err = run(capsys, "bench", "--robot", URDF, "--srdf", SRDF, "--n", "20", "--peers")
    assert code == 0, err
    assert "robot 'fieldplan_demo_arm'" in stdout and "9 active pairs" in stdout
    code, _, err = run(capsys, "bench", "--robot", str(tmp_path / "mine.urdf"), "--peers")
    assert code == 2 and "URDF file not found" in err
