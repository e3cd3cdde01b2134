"""``fieldplan plan --timed``: the trajectory files, the scales and rate, and their usage errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import need
from test_cli import REQUEST, SCENE, SRDF, URDF, assert_one_line_error, run

from fieldplan import Trajectory

PLAN = ("plan", URDF, "--srdf", SRDF, "--scene", SCENE, "--request", REQUEST)


def test_plan_timed_writes_the_trajectory(capsys, tmp_path):
    need("matplotlib")
    out = tmp_path / "p"
    code, stdout, err = run(capsys, *PLAN, "--out", str(out), "--timed", "--rate", "50",
                            "--velocity-scale", "0.5", "--acceleration-scale", "0.5")
    assert code == 0, err
    assert "trajectory: " in stdout and "corners blended, certified clearance" in stdout
    traj = Trajectory.load(out / "trajectory.json")
    assert np.allclose(traj.max_acceleration, 0.5)  # half the 1 rad/s^2 default
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + traj.sample_uniform(50.0).times.size
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.array_equal(traj.sample(traj.duration).positions, np.load(out / "path.npy")[-1])


def test_plan_timed_json(capsys, tmp_path):
    code, stdout, err = run(capsys, *PLAN, "--out", str(tmp_path / "p"), "--timed", "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    t = doc["trajectory"]
    assert t["duration"] > 0 and 0 <= t["blended"] <= t["corners"] and t["clearance"] > 0
    assert {"trajectory.json", "trajectory.csv", "trajectory.png"} <= set(doc["files"])


@pytest.mark.parametrize("args, needle", [
    (("--rate", "10"), "--rate needs --timed"),
    (("--velocity-scale", "0.5"), "--velocity-scale needs --timed"),
    (("--timed", "--rate", "0"), "--rate"),
    (("--timed", "--velocity-scale", "1.5"), "--velocity-scale"),
    (("--timed", "--acceleration-scale", "0"), "--acceleration-scale"),
])
def test_plan_timed_usage_errors(capsys, tmp_path, args, needle):
    code, _, err = run(capsys, *PLAN, "--out", str(tmp_path / "p"), *args)
    assert code == 2
    assert_one_line_error(err, needle)


def test_trajectory_plot_refuses_mismatched_arrays(tmp_path):
    need("matplotlib")
    from fieldplan import ShapeError
    from fieldplan.app.plots import plot_trajectory

    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ShapeError):
        plot_trajectory(tmp_path / "t.png", t, np.zeros((5, 2)), np.zeros((5, 2)), np.zeros((4, 2)), ["a", "b"],
                        lower=[-1, -1], upper=[1, 1], max_velocity=[1, 1], max_acceleration=[1, 1])
