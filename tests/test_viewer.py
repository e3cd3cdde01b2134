"""HTML viewer: self-contained file checks, plus headless-Chromium rendering when available."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from conftest import CUBE_F, CUBE_V, need

from fieldplan.app.viewer import HIGHLIGHT_COLOR, ViewMesh, write_viewer
from fieldplan.errors import ParameterError, ShapeError

need("plotly")

K = 6


def _frames(k_frames=K):
    return [
        [
            ViewMesh("link1", CUBE_V + [0.1 * k, 0.0, 0.1], CUBE_F, "#3070c0"),
            ViewMesh(
                "link2", CUBE_V * [0.5, 0.5, 2.0] + [0.0, 0.1 * k, 0.4], CUBE_F, "#e0a030", 0.8
            ),
        ]
        for k in range(k_frames)
    ]


def _obstacles():
    return [ViewMesh("table", CUBE_V * [5, 5, 0.1] - [0.2, 0.2, 0.03], CUBE_F, "#999999", 0.5)]


@pytest.fixture()
def viewer(tmp_path):
    hl = [set()] * 3 + [{"link2"}] * 3
    return write_viewer(
        tmp_path / "sub" / "viewer.html",
        _frames(),
        obstacles=_obstacles(),
        highlight=hl,
        title="demo <arm>",
    )


def test_viewer_file_is_self_contained(viewer):
    text = viewer.read_text(encoding="utf-8")
    assert viewer.is_file()
    assert not re.search(
        r"<script[^>]*\bsrc\s*=", text, re.IGNORECASE
    )  # nothing loaded from outside
    assert not re.search(r"<link[^>]*\bhref\s*=\s*['\"]https?:", text, re.IGNORECASE)
    assert "plotly.js v" in text and "Plotly.newPlot" in text
    assert len(re.findall(r'"name":\s*"frame\d+"', text)) >= K  # frames (+ slider labels)
    assert all(f'"frame{k}"' in text for k in range(K)) and f'"frame{K}"' not in text
    assert 'id="fieldplan-status"' in text
    assert "<title>demo &lt;arm&gt;</title>" in text
    assert HIGHLIGHT_COLOR in text
    assert viewer.stat().st_size < 6_000_000


def test_viewer_rounds_coordinates(tmp_path):
    v = CUBE_V + 1e-7 * np.pi
    out = write_viewer(tmp_path / "v.html", [[ViewMesh("a", v, CUBE_F)]])
    text = out.read_text()
    assert "0.2000003" not in text and "3.14159e-07" not in text
    assert np.array_equal(ViewMesh("a", v, CUBE_F).vertices, np.round(v, 4))


def test_viewmesh_raises_on_bad_shapes():
    with pytest.raises(ShapeError, match="vertices"):
        ViewMesh("a", np.zeros((4, 2)), CUBE_F[:1])
    with pytest.raises(ShapeError, match="face indices"):
        ViewMesh("a", CUBE_V, CUBE_F + 8)
    with pytest.raises(ShapeError, match="NaN"):
        ViewMesh("a", np.full((3, 3), np.nan), [[0, 1, 2]])
    with pytest.raises(ParameterError, match="opacity"):
        ViewMesh("a", CUBE_V, CUBE_F, opacity=1.5)


def test_write_viewer_raises_on_inconsistent_input(tmp_path):
    frames = _frames(2)
    with pytest.raises(ParameterError, match="at least one frame"):
        write_viewer(tmp_path / "v.html", [])
    with pytest.raises(ParameterError, match="differ from frame 0"):
        write_viewer(tmp_path / "v.html", [frames[0], frames[1][:1]])
    with pytest.raises(ShapeError, match="highlight"):
        write_viewer(tmp_path / "v.html", frames, highlight=[set()])
    with pytest.raises(ParameterError, match="unknown meshes"):
        write_viewer(tmp_path / "v.html", frames, highlight=[set(), {"nope"}])


# ------------------------------------------------------------- headless Chromium


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        exe = shutil.which(name)
        if exe:
            return exe
    return "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None


CHROMIUM = _chromium()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium not installed (apt-get install chromium)"
)


def _run_chromium(tmp_path, url, *extra):
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'chrome-profile'}",
        "--virtual-time-budget=10000",
        *extra,
        url,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)


@needs_chromium
def test_viewer_renders_non_blank_png(viewer, tmp_path):
    mpimg = need("matplotlib.image")
    png = tmp_path / "shot.png"
    _run_chromium(tmp_path, viewer.as_uri(), f"--screenshot={png}", "--window-size=1000,800")
    img = mpimg.imread(png)
    assert img.shape[:2] == (800, 1000)
    rgb = img[..., :3]
    assert rgb.std() > 0.05
    # the robot's blue cube is drawn (WebGL worked), not only axes and text
    blue = (rgb[..., 2] > 0.5) & (rgb[..., 0] < 0.35)
    assert blue.sum() > 500


def _status(dom: str) -> dict[str, str]:
    m = re.search(r'<div id="fieldplan-status"([^>]*)>', dom)
    assert m, "status element missing from DOM"
    return dict(re.findall(r'data-([a-z]+)="([^"]*)"', m.group(1)))


@needs_chromium
def test_viewer_hash_moves_robot_to_frame(viewer, tmp_path):
    at0 = _status(_run_chromium(tmp_path, viewer.as_uri(), "--dump-dom").stdout)
    at3 = _status(_run_chromium(tmp_path, viewer.as_uri() + "#frame=3", "--dump-dom").stdout)
    assert at0["ready"] == "1" and at3["ready"] == "1"
    assert at0["frame"] == "0" and at3["frame"] == "3"
    v0 = np.array(at0["vertex"].split(","), float)
    v3 = np.array(at3["vertex"].split(","), float)
    np.testing.assert_allclose(v0, [0.0, 0.0, 0.1])
    np.testing.assert_allclose(v3, [0.3, 0.0, 0.1])  # link1 moved 0.1 m per frame in x
    assert at0["ranges"] == at3["ranges"]  # the axes stay put while the robot moves
    lo, hi = np.array([r.split(",") for r in at3["ranges"].split(";")], float).T
    every = np.concatenate([m.vertices for f in _frames() for m in f] + [m.vertices for m in _obstacles()])
    assert np.all(every >= lo) and np.all(every <= hi)


def _layout_scene(text: str) -> dict:
    """The viewer's own layout.scene (the one with an aspect mode), parsed from the embedded JSON."""
    import json

    key = text.index('"aspectmode":')
    depth, start = 0, key
    while depth >= 0:  # back to the brace that opens the scene
        start -= 1
        depth += {"}": 1, "{": -1}.get(text[start], 0)
    depth, end = 0, start
    for end, ch in enumerate(text[start:], start):
        depth += {"{": 1, "}": -1}.get(ch, 0)
        if depth == 0:
            break
    return json.loads(text[start : end + 1])


def test_viewer_axes_span_every_frame_and_do_not_rescale(viewer):
    scene = _layout_scene(viewer.read_text(encoding="utf-8"))
    assert scene["aspectmode"] == "manual"
    every = np.concatenate([m.vertices for f in _frames() for m in f] + [m.vertices for m in _obstacles()])
    for k, axis in enumerate(("xaxis", "yaxis", "zaxis")):
        lo, hi = scene[axis]["range"]
        assert scene[axis]["autorange"] is False
        assert lo <= every[:, k].min() and every[:, k].max() <= hi


def test_viewer_prints_its_notes_under_the_title(tmp_path):
    out = write_viewer(tmp_path / "v.html", _frames(2), notes=["red: closer than 20 mm <to> x"])
    assert "red: closer than 20 mm &lt;to&gt; x" in out.read_text()
