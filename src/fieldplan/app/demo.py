"""The demo pipeline as a library function, and the output writers the CLI shares.

:func:`run_demo` loads the bundled arm, scene and request (see
:mod:`fieldplan.data`), plans with :func:`fieldplan.planning.planner.plan`,
checks the path and writes every artefact into one folder:

==================  ==========================================================
``path.npy``        (K, n_dof) float64 path [rad]
``path.csv``        the same, header = actuated joint names
``landscape.png``   workspace-field value on a 2-D slice of joint space
``joints.png``      joint positions along the path with their limits
``clearance.png``   minimum distance along the path with the padding line
``snapshot.png``    3-D hulls at a few path points over the obstacles
``viewer.html``     self-contained animated 3-D viewer (<= 60 frames)
``trajectory.json`` the path timed within the arm's limits (:func:`fieldplan.retime`)
``trajectory.csv``  its positions, velocities, accelerations every 10 ms
``trajectory.png``  the same against time, with the limits
==================  ==========================================================

:func:`run_moving_demo` runs one of :mod:`fieldplan.app.scenarios` in closed
loop with the :class:`~fieldplan.ReactiveController` and writes:

==================  ==========================================================
``viewer.html``     the arm and the moving obstacles at their true positions,
                    one frame per shown control tick (<= 60 frames)
``clearance.png``   each tick's certified clearance over time, statuses shaded
``separation.png``  each tick's separation from the nearest moving obstacle
                    beside its protective separation distance, evading shaded
==================  ==========================================================

Nothing here prints: progress is reported through an optional callback
``progress(stage: str, fraction: float)`` (``fraction`` in [0, 1] over the
whole run), which the CLI turns into a progress bar.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError
from ..geometry.hulls import element_points, hull_mesh
from ..geometry.triangle_mesh import TriangleMesh
from ..robot.parts import JointType, Mesh

if TYPE_CHECKING:
    from .scenarios import Scenario, ScenarioRun

__all__ = [
    "DemoResult",
    "Landscape",
    "MovingDemoResult",
    "certify",
    "compute_landscape",
    "densify",
    "link_meshes",
    "min_clearance",
    "moving_obstacle_meshes",
    "near_links",
    "obstacle_meshes",
    "path_arclength",
    "run_demo",
    "run_moving_demo",
    "save_path_files",
    "scenario_summary",
    "subsample_indices",
    "unresolved_visuals",
    "write_path_outputs",
]

Progress = Callable[[str, float], None]

#: Links closer than this [m] to anything are drawn red in the viewer.
NEAR_DISTANCE = 0.02
#: Most frames written to the HTML viewer.
MAX_VIEWER_FRAMES = 60
#: [Hz] of the samples in trajectory.csv.
TRAJECTORY_RATE = 100.0
#: Grid points per axis of the landscape slice.
LANDSCAPE_GRID = 60
#: What the landscape's shading is, printed on the figure.
LANDSCAPE_NOTE = (
    "Shading and red collision cells are the 2-D slice only; the path and the minima are "
    "projected onto it from the full joint space, so they may cross cells red in the slice."
)

ROBOT_COLOR = "#8a9bb0"
OBSTACLE_COLOR = "#c8a165"
#: Moving obstacles in the viewer: apart from the static ones, and not red (near links are).
MOVING_COLOR = "#9467bd"


#: Random-walk escapes the demo allows before the sampling bridge: enough for
#: the field and its escapes alone to solve the bin request (seed 0).
DEMO_ESCAPE_ATTEMPTS = 6
#: Safety margin [m] of the demo's checker: shortcuts may run straight to an
#: obstacle's surface, so the demo keeps its paths this far from everything.
DEMO_PADDING = 0.01


def _noop(stage: str, fraction: float) -> None:
    return None


# ------------------------------------------------------------------ meshes


def _link_hull_local(checker) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Link name -> (vertices (n, 3) in the link frame, faces (m, 3)) of its hull."""
    return {g.link: hull_mesh(g.points()) for g in checker.report().links if g.has_geometry}


