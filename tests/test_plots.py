"""PNG figures: each is written, has the expected size and is not blank."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import CUBE_F, CUBE_V, need

from fieldplan.app import plots
from fieldplan.app.viewer import ViewMesh
from fieldplan.errors import ShapeError

need("matplotlib")


def _check_png(path, min_std=0.03):
    import matplotlib.image as mpimg

    assert path.is_file()
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] >= 300 and img.shape[1] >= 500
    assert img[..., :3].std() > min_std
    return img


def test_plots_import_matplotlib_only_when_a_figure_is_drawn(tmp_path):
    import subprocess

    code = (
        "import sys, fieldplan.app.plots as plots\n"
        "before = 'matplotlib' in sys.modules\n"
        f"plots.plot_clearance({str(tmp_path / 'c.png')!r}, [0.0, 1.0], [0.1, 0.2])\n"
        "print(before, 'matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False True"
    assert (tmp_path / "c.png").is_file()


def test_plot_landscape(tmp_path):
    X = np.linspace(-2, 2, 80)
    Y = np.linspace(-1.5, 1.5, 60)
    XX, YY = np.meshgrid(X, Y)
    V = (XX - 1.5) ** 2 + (YY - 1) ** 2 + 3 * np.exp(-4 * (XX**2 + YY**2))
    mask = XX**2 + YY**2 < 0.3
    t = np.linspace(0, 1, 50)
    path = np.c_[-1.5 + 3 * t, -1 + 2 * t + 0.8 * np.sin(np.pi * t)]

    def red_pixels(m, name):
        out = plots.plot_landscape(
            tmp_path / "a" / name,
            X,
            Y,
            V,
            m,
            path,
            [[0.0, 0.9]],
            ("q1 [rad]", "q2 [rad]"),
            "landscape",
        )
        img = _check_png(out)
        return int((img[..., 0] - np.maximum(img[..., 1], img[..., 2]) > 0.3).sum())

    # the shaded collision region adds thousands of red pixels to the same figure
    assert red_pixels(mask, "land.png") > red_pixels(np.zeros_like(mask), "free.png") + 2000


def test_plot_landscape_raises_on_shape_mismatch(tmp_path):
    X, Y = np.linspace(0, 1, 5), np.linspace(0, 1, 4)
    with pytest.raises(ShapeError, match="len\\(Y\\), len\\(X\\)"):
        plots.plot_landscape(
            tmp_path / "x.png", X, Y, np.zeros((5, 4)), np.zeros((5, 4), bool), np.zeros((2, 2))
        )
    with pytest.raises(ShapeError, match="path_xy"):
        plots.plot_landscape(
            tmp_path / "x.png", X, Y, np.zeros((4, 5)), np.zeros((4, 5), bool), np.zeros((2, 3))
        )


def test_plot_joint_paths(tmp_path):
    t = np.linspace(0, 1, 40)[:, None]
    q = np.sin(np.pi * t * np.arange(1, 8)) * 1.5
    lo, hi = -np.full(7, 2.9), np.full(7, 2.9)
    hi[3] = np.inf
    out = plots.plot_joint_paths(
        tmp_path / "joints.png", q, [f"joint{i}" for i in range(1, 8)], lo, hi
    )
    _check_png(out)
    with pytest.raises(ShapeError, match="joint_names"):
        plots.plot_joint_paths(tmp_path / "j.png", q, ["a"], lo, hi)


def test_plot_clearance(tmp_path):
    s = np.linspace(0, 3, 100)
    c = 0.05 + 0.04 * np.cos(3 * s)
    out = plots.plot_clearance(tmp_path / "clear.png", s, c, padding=0.02)
    _check_png(out)
    with pytest.raises(ShapeError, match="same shape"):
        plots.plot_clearance(tmp_path / "c.png", s, c[:-1], 0.02)


def test_plot_snapshot(tmp_path):
    frames = [
        [
            ViewMesh("l1", CUBE_V + [0.2 * k, 0, 0.1], CUBE_F, "#1f77b4"),
            ViewMesh("l2", CUBE_V * 0.5 + [0.2 * k, 0, 0.35], CUBE_F, "#ff7f0e"),
        ]
        for k in range(3)
    ]
    table = ViewMesh("table", CUBE_V * [5, 2, 0.1] - [0.1, 0.1, 0.02], CUBE_F, "#7f7f7f")
    out = plots.plot_snapshot(tmp_path / "snap.png", frames, [table])
    img = _check_png(out)
    blue = (img[..., 2] > 0.5) & (img[..., 0] < 0.4)
    assert blue.sum() > 200
    with pytest.raises(ShapeError, match="at least one"):
        plots.plot_snapshot(tmp_path / "s.png", [], [])


def test_importing_fieldplan_does_not_import_matplotlib():
    import subprocess

    code = (
        "import sys, fieldplan, fieldplan.app.plots, fieldplan.app.viewer, fieldplan.data; "
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ------------------------------------------------------------- what the figures say


@pytest.fixture
def drawn(monkeypatch):
    """The matplotlib figures the plot functions save, kept open for inspection."""
    figures = []

    def keep(fig, path):
        figures.append(fig)
        fig.canvas.draw()
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=50)
        return out

    monkeypatch.setattr(plots, "_save", keep)
    yield figures
    import matplotlib.pyplot as plt

    for fig in figures:
        plt.close(fig)


def _legend_labels(ax):
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend else []


def test_landscape_names_its_colour_scale_notes_the_slice_and_marks_only_minima_met(tmp_path, drawn):
    X, Y = np.linspace(0, 1, 20), np.linspace(0, 1, 15)
    V = np.add.outer(Y, X)
    mask = np.zeros_like(V, bool)
    mask[5:8, 5:8] = True
    path = [[0.1, 0.1], [0.9, 0.9]]
    plots.plot_landscape(tmp_path / "a.png", X, Y, V, mask, path, [[0.5, 0.2], [0.3, 0.4]],
                         note="shading: the 2-D slice only")
    plots.plot_landscape(tmp_path / "b.png", X, Y, V, mask, path, ())
    with_minima, without = drawn
    main, colour_bar = with_minima.axes
    assert colour_bar.get_ylabel() == "log10(1 + U)"
    assert "local minima met (2, projected)" in _legend_labels(main)
    assert [t.get_text() for t in with_minima.texts] == ["shading: the 2-D slice only"]
    assert not any("minima" in label for label in _legend_labels(without.axes[0]))
    assert without.texts == []


def test_joint_plot_has_units_and_marks_waypoints(tmp_path, drawn):
    s = np.linspace(0, 2, 21)
    q = np.c_[np.sin(s), 0.01 * s]
    plots.plot_joint_paths(tmp_path / "j.png", q, ["shoulder", "slide"], [-2, 0], [2, 0.05],
                           s=s, waypoint_s=[0.0, 1.2, 2.0], units=["rad", "m"])
    (fig,) = drawn
    first, second = fig.axes[:2]
    assert first.get_ylabel() == "shoulder [rad]" and second.get_ylabel() == "slide [m]"
    assert second.get_xlabel() == "arc length s [rad] (joint space)"
    dots = [ln for ln in first.get_lines() if ln.get_marker() == "o"]
    assert len(dots) == 1 and np.allclose(dots[0].get_xdata(), [0.0, 1.2, 2.0])
    assert np.allclose(dots[0].get_ydata(), np.interp([0.0, 1.2, 2.0], s, q[:, 0]))


def test_clearance_plot_has_units_and_marks_waypoints(tmp_path, drawn):
    s = np.linspace(0, 3, 31)
    plots.plot_clearance(tmp_path / "c.png", s, 0.05 + 0.01 * np.cos(s), 0.01, waypoint_s=[0, 1.5, 3])
    (fig,) = drawn
    ax = fig.axes[0]
    assert ax.get_xlabel() == "arc length s [rad] (joint space)" and ax.get_ylabel() == "minimum distance [m]"
    assert sum(ln.get_marker() == "o" for ln in ax.get_lines()) == 1
    assert "waypoint" in _legend_labels(ax)


def test_snapshot_colours_start_and_goal_and_numbers_the_poses_in_order(tmp_path, drawn):
    from matplotlib.colors import to_rgba

    frames = [[ViewMesh("l1", CUBE_V + [0.3 * k, 0, 0], CUBE_F)] for k in range(4)]
    plots.plot_snapshot(tmp_path / "s.png", frames, [ViewMesh("bin", CUBE_V * 2, CUBE_F, "#c8a165")])
    (fig,) = drawn
    ax = fig.axes[0]
    assert _legend_labels(ax) == ["1: start", "2-3: poses in path order", "4: goal"]
    handles = ax.get_legend().legend_handles
    assert to_rgba(handles[0].get_color()) == to_rgba(plots.START_COLOR)
    assert to_rgba(handles[-1].get_color()) == to_rgba(plots.GOAL_COLOR)
    numbers = [t.get_text() for t in ax.texts]
    assert numbers == ["1", "2", "3", "4"]
    xs = [t._x for t in ax.texts]  # the numbers follow the poses along +x
    assert xs == sorted(xs)


def test_feature_edges_of_a_triangulated_cube_are_its_twelve_edges():
    from scipy.spatial import ConvexHull

    hull = ConvexHull(CUBE_V)  # qhull splits each square face in two, winding them freely
    edges = plots.feature_edges(CUBE_V, hull.simplices)
    assert edges.shape == (12, 2, 3)
    lengths = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)
    assert np.allclose(lengths, 0.2)  # no face diagonal (0.28 m)
