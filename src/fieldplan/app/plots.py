"""Matplotlib figures of planning results (PNG files, Agg backend).

This is the only module that imports matplotlib, and it does so lazily
inside each function. Inputs are plain arrays; every function writes the
figure to ``path`` and returns it as a :class:`~pathlib.Path`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ShapeError, require

__all__ = [
    "GOAL_COLOR",
    "START_COLOR",
    "STATUS_COLORS",
    "feature_edges",
    "plot_clearance",
    "plot_clearance_over_time",
    "plot_joint_paths",
    "plot_landscape",
    "plot_separation_over_time",
    "plot_snapshot",
    "plot_trajectory",
]

_DPI = 110


def _plt():
    mpl = require("matplotlib", "plot")
    mpl.use("Agg", force=True)
    return require("matplotlib.pyplot", "plot")


def _save(fig, path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=_DPI)
    _plt().close(fig)
    return out


def _array(a, name: str, ndim: int, last: int | None = None) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != ndim or (last is not None and arr.shape[-1] != last):
        want = f"{ndim}-D" + (f" with last axis {last}" if last is not None else "")
        raise ShapeError(f"{name} must be {want}, got shape {arr.shape}")
    return arr


def plot_landscape(
    path,
    X,
    Y,
    values,
    collision_mask,
    path_xy,
    minima_xy=(),
    axis_labels: tuple[str, str] = ("q1 [rad]", "q2 [rad]"),
    title: str = "potential landscape",
    *,
    value_label: str = "log10(1 + U)",
    note: str | None = None,
) -> Path:
    """Contour plot of a field over a 2-D slice with the path drawn on it.

    ``X``: (a,) and ``Y``: (b,) grid coordinates; ``values``: (b, a) field
    values, named ``value_label`` on the colour bar; ``collision_mask``: (b, a)
    bool, shaded where in collision; ``path_xy``: (K, 2) path in the slice
    (start and goal marked); ``minima_xy``: (M, 2) the local minima the planner
    met (no marker and no legend entry when M = 0); ``note``: text printed
    under the axes (e.g. that the shading shows the slice only).
    """
    plt = _plt()
    X = _array(X, "X", 1)
    Y = _array(Y, "Y", 1)
    V = _array(values, "values", 2)
    mask = np.asarray(collision_mask, dtype=bool)
    if V.shape != (len(Y), len(X)) or mask.shape != V.shape:
        raise ShapeError(
            f"values {V.shape} and collision_mask {mask.shape} must both be (len(Y), len(X)) = "
            f"{(len(Y), len(X))}"
        )
    P = _array(path_xy, "path_xy", 2, 2)
    if len(P) == 0:
        raise ShapeError("path_xy must hold at least one point, got shape (0, 2)")
    E = np.asarray(minima_xy, dtype=float).reshape(-1, 2)

    fig, ax = plt.subplots(figsize=(7.0, 6.0))
    finite = np.isfinite(V)
    Vp = np.where(finite, V, np.nan)
    if finite.any():
        lo, hi = np.nanpercentile(Vp, [1, 99])
        levels = np.linspace(lo, hi if hi > lo else lo + 1.0, 25)
        cs = ax.contourf(X, Y, np.clip(Vp, levels[0], levels[-1]), levels=levels, cmap="viridis")
        ax.contour(X, Y, Vp, levels=levels[::3], colors="k", linewidths=0.4, alpha=0.5)
        fig.colorbar(cs, ax=ax, label=value_label)
    if mask.any():
        ax.contourf(X, Y, mask.astype(float), levels=[0.5, 1.5], colors=["#e0301e"], alpha=0.75)
        ax.contour(X, Y, mask.astype(float), levels=[0.5], colors=["#8b0000"], linewidths=1.0)
    ax.plot(P[:, 0], P[:, 1], "-", color="white", lw=2.4)
    ax.plot(P[:, 0], P[:, 1], "-", color="#ff7f0e", lw=1.4, label="path (projected)")
    ax.plot(*P[0], "o", color="#2ca02c", ms=9, mec="k", label="start")
    ax.plot(*P[-1], "*", color="#ffd700", ms=15, mec="k", label="goal")
    if len(E):
        ax.plot(E[:, 0], E[:, 1], "X", color="#e377c2", ms=9, mec="k",
                label=f"local minima met ({len(E)}, projected)")
    if mask.any():
        ax.plot([], [], "s", color="#e0301e", alpha=0.75, label="collision (in this slice)")
    ax.set_xlim(X.min(), X.max())
    ax.set_ylim(Y.min(), Y.max())
    ax.set_xlabel(axis_labels[0])
    ax.set_ylabel(axis_labels[1])
    ax.set_title(title, fontsize=10)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    if note:
        fig.text(0.01, 0.01, note, fontsize=7.5, ha="left", va="bottom", wrap=True)
    fig.tight_layout(rect=(0, 0.05 if note else 0, 1, 1))
    return _save(fig, path)


def _waypoint_lines(ax, waypoint_s) -> None:
    for k, s in enumerate(waypoint_s):
        ax.axvline(s, color="#7f7f7f", ls=":", lw=0.8, label="waypoint" if k == 0 else None)


def plot_joint_paths(
    path_png,
    path,
    joint_names: Sequence[str],
    lower,
    upper,
    *,
    s=None,
    waypoint_s=(),
    units: Sequence[str] | None = None,
) -> Path:
    """Joint positions along a path with their limits and the path's waypoints.

    ``path``: (K, n_dof) [rad or m]; ``joint_names``: n_dof names;
    ``lower``/``upper``: (n_dof,) limits (``±inf`` draws no line); ``s``: (K,)
    joint-space arc length [rad] of each row (default: the row index);
    ``waypoint_s``: arc lengths of the waypoints, marked on every curve;
    ``units``: per joint, "rad" (default) or "m".
    """
    plt = _plt()
    Q = _array(path, "path", 2)
    n = Q.shape[1]
    lo = _array(lower, "lower", 1)
    hi = _array(upper, "upper", 1)
    if len(joint_names) != n or lo.shape != (n,) or hi.shape != (n,):
        raise ShapeError(
            f"path has {n} joints but joint_names has {len(joint_names)}, "
            f"lower {lo.shape}, upper {hi.shape}"
        )
    S = np.arange(len(Q), dtype=float) if s is None else _array(s, "s", 1)
    if S.shape != (len(Q),):
        raise ShapeError(f"s must have shape ({len(Q)},), got {S.shape}")
    W = np.asarray(waypoint_s, dtype=float).reshape(-1)
    unit = list(units) if units is not None else ["rad"] * n
    if len(unit) != n:
        raise ShapeError(f"units has {len(unit)} entries for {n} joints")
    ncol = 2 if n > 3 else 1
    nrow = int(np.ceil(n / ncol))
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(8.0, 1.7 * nrow + 0.9), sharex=True, squeeze=False
    )
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.set_visible(False)
            continue
        ax.plot(S, Q[:, j], color="#1f77b4", lw=1.5)
        if len(W):
            ax.plot(W, np.interp(W, S, Q[:, j]), "o", color="#1f77b4", ms=4, mec="k", mew=0.5)
        _waypoint_lines(ax, W)
        for lim in (lo[j], hi[j]):
            if np.isfinite(lim):
                ax.axhline(lim, color="#d62728", ls="--", lw=1.0)
        if np.isfinite(lo[j]) and np.isfinite(hi[j]):
            pad = 0.05 * (hi[j] - lo[j])
            ax.set_ylim(lo[j] - pad, hi[j] + pad)
        ax.set_ylabel(f"{joint_names[j]} [{unit[j]}]", fontsize=8)
        ax.grid(alpha=0.3)
    xlabel = "path point" if s is None else "arc length s [rad] (joint space)"
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    if n % ncol:  # the empty last cell: the x label goes on the axes above it
        axes[-2][-1].set_xlabel(xlabel)
        axes[-2][-1].xaxis.set_tick_params(labelbottom=True)
    fig.suptitle("joint positions (dashed: limits; dots: waypoints)")
    fig.tight_layout()
    return _save(fig, path_png)


def plot_trajectory(
    path_png,
    times,
    positions,
    velocities,
    accelerations,
    joint_names: Sequence[str],
    *,
    lower,
    upper,
    max_velocity,
    max_acceleration,
    stop_times=(),
) -> Path:
    """Joint positions, velocities and accelerations against time, each as a fraction of its limit.

    ``times`` (T,) [s]; ``positions``, ``velocities``, ``accelerations`` (T, n_dof); ``lower``,
    ``upper``, ``max_velocity``, ``max_acceleration`` (n_dof,). Three panels, one curve per joint:
    the position within ``[lower, upper]`` (0 to 1; a joint without finite limits is left out),
    ``velocity / max_velocity`` and ``acceleration / max_acceleration`` (-1 to 1); the limits are
    the dashed lines; ``stop_times``: when the trajectory rests at a waypoint (dotted).
    """
    plt = _plt()
    t = _array(times, "times", 1)
    series = [_array(x, name, 2) for x, name in ((positions, "positions"), (velocities, "velocities"),
                                                   (accelerations, "accelerations"))]
    n = series[0].shape[1]
    lo, hi = _array(lower, "lower", 1), _array(upper, "upper", 1)
    v, a = _array(max_velocity, "max_velocity", 1), _array(max_acceleration, "max_acceleration", 1)
    if any(x.shape != (len(t), n) for x in series) or len(joint_names) != n or any(
            y.shape != (n,) for y in (lo, hi, v, a)):
        raise ShapeError(f"times {t.shape}, states {[x.shape for x in series]}, {len(joint_names)} names "
                         f"and limits of {n} joints do not match")
    span = np.where(np.isfinite(hi - lo) & (hi > lo), hi - lo, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        shown = [(series[0] - lo) / span, series[1] / v, series[2] / a]
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 7.0), sharex=True)
    labels = ("position in its range", "velocity / limit", "acceleration / limit")
    for ax, y, label, bounds in zip(axes, shown, labels, ((0.0, 1.0), (-1.0, 1.0), (-1.0, 1.0))):
        for j in range(n):
            if np.isfinite(y[:, j]).all():
                ax.plot(t, y[:, j], lw=1.2, label=joint_names[j])
        for b in bounds:
            ax.axhline(b, color="#d62728", ls="--", lw=1.0)
        for ts in np.asarray(stop_times, dtype=float).reshape(-1):
            ax.axvline(ts, color="0.6", ls=":", lw=0.8)
        ax.set_ylabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=min(n, 5), loc="upper center", bbox_to_anchor=(0.5, 1.32), frameon=False)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("trajectory (dashed: limits; dotted: stops at waypoints)", y=0.99)
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.08, top=0.86, hspace=0.12)
    return _save(fig, path_png)


def plot_clearance(path_png, s, clearance, padding: float = 0.0, *, waypoint_s=()) -> Path:
    """Minimum distance along the path with the padding line and the waypoints.

    ``s``: (K,) joint-space arc length [rad]; ``clearance``: (K,) minimum
    signed distance [m] (negative = penetration); ``padding``: [m];
    ``waypoint_s``: arc lengths [rad] of the path's waypoints, marked.
    """
    plt = _plt()
    S = _array(s, "s", 1)
    C = _array(clearance, "clearance", 1)
    if S.shape != C.shape:
        raise ShapeError(f"s {S.shape} and clearance {C.shape} must have the same shape")
    W = np.asarray(waypoint_s, dtype=float).reshape(-1)
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    ax.plot(S, C, color="#1f77b4", lw=1.6, label="minimum distance")
    if len(W):
        ax.plot(W, np.interp(W, S, C), "o", color="#1f77b4", ms=5, mec="k", mew=0.5)
    _waypoint_lines(ax, W)
    ax.fill_between(
        S,
        C,
        padding,
        where=C < padding,
        color="#d62728",
        alpha=0.35,
        label="below padding",
        interpolate=True,
    )
    ax.axhline(padding, color="#ff7f0e", ls="--", lw=1.2, label=f"padding {padding:.3f} m")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("arc length s [rad] (joint space)")
    ax.set_ylabel("minimum distance [m]")
    ax.set_title("clearance along the path (all checked pairs)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path_png)


#: Shading of the control ticks with these statuses in :func:`plot_clearance_over_time`
#: (``"moving"``, the ordinary tick, is left unshaded).
STATUS_COLORS = {
    "blocked": "#d62728",
    "reached": "#2ca02c",
    "local_minimum": "#ff7f0e",
    "escaping": "#9467bd",
    "evading": "#17becf",
}


def _status_spans(t: np.ndarray, status: Sequence[str], name: str) -> list[tuple[float, float]]:
    """(start, end) times [s] of each run of consecutive ticks with ``status`` ``name``.

    Tick ``k`` covers ``[t[k], t[k + 1])``; the last one lasts as long as the one before it.
    """
    period = t[-1] - t[-2] if len(t) > 1 else 0.0
    ends = np.append(t[1:], t[-1] + period)
    mask = np.array([s == name for s in status], dtype=np.int8)
    edges = np.diff(np.concatenate([[0], mask, [0]]))
    return [(float(t[a]), float(ends[b - 1])) for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))]


def plot_clearance_over_time(path_png, t, clearance, status: Sequence[str], *, title: str = "") -> Path:
    """Certified clearance of a control loop's ticks over time, the ticks' statuses shaded.

    ``t``: (T,) start time [s] of each tick; ``clearance``: (T,) the tick's certified
    clearance [m] (negative = penetration); ``status``: T status names, the ones in
    :data:`STATUS_COLORS` shaded in their colour; ``title``: added to the figure's title.
    """
    plt = _plt()
    T = _array(t, "t", 1)
    C = _array(clearance, "clearance", 1)
    if T.shape != C.shape or len(status) != len(T) or not len(T):
        raise ShapeError(
            f"t {T.shape}, clearance {C.shape} and status ({len(status)},) must have the same "
            "non-zero length"
        )
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for name, color in STATUS_COLORS.items():
        for k, (a, b) in enumerate(_status_spans(T, status, name)):
            ax.axvspan(a, b, color=color, alpha=0.2, lw=0, label=name.replace("_", " ") if k == 0 else None)
    ax.plot(T, C, color="#1f77b4", lw=1.4, label="certified clearance")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlim(T[0], T[-1])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("certified clearance [m]")
    ax.set_title("certified clearance of each control tick" + (f": {title}" if title else ""), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, path_png)


def plot_separation_over_time(path_png, t, separation, protective, status: Sequence[str], *,
                              title: str = "") -> Path:
    """Speed and separation monitoring of a control loop: each tick's separation from the nearest
    moving obstacle beside the protective separation distance of its command, evading ticks shaded.

    ``t``: (T,) start time [s] of each tick; ``separation``: (T,) [m] (``ReactiveStep.separation``,
    inf where no moving obstacle is within range: left out of the line); ``protective``: (T,) [m]
    (``ReactiveStep.protective_distance``); ``status``: T status names (``"evading"`` and
    ``"blocked"`` ticks shaded); ``title``: added to the figure's title.
    """
    plt = _plt()
    T = _array(t, "t", 1)
    S = _array(separation, "separation", 1)
    P = _array(protective, "protective", 1)
    if T.shape != S.shape or T.shape != P.shape or len(status) != len(T) or not len(T):
        raise ShapeError(
            f"t {T.shape}, separation {S.shape}, protective {P.shape} and status ({len(status)},) "
            "must have the same non-zero length"
        )
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for name in ("evading", "blocked"):
        for k, (a, b) in enumerate(_status_spans(T, status, name)):
            ax.axvspan(a, b, color=STATUS_COLORS[name], alpha=0.2, lw=0, label=name if k == 0 else None)
    ax.plot(T, np.where(np.isfinite(S), S, np.nan), color="#1f77b4", lw=1.4,
            label="separation to the nearest moving obstacle")
    ax.plot(T, P, color="#d62728", lw=1.1, ls="--", label="protective separation distance $S_p$")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlim(T[0], T[-1])
    # the near part matters: a separation far above every protective distance runs off the top
    finite = np.concatenate([S[np.isfinite(S)], P[np.isfinite(P)]])
    if len(finite):
        top = max(2.0 * float(np.max(P[np.isfinite(P)], initial=0.0)), 0.25)
        ax.set_ylim(min(0.0, float(finite.min())) - 0.01, min(top, float(finite.max()) * 1.05 + 0.01))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("distance [m]")
    ax.set_title("speed and separation monitoring" + (f": {title}" if title else ""), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, path_png)


def feature_edges(vertices: np.ndarray, faces: np.ndarray, angle: float = 1e-3) -> np.ndarray:
    """(E, 2, 3) segments where the faces of a triangle mesh meet at more than ``angle`` [rad].

    These are a polytope's true edges: the diagonals that split its flat faces into
    triangles are left out. Edges with a single face (an open mesh's border) are kept.
    """
    V, F = np.asarray(vertices, float), np.asarray(faces, np.int64).reshape(-1, 3)
    if not len(F):
        return np.zeros((0, 2, 3))
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    faces_of: dict[tuple[int, int], list[int]] = {}
    for f, tri in enumerate(F.tolist()):
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            faces_of.setdefault((min(a, b), max(a, b)), []).append(f)
    keep = [
        e for e, fs in faces_of.items()
        # |cos|: hull triangles need not be wound consistently
        if len(fs) != 2 or np.arccos(min(abs(float(n[fs[0]] @ n[fs[1]])), 1.0)) > angle
    ]
    return V[np.array(keep, dtype=np.int64).reshape(-1, 2)]


#: Colours of the first and last pose in :func:`plot_snapshot` (intermediate poses blend them).
START_COLOR, GOAL_COLOR = "#2ca02c", "#1f5fbf"


def plot_snapshot(
    path_png,
    frames_meshes,
    obstacles=(),
    *,
    view: tuple[float, float] = (38.0, 20.0),
) -> Path:
    """3-D snapshot of the robot hulls at a few path points over the obstacles.

    ``frames_meshes``: list of frames in path order, each a list of
    :class:`fieldplan.app.viewer.ViewMesh` (world frame [m]): the first is
    drawn in :data:`START_COLOR`, the last in :data:`GOAL_COLOR`, the ones
    between in blends of the two and numbered at their last mesh.
    ``obstacles``: list of ViewMesh, drawn translucent with their edges.
    ``view``: camera (elevation, azimuth) [deg].
    """
    plt = _plt()
    art3d = require("mpl_toolkits.mplot3d.art3d", "plot")
    require("mpl_toolkits.mplot3d", "plot")
    frames = [list(f) for f in frames_meshes]
    if not frames or not any(frames):
        raise ShapeError("frames_meshes must hold at least one non-empty frame")
    colors_mod = require("matplotlib.colors", "plot")
    to_rgba = colors_mod.to_rgba
    fig = plt.figure(figsize=(7.0, 6.2))
    ax = fig.add_subplot(projection="3d")
    pts, tris, colors = [], [], []

    def add(mesh, rgba):
        if len(mesh.faces):
            tris.append(mesh.vertices[mesh.faces])
            colors.extend([rgba] * len(mesh.faces))
        pts.append(mesh.vertices)

    for m in obstacles:  # translucent, outlined: the bin's walls and its open top show
        add(m, to_rgba(m.color, 0.2 * m.opacity))
    outlines = [seg for m in obstacles for seg in feature_edges(m.vertices, m.faces)]
    if outlines:
        ax.add_collection3d(art3d.Line3DCollection(outlines, colors="#6b4e25", linewidths=0.6))
    K = len(frames)
    a, b = np.array(to_rgba(START_COLOR)), np.array(to_rgba(GOAL_COLOR))
    for k, frame in enumerate(frames):
        t = k / (K - 1) if K > 1 else 1.0
        rgba = (1 - t) * a + t * b
        rgba[3] = 1.0 if k in (0, K - 1) else 0.45
        for m in frame:
            add(m, tuple(rgba * [1, 1, 1, m.opacity]))
    if tris:  # one collection, so mplot3d depth-sorts all faces together
        poly = art3d.Poly3DCollection(np.concatenate(tris), facecolors=colors, edgecolor="none")
        ax.add_collection3d(poly)
    placed: list[np.ndarray] = []
    for k, frame in enumerate(frames):
        if frame:  # the number sits just above the last mesh (the arm's tip), clear of the others
            v = frame[-1].vertices
            at = v.mean(axis=0) + [0.0, 0.0, 0.5 * np.ptp(v[:, 2]) + 0.03]
            while any(np.linalg.norm(at - q) < 0.04 for q in placed):
                at = at + [0.0, 0.0, 0.05]
            placed.append(at)
            ax.text(*at, str(k + 1), fontsize=10, fontweight="bold", color="k", zorder=10)
    P = np.concatenate(pts)
    lo, hi = P.min(axis=0), P.max(axis=0)
    c, r = 0.5 * (lo + hi), 0.5 * max(float((hi - lo).max()), 1e-3)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    handles = [plt.Line2D([], [], marker="s", ls="", ms=9, color=START_COLOR, label="1: start"),
               plt.Line2D([], [], marker="s", ls="", ms=9, color=GOAL_COLOR, label=f"{K}: goal")]
    if K > 2:
        mid = tuple(0.5 * (a + b) * [1, 1, 1, 0.45])
        handles.insert(1, plt.Line2D([], [], marker="s", ls="", ms=9, color=mid,
                                     label=f"2-{K - 1}: poses in path order"))
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    ax.set_title(f"robot at {K} path points (numbered in order)")
    fig.tight_layout()
    return _save(fig, path_png)