def link_meshes(checker, Q, *, color: str = ROBOT_COLOR, opacity: float = 1.0) -> list[list]:
    """Robot hulls as :class:`~fieldplan.app.viewer.ViewMesh` frames, one frame per row of ``Q``.

    ``Q``: (K, n_dof) [rad or m]. Each frame lists the links with geometry in
    ``checker.body_links`` order, vertices in the world frame [m].
    """
    from .viewer import ViewMesh

    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    local = _link_hull_local(checker)
    T = checker.robot.fk(Q)  # (K, L, 4, 4)
    index = checker.robot.link_index
    frames = []
    for k in range(len(Q)):
        frame = []
        for name, (v, f) in local.items():
            Tk = T[k, index[name]]
            frame.append(ViewMesh(name, v @ Tk[:3, :3].T + Tk[:3, 3], f, color, opacity))
        frames.append(frame)
    return frames


def obstacle_meshes(scene, *, color: str = OBSTACLE_COLOR, opacity: float = 0.6) -> list:
    """One :class:`~fieldplan.app.viewer.ViewMesh` per convex element of every scene body, a
    :class:`~fieldplan.TriangleMesh` as its triangles (world [m])."""
    from .viewer import ViewMesh

    if scene is None:
        return []
    out = []
    for name, elements in scene.to_bodies():
        shape = scene.get(name).shape if name in scene else None
        if isinstance(shape, TriangleMesh):  # its triangles, not the hull of to_bodies
            out.append(ViewMesh(name, shape.world_vertices(scene.get(name).pose), shape.faces, color, opacity))
            continue
        for k, el in enumerate(elements):
            mesh = hull_mesh(element_points(el))
            label = name if len(elements) == 1 else f"{name}#{k}"
            out.append(ViewMesh(label, mesh[0], mesh[1], color, opacity))
    return out


def min_clearance(checker, Q) -> np.ndarray:
    """(K,) minimum signed distance [m] over every checked pair at each row of ``Q`` (inf: no pairs).

    Same values as ``checker.distance_batch(Q).distances``, computed from
    :meth:`~fieldplan.collision.CollisionChecker.pair_distances`, the query
    the certified path check uses.
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    d = np.asarray(checker.pair_distances(Q).distances).reshape(len(Q), -1)
    return d.min(axis=1) if d.shape[1] else np.full(len(Q), np.inf)


def near_links(checker, Q, threshold: float = NEAR_DISTANCE, rest=None) -> list[set[str]]:
    """Per row of ``Q`` (K, n_dof): the links drawn red in the viewer.

    A link is red when it is closer than ``threshold`` [m] to an obstacle, or
    closer than ``threshold`` to another link it is checked against (a
    non-adjacent link) *and* closer to it than at ``rest`` (n_dof,), by default
    the first row: links that sit that close by design (a finger beside the
    palm) are not red for it.
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    rest = Q[0] if rest is None else np.asarray(rest, dtype=float)
    world = checker.pair_distances(Q, scope="world")
    own = checker.pair_distances(Q, scope="self")
    at_rest = checker.pair_distances(rest, scope="self").distances
    links = set(checker.body_links)
    out = []
    for k in range(len(Q)):
        near: set[str] = set()
        for (a, b), d in zip(world.pairs, world.distances[k]):
            if d < threshold:
                near.update(n for n in (a, b) if n in links)
        closer = (own.distances[k] < threshold) & (own.distances[k] < at_rest - 1e-9)
        for (a, b), hit in zip(own.pairs, closer):
            if hit:
                near.update((a, b))
        out.append(near)
    return out


def unresolved_visuals(robot) -> list[str]:
    """Links with a visual mesh that could not be found (loaded beside collision geometry)."""
    return [
        link.name for link in robot.links
        if any(isinstance(v.geometry, Mesh) and v.geometry.path is None for v in link.visuals)
    ]


# ------------------------------------------------------------------ path files


