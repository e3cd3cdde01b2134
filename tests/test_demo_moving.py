"""``fieldplan demo --moving``: a moving-obstacle scenario in closed loop, its viewer, its
clearance-over-time and separation-over-time plots, checked against
:func:`fieldplan.app.scenarios.run_scenario`."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import CUBE_F, CUBE_V, need

from fieldplan.app import cli, plots
from fieldplan.app.demo import subsample_indices
from fieldplan.app.scenarios import run_scenario, scenarios
from fieldplan.app.viewer import ViewMesh, write_viewer
from fieldplan.errors import ParameterError, ShapeError

need("matplotlib")
need("plotly")

#: The sphere crosses the pick motion at 0.5 m/s from t = 0: within 1.5 s the arm gives way to it
#: and is not at the goal yet (exit 1).
SCENARIO = "sphere 0.5 m/s"
DURATION = 1.5  # [s]
FRAMES = 7


def scenario(name: str, duration: float):
    return dataclasses.replace(next(s for s in scenarios() if s.name == name), duration=duration)


def run_cli(*argv: str) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``fieldplan ARGV`` run in-process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(argv))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def reference():
    """The same closed loop, run directly."""
    return run_scenario(scenario(SCENARIO, DURATION))


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """(exit status, JSON document, output folder) of one ``demo --moving --json`` run."""
    out = tmp_path_factory.mktemp("moving")
    code, stdout, err = run_cli("demo", "--moving", "--scenario", SCENARIO, "--duration", str(DURATION),
                                "--frames", str(FRAMES), "--out", str(out), "--json")
    assert err == "", err
    return code, json.loads(stdout), out


def _plotly(html: str) -> tuple[list[dict], list[dict]]:
    """(traces, frames) of the viewer: the JSON passed to Plotly.newPlot and Plotly.addFrames.

    The calls are the page's last ones: the embedded plotly.js itself names both functions.
    """
    decode = json.JSONDecoder().raw_decode
    at = html.index("[", html.rindex("Plotly.newPlot("))
    traces = decode(html, at)[0]
    at = html.index("[", html.rindex("Plotly.addFrames("))
    return traces, decode(html, at)[0]


def _vertices(trace: dict) -> np.ndarray:
    return np.stack([trace["x"], trace["y"], trace["z"]], axis=1)


def _trace_in_frames(traces, frames, name: str) -> list[np.ndarray]:
    """(n, 3) vertices of the trace called ``name`` in every frame."""
    index = [t.get("name") for t in traces].index(name)
    return [_vertices(f["data"][f["traces"].index(index)]) for f in frames]


# ------------------------------------------------------------------ the summary


def test_json_numbers_are_those_of_run_scenario(demo, reference):
    code, doc, out = demo
    assert not reference.reached  # what the scenario is chosen for
    assert code == 1  # not at the goal at the end
    assert doc["scenario"] == SCENARIO and doc["n_ticks"] == len(reference.statuses) == 300
    assert doc["reached"] is False and doc["time_to_goal"] is None  # inf: never at the goal
    assert doc["final_status"] == reference.statuses[-1].value
    assert doc["blocked_ticks"] == reference.blocked_ticks()
    assert doc["min_clearance"] == float(reference.clearances.min())
    k = int(np.argmin(reference.clearances))
    assert doc["min_clearance_time"] == float(reference.times[k])
    assert doc["min_clearance_status"] == reference.statuses[k].value
    unblocked = [c for c, s in zip(reference.clearances, reference.statuses) if s.value != "blocked"]
    assert doc["min_clearance_unblocked"] == min(unblocked) >= doc["min_clearance"]
    assert sum(doc["status_counts"].values()) == 300
    assert doc["status_counts"].get("blocked", 0) == reference.blocked_ticks()
    assert doc["viewer_frames"] == FRAMES
    assert {Path(p).name for p in doc["files"].values()} == set(doc["files"]) == {
        "viewer.html", "clearance.png", "separation.png"}
    j = int(np.argmin(reference.separations))
    assert doc["min_separation"] == float(reference.separations[j]) and doc["min_separation_time"] == reference.times[j]
    assert doc["evading_time"] == reference.evading_time()
    evading = [s.value == "evading" for s in reference.statuses]
    assert doc["evading_intervals"] == sum(b and not a for a, b in zip([False] + evading, evading))
    assert all(Path(p).parent == out for p in doc["files"].values())


def test_text_summary_says_what_happened(tmp_path, reference):
    code, stdout, err = run_cli("demo", "--moving", "--scenario", SCENARIO, "--duration", str(DURATION),
                                "--frames", "2", "--out", str(tmp_path))
    assert code == 1, err
    lines = stdout.splitlines()
    assert lines[0].startswith(f"fieldplan demo --moving: scenario {SCENARIO!r}")
    k = int(np.argmin(reference.clearances))
    for needle in (
        "closed loop: 1.50 s at 200 Hz, 300 ticks",
        f"goal reached: no ({reference.statuses[-1].value} at the end)",
        f"min certified clearance: {reference.clearances.min():.4f} m at {reference.times[k]:.2f} s"
        f" ({reference.statuses[k].value})",
        f"blocked ticks: {reference.blocked_ticks()} of 300",
        f"least separation from a moving obstacle: {reference.separations.min():.4f} m",
        f"wrote 3 files into {tmp_path}: clearance.png, separation.png, viewer.html (2 viewer frames)",
    ):
        assert any(needle in line for line in lines), (needle, stdout)


def test_a_scenario_that_reaches_its_goal_exits_0(tmp_path):
    reference = run_scenario(scenario("sphere 0.1 m/s", 8.0))
    assert reference.reached
    code, stdout, err = run_cli("demo", "--moving", "--scenario", "sphere 0.1 m/s", "--duration", "8",
                                "--frames", "2", "--out", str(tmp_path), "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["reached"] is True and doc["time_to_goal"] == reference.time_to_goal < 8.0
    assert doc["blocked_ticks"] == reference.blocked_ticks()


# ------------------------------------------------------------------ the files


def test_viewer_draws_the_obstacle_at_its_true_position_in_every_frame(demo, reference):
    _, doc, _ = demo
    traces, frames = _plotly(Path(doc["files"]["viewer.html"]).read_text(encoding="utf-8"))
    ticks = subsample_indices(len(reference.times), FRAMES)
    assert len(frames) == len(ticks) == FRAMES
    ball = _trace_in_frames(traces, frames, "ball")
    track = reference.positions["ball"][ticks]
    for v, centre in zip(ball, track):  # the sphere's hull is centred on its true position
        np.testing.assert_allclose(0.5 * (v.min(axis=0) + v.max(axis=0)), centre, atol=2e-3)
    travelled = track[-1] - track[0]
    (ob,) = reference.scenario.obstacles  # 0.5 m/s along -x, starting and stopping within 1 m/s^2
    t = reference.times[ticks]
    np.testing.assert_allclose(travelled, ob.position(t[-1]) - ob.position(t[0]), atol=1e-9)
    assert travelled[0] < -0.5 * (t[-1] - t[0]) * 0.5 and travelled[1] == travelled[2] == 0.0
    np.testing.assert_allclose(ball[-1] - ball[0], np.broadcast_to(travelled, ball[0].shape), atol=2e-4)
    # the arm moves too, and the static table stays out of the frames
    link = _trace_in_frames(traces, frames, "link7")
    assert np.abs(link[-1] - link[0]).max() > 0.05
    table = [t.get("name") for t in traces].index("table")
    assert all(table not in f["traces"] for f in frames)


def test_viewer_axes_hold_every_frame_and_its_slider_shows_time(demo, reference):
    _, doc, _ = demo
    html = Path(doc["files"]["viewer.html"]).read_text(encoding="utf-8")
    _, frames = _plotly(html)
    decode = json.JSONDecoder().raw_decode
    traces_end = decode(html, html.index("[", html.rindex("Plotly.newPlot(")))[1]
    layout = decode(html, html.index("{", traces_end))[0]  # newPlot's next argument
    every = np.concatenate([_vertices(d) for f in frames for d in f["data"]])
    for k, axis in enumerate(("xaxis", "yaxis", "zaxis")):
        lo, hi = layout["scene"][axis]["range"]
        assert layout["scene"][axis]["autorange"] is False
        assert lo <= every[:, k].min() and every[:, k].max() <= hi
    ticks = subsample_indices(len(reference.times), FRAMES)
    labels = [step["label"] for step in layout["sliders"][0]["steps"]]
    assert labels == [f"t = {reference.times[k]:.2f} s" for k in ticks]
    assert labels[-1] == f"t = {DURATION:.2f} s"


@pytest.mark.parametrize("name", ["clearance.png", "separation.png"])
def test_the_plots_are_images(demo, name):
    import matplotlib.image as mpimg

    _, doc, _ = demo
    path = Path(doc["files"][name])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] >= 300 and img.shape[1] >= 500
    assert img[..., :3].std() > 0.03


def test_the_default_scenario_evades_a_ball_that_keeps_coming_and_reaches_the_goal():
    """The scenario ``demo --moving`` runs by default: under the backup rule the arm evades and
    reaches the goal, never touched (coal, densely, against the ball's true trajectory); the stop
    rule, resting where it is blocked, is struck; and holding at the start or at the goal the arm
    would never be touched (the scenario is fair)."""
    need("pinocchio")
    from fieldplan.app.commands.demo import DEFAULT_SCENARIO
    from fieldplan.app.crossings import _peer, held_clearance, judge
    from fieldplan.app.scenarios import GOAL, START

    sc = scenario(DEFAULT_SCENARIO, 8.0)
    (ball,) = sc.obstacles
    assert ball.t_stop == np.inf  # it keeps coming
    peer = _peer(sc)
    assert held_clearance(peer, START, sc) > 0 and held_clearance(peer, GOAL, sc) > 0
    backup = judge(run_scenario(sc, escape=False))
    assert not backup.contact and backup.reached and backup.evading > 1.0
    assert judge(run_scenario(sc, escape=False, rule="stop")).contact


# ------------------------------------------------------------------ usage errors


def test_an_unknown_scenario_is_a_usage_error_naming_the_valid_ones(tmp_path):
    code, stdout, err = run_cli("demo", "--moving", "--scenario", "sphere 2 m/s", "--out", str(tmp_path / "x"))
    assert code == 2 and stdout == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fieldplan: error: ")
    for name in [s.name for s in scenarios()] + ["sphere 2 m/s"]:
        assert repr(name) in lines[0], name
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "0.001"])
def test_a_duration_shorter_than_one_tick_is_a_usage_error(tmp_path, value):
    code, _, err = run_cli("demo", "--moving", "--scenario", SCENARIO, "--duration", value, "--out", str(tmp_path / "x"))
    assert code == 2
    assert err.startswith("fieldplan: error: --duration must be at least one control period (0.005 s)")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--moving", "--grid", "10"], "--grid only applies to the planning demo"),
        (["--moving", "--seed", "1", "--time-limit", "2"], "--seed, --time-limit only applies to the planning demo"),
        (["--scenario", "box pushed"], "--scenario only applies to --moving"),
        (["--duration", "2"], "--duration only applies to --moving"),
    ],
)
def test_options_of_the_other_demo_are_usage_errors(tmp_path, argv, needle):
    code, _, err = run_cli("demo", *argv, "--out", str(tmp_path / "x"))
    assert code == 2 and needle in err, err
    assert not (tmp_path / "x").exists()


# ------------------------------------------------------------------ the pieces


def test_write_viewer_checks_its_moving_obstacles(tmp_path):
    robot = [[ViewMesh("link", CUBE_V, CUBE_F)] for _ in range(3)]
    ball = [[ViewMesh("ball", CUBE_V + [0.1 * k, 0, 0], CUBE_F)] for k in range(3)]
    with pytest.raises(ShapeError, match="moving_obstacles has 2 frames for 3"):
        write_viewer(tmp_path / "v.html", robot, moving_obstacles=ball[:2])
    with pytest.raises(ParameterError, match="moving_obstacles frame 1 meshes"):
        write_viewer(tmp_path / "v.html", robot, moving_obstacles=[ball[0], [], ball[2]])
    with pytest.raises(ParameterError, match="reuse robot mesh names"):
        write_viewer(tmp_path / "v.html", robot, moving_obstacles=[[ViewMesh("link", CUBE_V, CUBE_F)]] * 3)
    with pytest.raises(ShapeError, match="frame_labels"):
        write_viewer(tmp_path / "v.html", robot, frame_labels=["a"])


def test_separation_over_time_draws_both_distances_and_shades_evading(tmp_path, monkeypatch):
    figures = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig) or Path(path))
    t = np.arange(6) * 0.5
    status = ["moving", "evading", "evading", "moving", "evading", "reached"]
    separation = np.array([np.inf, 0.3, 0.2, 0.25, 0.3, np.inf])
    protective = np.array([0.01, 0.1, 0.2, 0.1, 0.05, 0.01])
    plots.plot_separation_over_time(tmp_path / "s.png", t, separation, protective, status, title="x")
    (fig,) = figures
    ax = fig.axes[0]
    sep, prot = ax.get_lines()[:2]
    assert np.array_equal(sep.get_ydata(), np.where(np.isfinite(separation), separation, np.nan), equal_nan=True)
    assert np.array_equal(prot.get_ydata(), protective)
    spans = sorted((p.get_x(), p.get_x() + p.get_width()) for p in ax.patches)
    assert spans == [(0.5, 1.5), (2.0, 2.5)]
    with pytest.raises(ShapeError, match="same"):
        plots.plot_separation_over_time(tmp_path / "s.png", t, separation[:-1], protective, status)


def test_clearance_over_time_shades_each_run_of_a_status(tmp_path, monkeypatch):
    figures = []

    def keep(fig, path):
        figures.append(fig)
        return Path(path)

    monkeypatch.setattr(plots, "_save", keep)
    t = np.arange(10) * 0.5
    status = ["moving", "blocked", "blocked", "moving", "blocked", "moving", "reached", "reached",
              "reached", "reached"]
    plots.plot_clearance_over_time(tmp_path / "c.png", t, np.linspace(0.05, -0.01, 10), status, title="x")
    (fig,) = figures
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time t [s]" and ax.get_ylabel() == "certified clearance [m]"
    spans = {}
    for patch in ax.patches:  # axvspan rectangles, in data x
        x0, x1 = patch.get_x(), patch.get_x() + patch.get_width()
        spans.setdefault(patch.get_facecolor()[:3], []).append((x0, x1))
    from matplotlib.colors import to_rgb

    assert spans[to_rgb(plots.STATUS_COLORS["blocked"])] == [(0.5, 1.5), (2.0, 2.5)]
    assert spans[to_rgb(plots.STATUS_COLORS["reached"])] == [(3.0, 5.0)]  # the last tick lasts 0.5 s
    labels = [x.get_text() for x in ax.get_legend().get_texts()]
    assert labels == ["blocked", "reached", "certified clearance"]
    with pytest.raises(ShapeError, match="same"):
        plots.plot_clearance_over_time(tmp_path / "c.png", t, t, status[:-1])
    assert math.isclose(ax.get_xlim()[1], 4.5)
