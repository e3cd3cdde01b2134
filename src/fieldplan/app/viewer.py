"""Self-contained HTML 3-D viewer of a robot path (plotly, works offline).

The viewer takes arrays only: each animation frame is a list of
:class:`ViewMesh` (the robot's hulls at one path point, world frame [m]);
static obstacles are drawn in every frame, moving obstacles as one list of
meshes per frame (where they are at that frame). The written file embeds
plotly.js, so it needs no network and no server.

Embedded JavaScript hook (for tests and scripting): the element
``<div id="fieldplan-status">`` carries ``data-frame`` (current frame index),
``data-vertex`` (first vertex ``x,y,z`` of the first robot mesh as drawn) and
``data-ranges`` (the x, y and z axis ranges as drawn, ``lo,hi;lo,hi;lo,hi``);
``window.fieldplanGoto(k)`` jumps to frame ``k``; opening the file with the
URL hash ``#frame=k`` starts at frame ``k``.
"""

from __future__ import annotations

import html
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError, ShapeError, require

__all__ = ["HIGHLIGHT_COLOR", "ViewMesh", "write_viewer"]

HIGHLIGHT_COLOR = "#e0201b"
STATUS_ID = "fieldplan-status"
PLOT_ID = "fieldplan-plot"
_DECIMALS = 4  # coordinates rounded to 1e-4 m


@dataclass(frozen=True, eq=False)
class ViewMesh:
    """A triangle mesh to draw.

    ``vertices``: (n, 3) float [m], world frame. ``faces``: (m, 3) int indices
    into ``vertices``. ``color``: any CSS colour. ``opacity``: in [0, 1].
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    color: str = "#8a9bb0"
    opacity: float = 1.0

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise ShapeError(
                f"ViewMesh {self.name!r}: vertices must be (n, 3) with n > 0, got {v.shape}"
            )
        if not np.all(np.isfinite(v)):
            raise ShapeError(f"ViewMesh {self.name!r}: vertices contain NaN or inf")
        if f.size == 0:
            f = np.zeros((0, 3), dtype=np.int64)
        if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
            raise ShapeError(
                f"ViewMesh {self.name!r}: faces must be (m, 3) integers, got {f.shape} {f.dtype}"
            )
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ShapeError(
                f"ViewMesh {self.name!r}: face indices must lie in [0, {len(v) - 1}], "
                f"got [{f.min()}, {f.max()}]"
            )
        if not 0.0 <= float(self.opacity) <= 1.0:
            raise ParameterError(
                f"ViewMesh {self.name!r}: opacity must be in [0, 1], got {self.opacity}"
            )
        v = np.round(v, _DECIMALS)
        v.setflags(write=False)
        f = f.astype(np.int64)
        f.setflags(write=False)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "opacity", float(self.opacity))


def _xyz(mesh: ViewMesh) -> dict:
    v = mesh.vertices
    return {"x": v[:, 0].tolist(), "y": v[:, 1].tolist(), "z": v[:, 2].tolist()}


def _ijk(mesh: ViewMesh) -> dict:
    f = mesh.faces
    return {"i": f[:, 0].tolist(), "j": f[:, 1].tolist(), "k": f[:, 2].tolist()}


def _mesh_trace(go, mesh: ViewMesh, color: str):
    return go.Mesh3d(
        name=mesh.name,
        **_xyz(mesh),
        **_ijk(mesh),
        color=color,
        opacity=mesh.opacity,
        flatshading=True,
        showlegend=True,
        hoverinfo="name",
        lighting={"ambient": 0.55, "diffuse": 0.8, "specular": 0.1},
    )


def _check_frames(frames, what: str = "frames") -> list[list[ViewMesh]]:
    """``frames`` as lists, each holding ViewMesh records with frame 0's names in its order."""
    frames = [list(f) for f in frames]
    if not frames:
        raise ParameterError(f"write_viewer: {what} must hold at least one frame")
    where = "" if what == "frames" else f"{what} "  # robot frames are plainly "frame k"
    names0 = [m.name for m in frames[0]]
    if not names0:
        raise ParameterError(f"write_viewer: {where}frame 0 holds no meshes")
    for k, frame in enumerate(frames):
        for m in frame:
            if not isinstance(m, ViewMesh):
                raise ParameterError(
                    f"write_viewer: {where}frame {k} holds {type(m).__name__}, expected ViewMesh"
                )
        names = [m.name for m in frame]
        if names != names0:
            raise ParameterError(
                f"write_viewer: {where}frame {k} meshes {names} differ from frame 0 meshes "
                f"{names0}; every frame must list the same meshes in the same order"
            )
    return frames