def path_arclength(path) -> np.ndarray:
    """(K,) cumulative joint-space arc length [rad] of ``path`` (K, n_dof), starting at 0."""
    P = np.atleast_2d(np.asarray(path, dtype=float))
    steps = np.linalg.norm(np.diff(P, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def subsample_indices(n: int, max_count: int) -> np.ndarray:
    """At most ``max_count`` increasing indices into ``range(n)``, first and last included."""
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    if max_count < 2 or n <= max_count:
        return np.arange(n) if n <= max(max_count, 1) else np.array([0, n - 1])
    return np.unique(np.round(np.linspace(0, n - 1, max_count)).astype(np.int64))


def save_path_files(out_dir, path, joint_names: Sequence[str], stem: str = "path") -> dict[str, Path]:
    """Write ``{stem}.npy`` and ``{stem}.csv`` (header = ``joint_names``) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    P = np.atleast_2d(np.asarray(path, dtype=float))
    if P.shape[1] != len(joint_names):
        raise ParameterError(f"path has {P.shape[1]} columns but {len(joint_names)} joint names")
    npy, csv = out / f"{stem}.npy", out / f"{stem}.csv"
    np.save(npy, P)
    np.savetxt(csv, P, delimiter=",", header=",".join(joint_names), comments="", fmt="%.10g")
    return {npy.name: npy, csv.name: csv}


def write_path_outputs(
    out_dir,
    checker,
    path,
    *,
    title: str = "fieldplan",
    max_frames: int = MAX_VIEWER_FRAMES,
    near: float = NEAR_DISTANCE,
    max_step: float = 0.02,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Write path.npy/csv, joints.png, clearance.png and viewer.html for ``path`` (K, n_dof).

    ``path.npy``/``path.csv`` hold the waypoints as given; the pictures and the
    viewer use the path densified to steps of at most ``max_step`` [rad]
    (:func:`densify`), and the viewer shows at most ``max_frames`` of those
    points, links closer than ``near`` [m] to anything drawn red.
    Returns ``{"files": {name: Path}, "clearance": (M,) distances [m] along the
    densified path, "s": (M,) its arc length [rad], "frames": viewer frames}``.
    """
    from . import plots
    from .viewer import write_viewer

    progress = progress or _noop
    out = Path(out_dir)
    P = np.atleast_2d(np.asarray(path, dtype=float))
    robot = checker.robot
    files = save_path_files(out, P, robot.actuated_joint_names)
    dense = densify(P, max_step)
    s, waypoint_s = path_arclength(dense), path_arclength(P)
    units = ["m" if j.type is JointType.PRISMATIC else "rad" for j in robot.actuated_joints]
    files["joints.png"] = plots.plot_joint_paths(
        out / "joints.png", dense, robot.actuated_joint_names, robot.lower_limits,
        robot.upper_limits, s=s, waypoint_s=waypoint_s, units=units,
    )
    progress("joints.png", 0.2)
    clearance = min_clearance(checker, dense)
    files["clearance.png"] = plots.plot_clearance(
        out / "clearance.png", s, np.where(np.isfinite(clearance), clearance, np.nan),
        checker.padding, waypoint_s=waypoint_s,
    )
    progress("clearance.png", 0.4)
    idx = subsample_indices(len(dense), max_frames)
    frames = link_meshes(checker, dense[idx])
    highlight = near_links(checker, dense[idx], near)
    notes = [
        f"red: a link closer than {near * 1000:.0f} mm to an obstacle, or to a non-adjacent link "
        "closer than at the start of the path",
        "links are drawn as the convex hulls the checker uses (from their collision geometry)",
    ]
    no_visual = unresolved_visuals(robot)
    if no_visual:
        notes.append(f"visual mesh not found for {', '.join(no_visual)}: collision geometry shown")
    files["viewer.html"] = write_viewer(
        out / "viewer.html", frames, title=title, obstacles=obstacle_meshes(checker.scene),
        highlight=highlight, notes=notes,
    )
    progress("viewer.html", 1.0)
    return {"files": files, "clearance": clearance, "s": path_arclength(dense), "frames": len(idx)}


def write_trajectory_outputs(out_dir, checker, trajectory, *, rate_hz: float = TRAJECTORY_RATE) -> dict[str, Path]:
    """Write trajectory.json (exact, :meth:`Trajectory.load` reads it), trajectory.csv (samples every
    ``1 / rate_hz`` s) and trajectory.png (positions, velocities, accelerations and their limits)."""
    from . import plots

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = checker.robot
    files = {"trajectory.json": trajectory.save(out / "trajectory.json"),
             "trajectory.csv": trajectory.save(out / "trajectory.csv", rate_hz=rate_hz)}
    pts = trajectory.sample_uniform(max(rate_hz, 200.0))
    files["trajectory.png"] = plots.plot_trajectory(
        out / "trajectory.png", pts.times, pts.positions, pts.velocities, pts.accelerations,
        robot.actuated_joint_names, lower=robot.lower_limits, upper=robot.upper_limits,
        max_velocity=trajectory.max_velocity, max_acceleration=trajectory.max_acceleration,
        stop_times=trajectory.stop_times[1:-1])
    return files


# ------------------------------------------------------------------ landscape


@dataclass(frozen=True, eq=False)
class Landscape:
    """A 2-D slice ``q(a, b) = origin + a * e1 + b * e2`` of joint space.

    ``a``: (A,), ``b``: (B,) coordinates [rad]; ``values``: (B, A) field value
    (NaN outside the joint limits); ``collision``: (B, A) bool;
    ``path_ab``: (K, 2) the path projected onto the plane; ``labels``: axis names.
    """

    origin: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    a: np.ndarray
    b: np.ndarray
    values: np.ndarray
    collision: np.ndarray
    path_ab: np.ndarray
    labels: tuple[str, str]

    def project(self, Q) -> np.ndarray:
        """(..., 2) plane coordinates of configurations ``Q`` (..., n_dof)."""
        D = np.asarray(Q, dtype=float) - self.origin
        return np.stack([D @ self.e1, D @ self.e2], axis=-1)


def _slice_basis(start, goal, path, joint_names) -> tuple[np.ndarray, np.ndarray, tuple[str, str]]:
    """Unit e1 along goal - start; e2 along the path's largest deviation from that line."""
    n = len(start)
    d = goal - start
    L = float(np.linalg.norm(d))
    if L < 1e-12:  # start == goal: use the joint with most motion along the path
        motion = np.ptp(path, axis=0)
        e1 = np.eye(n)[int(np.argmax(motion))]
    else:
        e1 = d / L
    D = path - start
    perp = D - np.outer(D @ e1, e1)
    norms = np.linalg.norm(perp, axis=1)
    if norms.max() > 1e-9:
        e2 = perp[int(np.argmax(norms))] / norms.max()
        how = "largest path deviation"
    else:  # straight path: the joint (other than e1's dominant one) with most range
        order = np.argsort(-np.abs(e1))
        j = int(order[1]) if n > 1 else 0
        e2 = np.eye(n)[j] - e1[j] * e1
        e2 /= max(np.linalg.norm(e2), 1e-12)
        how = joint_names[j]

    def label(e, what):
        j = int(np.argmax(np.abs(e)))
        sign = "+" if e[j] > 0 else "-"
        main = f"{sign}{joint_names[j]}" if abs(e[j]) > 0.999 else f"mostly {sign}{joint_names[j]}"
        return f"{what} [rad] ({main})"

    return e1, e2, (label(e1, "offset along goal - start"), label(e2, f"offset along {how}"))


def compute_landscape(checker, field_eval: Callable, start, goal, path, *, grid: int = LANDSCAPE_GRID,
                      margin: float = 0.25, chunk: int = 600,
                      progress: Progress | None = None) -> Landscape:
    """Evaluate the field and the collision mask on a ``grid`` x ``grid`` slice of joint space.

    ``field_eval``: batched ``(N, n_dof) -> (values (N,), in_collision (N,) bool)``. The plane passes through ``start`` and contains ``goal``
    and the path point farthest from the straight line (:func:`_slice_basis`);
    the grid spans the projected path plus ``margin`` of its extent on each
    side. Grid points outside the joint limits get ``NaN`` and no collision flag.
    """
    if grid < 2:
        raise ParameterError(f"landscape grid must have at least 2 points per axis, got {grid}")
    progress = progress or _noop
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    P = np.atleast_2d(np.asarray(path, dtype=float))
    e1, e2, labels = _slice_basis(start, goal, P, checker.robot.actuated_joint_names)
    pts = np.concatenate([P, goal[None], start[None]])
    ab = np.stack([(pts - start) @ e1, (pts - start) @ e2], axis=1)
    lo, hi = ab.min(axis=0), ab.max(axis=0)
    span = np.maximum(hi - lo, 0.2)
    lo, hi = lo - margin * span, hi + margin * span
    a = np.linspace(lo[0], hi[0], grid)
    b = np.linspace(lo[1], hi[1], grid)
    AA, BB = np.meshgrid(a, b)
    Q = start + AA[..., None] * e1 + BB[..., None] * e2  # (B, A, n)
    flat = Q.reshape(-1, len(start))
    inside = np.all((flat >= checker.robot.lower_limits) & (flat <= checker.robot.upper_limits), axis=1)
    values = np.full(len(flat), np.nan)
    collision = np.zeros(len(flat), dtype=bool)
    Qin = flat[inside]
    if len(Qin):
        n_chunks = max(1, int(np.ceil(len(Qin) / chunk)))
        vals, hits = [], []
        for c, part in enumerate(np.array_split(Qin, n_chunks)):
            v, h = field_eval(part)
            vals.append(np.asarray(v, dtype=float).reshape(len(part)))
            hits.append(np.asarray(h, dtype=bool).reshape(len(part)))
            progress("landscape", (c + 1) / n_chunks)
        values[inside] = np.concatenate(vals)
        collision[inside] = np.concatenate(hits)
    return Landscape(
        start, e1, e2, a, b, values.reshape(AA.shape), collision.reshape(AA.shape),
        np.stack([(P - start) @ e1, (P - start) @ e2], axis=1), labels,
    )


# ------------------------------------------------------------------ the demo


@dataclass(frozen=True, eq=False)
class DemoResult:
    """What :func:`run_demo` did.

    ``plan``: the planner's :class:`~fieldplan.planning.planner.PlanResult`;
    ``path``: (K, n_dof) the path written to ``path.npy``; ``clearance``: (K,)
    minimum distance [m] along it; ``certified``: every path point and the
    segments between them were checked collision-free; ``files``: artefact
    name -> path; ``timings``: stage -> seconds; ``wall_time``: total [s].
    When the plan failed, ``path`` is the explored path (to the node closest to
    the goal), written only as ``partial_path.npy`` / ``partial_path.csv``; no
    figure is drawn, ``certified`` is False and ``certificate`` None.
    """

    plan: Any
    path: np.ndarray
    clearance: np.ndarray
    certified: bool
    certificate: Any
    files: dict[str, Path]
    timings: dict[str, float]
    wall_time: float
    joint_names: tuple[str, ...]
    padding: float
    extra: dict[str, Any] = field(default_factory=dict)


def run_demo(
    out_dir="fieldplan-demo",
    *,
    seed: int = 0,
    grid: int = LANDSCAPE_GRID,
    max_frames: int = MAX_VIEWER_FRAMES,
    snapshots: int = 5,
    time_limit: float | None = None,
    progress: Progress | None = None,
) -> DemoResult:
    """Plan the bundled demo problem and write every artefact into ``out_dir`` (after a failed
    plan only ``partial_path.npy`` / ``partial_path.csv``, see :class:`DemoResult`).

    ``seed``: planner random seed; ``grid``: landscape points per axis;
    ``max_frames``: viewer frames; ``snapshots``: robot poses drawn in
    ``snapshot.png``; ``time_limit``: planner budget [s] (None: its default).
    """
    from ..collision.checker import CollisionChecker
    from ..data import demo_request_path, demo_scene_path, demo_srdf_path, demo_urdf_path
    from ..io.moveit import load_motion_request, load_planning_scene
    from . import plots

    progress = progress or _noop
    t_all = time.perf_counter()
    timings: dict[str, float] = {}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    def tick(name: str, t0: float) -> float:
        t = time.perf_counter()
        timings[name] = t - t0
        return t

    t0 = time.perf_counter()
    progress("loading robot and scene", 0.0)
    scene = load_planning_scene(demo_scene_path())
    checker = CollisionChecker(demo_urdf_path(), srdf=demo_srdf_path(), scene=scene, padding=DEMO_PADDING)
    request = load_motion_request(demo_request_path(), checker.robot)
    start, goal = np.array(request.start), np.array(request.goal)
    t0 = tick("load", t0)

    progress("planning", 0.05)
    result = run_planner(
        checker, start, goal, seed=seed, time_limit=time_limit, escape_attempts=DEMO_ESCAPE_ATTEMPTS,
        group=request.group_name,
    )
    t0 = tick("plan", t0)
    path = np.atleast_2d(np.asarray(result.path, dtype=float))
    if not result.success:  # no path to the goal: only what was explored, under its own name
        files = save_path_files(out, path, checker.robot.actuated_joint_names, "partial_path") if path.size else {}
        progress("done", 1.0)
        return DemoResult(plan=result, path=path, clearance=np.zeros(0), certified=False, certificate=None,
                          files=files, timings=timings, wall_time=time.perf_counter() - t_all,
                          joint_names=tuple(checker.robot.actuated_joint_names), padding=checker.padding,
                          extra={"start": start, "goal": goal})

    progress("certifying", 0.35)
    certificate = certify(checker, path)
    certified = bool(certificate["collision_free"])
    t0 = tick("certify", t0)

    def sub(lo: float, hi: float) -> Progress:
        return lambda stage, f: progress(stage, lo + (hi - lo) * f)

    progress("path figures and viewer", 0.4)
    written = write_path_outputs(
        out, checker, path, title="fieldplan demo", max_frames=max_frames, progress=sub(0.4, 0.6)
    )
    files = dict(written["files"])
    trajectory = None
    if result.success:
        from ..planning.retime import retime

        trajectory = retime(result, checker)
        files.update(write_trajectory_outputs(out, checker, trajectory))
    t0 = tick("figures", t0)

    progress("landscape", 0.6)
    field_eval = _field_function(checker, goal)
    land = compute_landscape(checker, field_eval, start, goal, path, grid=grid, progress=sub(0.6, 0.9))
    minima = minima_points(result, path)
    # Colliding cells are shaded red anyway; leaving their (huge) values out and
    # showing log10(1 + U) keeps the free-space structure visible.
    shown = np.where(land.collision, np.nan, np.log10(1.0 + np.maximum(land.values, 0.0)))
    files["landscape.png"] = plots.plot_landscape(
        out / "landscape.png", land.a, land.b, shown, land.collision, land.path_ab,
        land.project(minima) if len(minima) else (), axis_labels=land.labels,
        title="workspace potential U on a joint-space slice through start and goal",
        value_label="log10(1 + U)", note=LANDSCAPE_NOTE,
    )
    t0 = tick("landscape", t0)

    progress("snapshot", 0.9)
    idx = subsample_indices(len(path), max(snapshots, 2))
    files["snapshot.png"] = plots.plot_snapshot(
        out / "snapshot.png", link_meshes(checker, path[idx]), obstacle_meshes(scene)
    )
    tick("snapshot", t0)
    progress("done", 1.0)
    return DemoResult(
        plan=result,
        path=path,
        clearance=written["clearance"],
        certified=certified,
        certificate=certificate,
        files=files,
        timings=timings,
        wall_time=time.perf_counter() - t_all,
        joint_names=tuple(checker.robot.actuated_joint_names),
        padding=checker.padding,
        extra={"start": start, "goal": goal, "landscape_grid": grid, "viewer_frames": written["frames"],
               "trajectory": trajectory},
    )


# ------------------------------------------------------------------ the moving-obstacle demo


@dataclass(frozen=True, eq=False)
class MovingDemoResult:
    """What :func:`run_moving_demo` did.

    ``run``: the closed loop (:class:`~fieldplan.app.scenarios.ScenarioRun`);
    ``ticks``: (F,) indices into ``run.times`` of the viewer's frames; ``files``:
    artefact name -> path; ``timings``: stage -> seconds; ``wall_time``: total [s].
    """

    run: ScenarioRun
    ticks: np.ndarray
    files: dict[str, Path]
    timings: dict[str, float]
    wall_time: float


def moving_obstacle_meshes(run: ScenarioRun, ticks, *, color: str = MOVING_COLOR,
                           opacity: float = 0.6) -> list[list]:
    """Viewer frames of the scenario's moving obstacles at their true positions.

    ``ticks``: (F,) indices into ``run.times``. Returns F lists, each one
    :class:`~fieldplan.app.viewer.ViewMesh` per convex element of every moving
    obstacle, placed at ``run.positions`` of that tick (world frame [m]).
    """
    from ..geometry.scene import Scene
    from .viewer import ViewMesh

    ticks = np.asarray(ticks, dtype=np.int64)
    frames: list[list] = [[] for _ in ticks]
    for ob in run.scenario.obstacles:
        track = run.positions[ob.name]
        alone = Scene()
        alone.add(ob.name, ob.shape, position=tuple(track[0]))
        # the obstacles only translate, so each frame shifts the hull at tick 0
        for mesh in obstacle_meshes(alone, color=color, opacity=opacity):
            for frame, shift in zip(frames, track[ticks] - track[0]):
                frame.append(ViewMesh(mesh.name, mesh.vertices + shift, mesh.faces, color, opacity))
    return frames


def _static_obstacle_meshes(scene, moving: Sequence[str]) -> list:
    """:func:`obstacle_meshes` of ``scene`` without the obstacles named in ``moving``."""
    static = scene.copy()
    for name in moving:
        static.remove(name)
    return obstacle_meshes(static)


def _near_links_over_time(checker, run: ScenarioRun, ticks, threshold: float) -> list[set[str]]:
    """:func:`near_links` at each tick in ``ticks``, the moving obstacles where they were then.

    Moves the obstacles of ``checker.scene``; self pairs are compared with the start ``run.Q[0]``.
    """
    scene = checker.scene
    out: list[set[str]] = []
    for k in ticks:
        for ob in run.scenario.obstacles:
            scene.move(ob.name, position=tuple(run.positions[ob.name][k]))
        out += near_links(checker, run.Q[k], threshold, rest=run.Q[0])
    return out


def _write_scenario_viewer(path, checker, run: ScenarioRun, ticks, near: float) -> Path:
    """viewer.html of ``run``: the arm at ``ticks`` (F,) and every obstacle where it was then."""
    from .viewer import write_viewer

    obstacles = run.scenario.obstacles
    names = ", ".join(f"{ob.name} ({ob.declared_speed:g} m/s bound)" for ob in obstacles)
    notes = [
        f"purple: the moving obstacles at their true positions in each frame: {names}",
        f"red: a link closer than {near * 1000:.0f} mm to an obstacle, or to a non-adjacent link "
        "closer than at the start",
        f"slider: time of the frame; {len(ticks)} of {len(run.times)} control ticks shown",
    ]
    return write_viewer(
        path, link_meshes(checker, run.Q[ticks]), title=f"fieldplan demo --moving: {run.scenario.name}",
        obstacles=_static_obstacle_meshes(checker.scene, [ob.name for ob in obstacles]),
        moving_obstacles=moving_obstacle_meshes(run, ticks),
        highlight=_near_links_over_time(checker, run, ticks, near), notes=notes,
        frame_labels=[f"t = {run.times[k]:.2f} s" for k in ticks],
    )


def run_moving_demo(
    out_dir,
    scenario: Scenario,
    *,
    max_frames: int = MAX_VIEWER_FRAMES,
    near: float = NEAR_DISTANCE,
    progress: Progress | None = None,
) -> MovingDemoResult:
    """Run ``scenario`` in closed loop (:func:`~fieldplan.app.scenarios.run_scenario`) and write
    ``viewer.html`` (at most ``max_frames`` ticks, links closer than ``near`` [m] red),
    ``clearance.png`` and ``separation.png`` into ``out_dir``."""
    from . import plots
    from .scenarios import demo_checker, run_scenario

    progress = progress or _noop
    t_all = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    progress("closed loop", 0.0)
    checker = demo_checker(scenario.obstacles)
    run = run_scenario(scenario, checker=checker)
    t1 = time.perf_counter()
    progress("viewer", 0.3)
    ticks = subsample_indices(len(run.times), max_frames)
    files = {"viewer.html": _write_scenario_viewer(out / "viewer.html", checker, run, ticks, near)}
    t2 = time.perf_counter()
    progress("clearance.png", 0.9)
    files["clearance.png"] = plots.plot_clearance_over_time(
        out / "clearance.png", run.times[:-1], run.clearances, [s.value for s in run.statuses],
        title=scenario.name,
    )
    files["separation.png"] = plots.plot_separation_over_time(
        out / "separation.png", run.times[:-1], run.separations, run.protective_distances,
        [s.value for s in run.statuses], title=scenario.name,
    )
    t3 = time.perf_counter()
    progress("done", 1.0)
    timings = {"closed loop": t1 - t_all, "viewer": t2 - t1, "plots": t3 - t2}
    return MovingDemoResult(run, ticks, files, timings, t3 - t_all)


def scenario_summary(run: ScenarioRun) -> dict[str, Any]:
    """The numbers of a closed loop, as plain Python values.

    ``reached``: at the goal at the end; ``time_to_goal`` [s]: first tick at the
    goal (inf: never); ``min_clearance`` [m]: the smallest certified clearance of
    any tick, with its ``min_clearance_time`` [s] and ``min_clearance_status``;
    ``min_clearance_unblocked`` [m]: the smallest over the ticks that were not
    ``blocked`` (inf: none); ``blocked_ticks``; ``status_counts``: status -> ticks;
    ``min_separation`` [m]: the least separation from a moving obstacle a tick reported (inf: none
    within range) and its ``min_separation_time`` [s]; ``evading_time`` [s] and
    ``evading_intervals``: the runs of consecutive ``evading`` ticks.
    """
    sc = run.scenario
    status = [s.value for s in run.statuses]
    C = run.clearances
    k = int(np.argmin(C))
    unblocked = C[[s != "blocked" for s in status]]
    S = np.asarray(run.separations, dtype=float)
    j = int(np.argmin(S)) if len(S) else 0
    evading = np.array([s == "evading" for s in status], dtype=np.int8)
    return {
        "scenario": sc.name,
        "description": sc.description,
        "duration": float(run.times[-1]),
        "dt": sc.dt,
        "n_ticks": len(status),
        "reached": run.reached,
        "final_status": status[-1],
        "time_to_goal": run.time_to_goal,
        "min_clearance": float(C[k]),
        "min_clearance_time": float(run.times[k]),
        "min_clearance_status": status[k],
        "min_clearance_unblocked": float(unblocked.min()) if len(unblocked) else float("inf"),
        "blocked_ticks": run.blocked_ticks(),
        "status_counts": {name: status.count(name) for name in dict.fromkeys(status)},
        "min_separation": float(S[j]) if len(S) else float("inf"),
        "min_separation_time": float(run.times[j]) if len(S) else float("nan"),
        "evading_time": run.evading_time(),
        "evading_intervals": int(np.sum(np.diff(np.concatenate([[0], evading, [0]])) == 1)),
    }


# ------------------------------------------------------------------ planner glue


def run_planner(checker, start, goal, *, seed: int | None = None, time_limit: float | None = None, **options):
    """Call :func:`fieldplan.planning.planner.plan` with the options it accepts."""
    from ..planning.planner import plan

    if seed is not None:
        options.setdefault("seed", seed)
    if time_limit is not None:
        options.setdefault("time_limit", time_limit)
    return plan(checker, start, goal, **options)


def certify(checker, path) -> dict[str, Any]:
    """Certified check of ``path`` (K, n_dof): every point and every straight segment between them.

    Uses :func:`fieldplan.planning.motion.path_is_free` (conservative advancement: free
    for every ``t``, not only at samples). Returns a plain dict:
    ``collision_free``, ``first_bad_segment`` (index or None), ``certified``
    (every segment's answer is proven), ``min_distance`` [m] at the samples,
    ``n_distance_queries``.
    """
    from ..planning.motion import path_is_free

    P = np.atleast_2d(np.asarray(path, dtype=float))
    check = path_is_free(checker, P, stop_at_first=False)
    return {
        "collision_free": bool(check.free),
        "first_bad_segment": check.first_bad_segment,
        "certified": all(s.certified for s in check.segments),
        "min_distance": float(check.min_distance),
        "n_distance_queries": int(check.n_distance_queries),
    }


def densify(path, max_step: float = 0.02) -> np.ndarray:
    """``path`` (K, n_dof) with points inserted so that no step exceeds ``max_step`` [rad] (2-norm).

    The waypoints are kept; the inserted points lie on the straight segments.
    """
    P = np.atleast_2d(np.asarray(path, dtype=float))
    if len(P) < 2:
        return P.copy()
    rows = []
    for a, b in itertools.pairwise(P):
        m = max(1, int(np.ceil(np.linalg.norm(b - a) / max_step)))
        rows.append(a + (np.arange(m)[:, None] / m) * (b - a))
    rows.append(P[-1:])
    return np.concatenate(rows)


def minima_points(result, path) -> np.ndarray:
    """(M, n_dof) the distinct local minima the planner met (where its random-walk escapes began)."""
    if result.local_minima is None:
        return np.zeros((0, path.shape[1]))
    return np.asarray(result.local_minima, dtype=float).reshape(-1, path.shape[1])


def _field_function(checker, goal) -> Callable:
    """Batched ``(N, n_dof) -> (value (N,), in_collision (N,))`` of the field the planner descends.

    A :class:`~fieldplan.planning.workspace.WorkspaceField` with the default gains of
    :class:`fieldplan.planning.planner.PlanOptions`.
    """
    from ..planning.planner import PlanOptions
    from ..planning.workspace import WorkspaceField

    opt = PlanOptions()
    wf = WorkspaceField(
        checker,
        goal,
        attractive_gain=opt.attractive_gain,
        repulsive_gain=opt.repulsive_gain,
        influence_clearance=opt.influence_clearance,
        limit_gain=opt.limit_gain,
        limit_margin=opt.limit_margin,
    )

    def evaluate(Q):
        values = np.asarray(wf.value(Q), dtype=float).reshape(len(Q))
        # The checker's own collision rule, from its per-pair query.
        hits = np.asarray(checker.pair_distances(Q).in_collision).reshape(len(Q), -1).any(axis=1)
        return values, hits

    return evaluate
