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

__all__ = ["plot_clearance", "plot_joint_paths", "plot_landscape", "plot_snapshot"]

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
    escapes_xy=(),
    axis_labels: tuple[str, str] = ("q1 [rad]", "q2 [rad]"),
    title: str = "potential landscape",
) -> Path:
    """Contour plot of a field over a 2-D slice with the path drawn on it.

    ``X``: (a,) and ``Y``: (b,) grid coordinates; ``values``: (b, a) field
    values; ``collision_mask``: (b, a) bool, shaded where in collision;
    ``path_xy``: (K, 2) path in the slice (start and goal marked);
    ``escapes_xy``: (M, 2) points where the planner escaped a local minimum.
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
    E = np.asarray(escapes_xy, dtype=float).reshape(-1, 2)

    fig, ax = plt.subplots(figsize=(7.0, 5.6))
    finite = np.isfinite(V)
    Vp = np.where(finite, V, np.nan)
    if finite.any():
        lo, hi = np.nanpercentile(Vp, [1, 99])
        levels = np.linspace(lo, hi if hi > lo else lo + 1.0, 25)
        cs = ax.contourf(X, Y, np.clip(Vp, levels[0], levels[-1]), levels=levels, cmap="viridis")
        ax.contour(X, Y, Vp, levels=levels[::3], colors="k", linewidths=0.4, alpha=0.5)
        fig.colorbar(cs, ax=ax, label="potential")
    if mask.any():
        ax.contourf(X, Y, mask.astype(float), levels=[0.5, 1.5], colors=["#e0301e"], alpha=0.75)
        ax.contour(X, Y, mask.astype(float), levels=[0.5], colors=["#8b0000"], linewidths=1.0)
    ax.plot(P[:, 0], P[:, 1], "-", color="white", lw=2.4)
    ax.plot(P[:, 0], P[:, 1], "-", color="#ff7f0e", lw=1.4, label="path")
    ax.plot(*P[0], "o", color="#2ca02c", ms=9, mec="k", label="start")
    ax.plot(*P[-1], "*", color="#ffd700", ms=15, mec="k", label="goal")
    if len(E):
        ax.plot(E[:, 0], E[:, 1], "X", color="#e377c2", ms=9, mec="k", label="local minimum (escape start)")
    ax.plot([], [], "s", color="#e0301e", alpha=0.75, label="collision")
    ax.set_xlim(X.min(), X.max())
    ax.set_ylim(Y.min(), Y.max())
    ax.set_xlabel(axis_labels[0])
    ax.set_ylabel(axis_labels[1])
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    return _save(fig, path)


def plot_joint_paths(path_png, path, joint_names: Sequence[str], lower, upper) -> Path:
    """Joint positions along a path with their limits.

    ``path``: (K, n_dof) [rad or m]; ``joint_names``: n_dof names;
    ``lower``/``upper``: (n_dof,) limits (``±inf`` draws no line).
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
    ncol = 2 if n > 3 else 1
    nrow = int(np.ceil(n / ncol))
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(8.0, 1.7 * nrow + 0.6), sharex=True, squeeze=False
    )
    s = np.arange(len(Q))
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.set_visible(False)
            continue
        ax.plot(s, Q[:, j], color="#1f77b4", lw=1.5)
        for lim in (lo[j], hi[j]):
            if np.isfinite(lim):
                ax.axhline(lim, color="#d62728", ls="--", lw=1.0)
        if np.isfinite(lo[j]) and np.isfinite(hi[j]):
            pad = 0.05 * (hi[j] - lo[j])
            ax.set_ylim(lo[j] - pad, hi[j] + pad)
        ax.set_ylabel(joint_names[j], fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("path point")
    fig.suptitle("joint positions (dashed: limits)")
    fig.tight_layout()
    return _save(fig, path_png)


def plot_clearance(path_png, s, clearance, padding: float = 0.0) -> Path:
    """Clearance along the path with the padding line.

    ``s``: (K,) path parameter (e.g. arc length [rad]); ``clearance``: (K,)
    minimum distance [m] (negative = penetration); ``padding``: [m].
    """
    plt = _plt()
    S = _array(s, "s", 1)
    C = _array(clearance, "clearance", 1)
    if S.shape != C.shape:
        raise ShapeError(f"s {S.shape} and clearance {C.shape} must have the same shape")
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    ax.plot(S, C, color="#1f77b4", lw=1.6, label="clearance")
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
    ax.set_xlabel("path parameter s")
    ax.set_ylabel("clearance [m]")
    ax.set_title("clearance along the path")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path_png)


def plot_snapshot(path_png, frames_meshes, obstacles=()) -> Path:
    """3-D snapshot of the robot hulls at a few path points over the obstacles.

    ``frames_meshes``: list of frames, each a list of
    :class:`fieldplan.app.viewer.ViewMesh` (world frame [m]); earlier frames are
    drawn fainter. ``obstacles``: list of ViewMesh.
    """
    plt = _plt()
    art3d = require("mpl_toolkits.mplot3d.art3d", "plot")
    require("mpl_toolkits.mplot3d", "plot")
    frames = [list(f) for f in frames_meshes]
    if not frames or not any(frames):
        raise ShapeError("frames_meshes must hold at least one non-empty frame")
    fig = plt.figure(figsize=(7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    pts, tris, colors = [], [], []
    to_rgba = require("matplotlib.colors", "plot").to_rgba

    def add(mesh, alpha):
        if len(mesh.faces):
            tris.append(mesh.vertices[mesh.faces])
            colors.extend([to_rgba(mesh.color, alpha)] * len(mesh.faces))
        pts.append(mesh.vertices)

    for m in obstacles:
        add(m, 0.35 * m.opacity)
    K = len(frames)
    for k, frame in enumerate(frames):
        alpha = 0.25 + 0.75 * (k + 1) / K
        for m in frame:
            add(m, alpha * m.opacity)
    if tris:  # one collection, so mplot3d depth-sorts all faces together
        poly = art3d.Poly3DCollection(np.concatenate(tris), facecolors=colors, edgecolor="none")
        ax.add_collection3d(poly)
    P = np.concatenate(pts)
    lo, hi = P.min(axis=0), P.max(axis=0)
    c, r = 0.5 * (lo + hi), 0.5 * max(float((hi - lo).max()), 1e-3)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"robot at {K} path points")
    fig.tight_layout()
    return _save(fig, path_png)
