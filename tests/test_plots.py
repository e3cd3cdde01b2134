"""PNG figures: each is written, has the expected size and is not blank."""

from __future__ import annotations

import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from conftest import CUBE_F, CUBE_V

from fieldplan.app import plots
from fieldplan.app.viewer import ViewMesh
from fieldplan.errors import ShapeError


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