def _check_moving(moving, n_frames: int, robot_names: list[str]) -> list[list[ViewMesh]]:
    """Validated ``moving_obstacles``: ``n_frames`` frames of meshes not named like a robot mesh."""
    if moving is None:
        return [[] for _ in range(n_frames)]
    moving = _check_frames(moving, "moving_obstacles")
    if len(moving) != n_frames:
        raise ShapeError(
            f"write_viewer: moving_obstacles has {len(moving)} frames for {n_frames} robot frames"
        )
    # highlight names robot meshes: a shared name would make it ambiguous
    shared = sorted({m.name for m in moving[0]} & set(robot_names))
    if shared:
        raise ParameterError(f"write_viewer: moving_obstacles reuse robot mesh names {shared}")
    return moving


def _check_highlight(highlight, n_frames: int, names: set[str]) -> list[set[str]]:
    if highlight is None:
        return [set() for _ in range(n_frames)]
    hl = [set(h) for h in highlight]
    if len(hl) != n_frames:
        raise ShapeError(f"write_viewer: highlight has {len(hl)} entries for {n_frames} frames")
    for k, h in enumerate(hl):
        unknown = h - names
        if unknown:
            raise ParameterError(
                f"write_viewer: highlight[{k}] names unknown meshes {sorted(unknown)}; "
                f"valid: {sorted(names)}"
            )
    return hl


def _bounds(frames: list[list[ViewMesh]], obstacles: list[ViewMesh]) -> tuple[np.ndarray, np.ndarray]:
    """(3,) lower and upper corners [m] of a box around every frame and obstacle, 5 % padded."""
    pts = np.concatenate([m.vertices for frame in frames for m in frame] + [m.vertices for m in obstacles])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.05 * max(float((hi - lo).max()), 1e-3)
    return np.round(lo - pad, _DECIMALS), np.round(hi + pad, _DECIMALS)


_HOOK_JS = """
(function () {
  var gd = document.getElementById('%(plot)s');
  var status = document.getElementById('%(status)s');
  var names = %(names)s;
  var robot0 = %(robot0)d;
  var current = 0;
  function report(k) {
    current = k;
    var tr = gd.data[robot0];
    status.setAttribute('data-frame', String(k));
    status.setAttribute('data-vertex', [tr.x[0], tr.y[0], tr.z[0]].join(','));
    var sc = gd._fullLayout.scene;
    status.setAttribute('data-ranges', [sc.xaxis.range, sc.yaxis.range, sc.zaxis.range].join(';'));
    status.setAttribute('data-ready', '1');
  }
  gd.on('plotly_animatingframe', function (ev) {
    var k = names.indexOf(ev.name);
    if (k >= 0) { current = k; }
  });
  gd.on('plotly_animated', function () { report(current); });
  window.fieldplanCurrentFrame = function () { return current; };
  window.fieldplanGoto = function (k) {
    k = Math.max(0, Math.min(names.length - 1, k | 0));
    return Plotly.animate(gd, [names[k]], {
      mode: 'immediate', frame: {duration: 0, redraw: true}, transition: {duration: 0}
    }).then(function () { report(k); });
  };
  var m = /(?:^#|&)frame=(\\d+)/.exec(window.location.hash);
  if (m) { window.fieldplanGoto(parseInt(m[1], 10)); } else { report(0); }
})();
"""


def _frame_update(mesh: ViewMesh, ref: ViewMesh, color: str, first: bool) -> dict:
    """One trace's data in a frame: vertices and colour, faces when they differ from ``ref``'s."""
    upd = {"type": "mesh3d", **_xyz(mesh), "color": color}
    if first or not np.array_equal(mesh.faces, ref.faces):  # frame 0 restores faces after other topologies
        upd.update(_ijk(mesh))
    return upd


def _slider_labels(frame_labels, n_frames: int) -> list[str]:
    if frame_labels is None:
        return [str(k) for k in range(n_frames)]
    labels = [str(label) for label in frame_labels]
    if len(labels) != n_frames:
        raise ShapeError(f"write_viewer: frame_labels has {len(labels)} entries for {n_frames} frames")
    return labels


def write_viewer(
    path,
    frames: Sequence[Sequence[ViewMesh]],
    *,
    title: str = "fieldplan",
    obstacles: Iterable[ViewMesh] = (),
    moving_obstacles: Sequence[Sequence[ViewMesh]] | None = None,
    highlight: Sequence[Iterable[str]] | None = None,
    notes: Sequence[str] = (),
    frame_labels: Sequence[str] | None = None,
) -> Path:
    """Write one self-contained, offline HTML file animating the robot; return its path.

    ``frames``: K frames, each the same list of robot meshes (same names, same
    order) at one path point. ``obstacles``: meshes drawn in every frame.
    ``moving_obstacles``: optional K frames of obstacle meshes (the same names
    in every frame, none named like a robot mesh), each drawn where it is at
    that frame. ``highlight``: optional K sets of robot mesh names drawn in red
    at that frame (colliding or near); ``notes``: lines printed under the title
    (say what red means); ``frame_labels``: K slider labels (e.g. times; default
    the frame index). The axes span every frame and obstacle and stay fixed
    while the animation plays. A slider and play/pause buttons move the robot.
    """
    go = require("plotly.graph_objects", "plot")
    pio = require("plotly.io", "plot")

    frames = _check_frames(frames)
    obstacles = list(obstacles)
    for m in obstacles:
        if not isinstance(m, ViewMesh):
            raise ParameterError(f"write_viewer: obstacle {m!r} is not a ViewMesh")
    K = len(frames)
    robot_names = [m.name for m in frames[0]]
    moving = _check_moving(moving_obstacles, K, robot_names)
    hl = _check_highlight(highlight, K, set(robot_names))
    labels = _slider_labels(frame_labels, K)

    def color(k: int, mesh: ViewMesh) -> str:
        return HIGHLIGHT_COLOR if mesh.name in hl[k] else mesh.color

    # trace order: static obstacles, moving obstacles, robot; frames update the last two
    n_fixed = len(obstacles) + len(moving[0])
    traces = [_mesh_trace(go, m, m.color) for m in obstacles + moving[0]]
    traces += [_mesh_trace(go, m, color(0, m)) for m in frames[0]]
    animated = list(range(len(obstacles), n_fixed + len(robot_names)))
    frame_names = [f"frame{k}" for k in range(K)]

    plot_frames = []
    for k, (frame, movers) in enumerate(zip(frames, moving)):
        data = [_frame_update(m, ref, m.color, k == 0) for m, ref in zip(movers, moving[0])]
        data += [_frame_update(m, ref, color(k, m), k == 0) for m, ref in zip(frame, frames[0])]
        plot_frames.append(go.Frame(name=frame_names[k], data=data, traces=animated))

    anim = {
        "mode": "immediate",
        "frame": {"duration": 0, "redraw": True},
        "transition": {"duration": 0},
    }
    slider = {
        "active": 0,
        "currentvalue": {"prefix": "frame " if frame_labels is None else ""},
        "x": 0.12,
        "len": 0.88,
        "pad": {"t": 50, "b": 10},
        "steps": [
            {"label": labels[k], "method": "animate", "args": [[frame_names[k]], anim]}
            for k in range(K)
        ],
    }
    play = {
        "label": "Play",
        "method": "animate",
        "args": [
            None,
            {
                "frame": {"duration": 80, "redraw": True},
                "fromcurrent": True,
                "transition": {"duration": 0},
            },
        ],
    }
    pause = {"label": "Pause", "method": "animate", "args": [[None], anim]}
    fig = go.Figure(data=traces, frames=plot_frames)
    lo, hi = _bounds(frames + moving, obstacles)
    span = np.maximum(hi - lo, 1e-3)
    ratio = span / span.max()
    fig.update_layout(
        title={"text": html.escape(title) + "".join(
            f"<br><span style='font-size:12px'>{html.escape(n)}</span>" for n in notes)},
        scene={
            "aspectmode": "manual",
            "aspectratio": {"x": ratio[0], "y": ratio[1], "z": ratio[2]},
            "xaxis": {"title": "x [m]", "range": [lo[0], hi[0]], "autorange": False},
            "yaxis": {"title": "y [m]", "range": [lo[1], hi[1]], "autorange": False},
            "zaxis": {"title": "z [m]", "range": [lo[2], hi[2]], "autorange": False},
        },
        margin={"l": 0, "r": 0, "t": 40 + 18 * len(notes), "b": 0},
        sliders=[slider],
        updatemenus=[
            {
                "type": "buttons",
                "direction": "left",
                "x": 0.12,
                "y": 0.0,
                "xanchor": "right",
                "yanchor": "top",
                "pad": {"t": 60, "r": 10},
                "showactive": False,
                "buttons": [play, pause],
            }
        ],
    )
    hook = _HOOK_JS % {
        "plot": PLOT_ID,
        "status": STATUS_ID,
        "names": json.dumps(frame_names),
        "robot0": n_fixed,
    }
    text = pio.to_html(
        fig,
        include_plotlyjs=True,
        full_html=True,
        auto_play=False,
        div_id=PLOT_ID,
        post_script=hook,
        config={"displaylogo": False, "responsive": True},
    )
    text = text.replace("<head>", f"<head>\n    <title>{html.escape(title)}</title>", 1)
    status = (
        f'<body>\n    <div id="{STATUS_ID}" data-frame="0" data-vertex="" data-ready="0" '
        f'data-frames="{K}" hidden></div>'
    )
    if "<body>" not in text:  # pragma: no cover - plotly always writes a full document here
        raise ParameterError("plotly did not produce a full HTML document")
    text = text.replace("<body>", status, 1)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    return out
