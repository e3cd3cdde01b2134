"""The collision checker: a drop-in for ``ManipulaPy.potential_field.CollisionChecker``.

One convex body per link (see :mod:`fieldplan.geometry.hulls`), active pairs from the
allowed-collision rules (see :mod:`fieldplan.geometry.acm`), an optional scene of
obstacles, and exact convex-convex tests in the native core: the checker's
state (packed bodies, pairs, obstacle tree) lives in a
:class:`fieldplan._core.CollisionWorld` built once, and a scene change packs
only the obstacles (or moves them in place).

Collision rule: a pair collides when its signed distance is at most
``padding + CONTACT_TOL``; the boolean queries and the distances use the
same rule, so touching counts as collision.

Joint limits: with ``joint_limits="raise"`` (default) a configuration outside
the limits (beyond ``LIMIT_TOL``) raises :class:`JointLimitError` naming the
joint; ``"ignore"`` evaluates the geometry as given. Nothing is clipped.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from .. import _core
from .._arrays import readonly
from .._records import frozen_record
from ..errors import (
    BatchIndexError,
    ConfigurationError,
    JointLimitError,
    MissingFileError,
    ParameterError,
    SceneError,
    ShapeError,
    warn,
)
from ..geometry.acm import PairSelection, SkippedPair, select_pairs
from ..geometry.convex import ConvexElement, PackedBodies, describe_packed, pack_bodies
from ..geometry.decomposition import CoacdParameters, decompose
from ..geometry.hulls import LinkGeometry, fine_hull, hull_vertices, robot_geometry
from ..geometry.link_meshes import HULL_OVERSTATEMENT_WARNING, hull_overstatement
from ..geometry.link_meshes import link_triangles as link_triangles_of
from ..geometry.scene import Obstacle, PointCloud, Scene, TriangleMesh
from ..robot.mesh_uri import PackageDirs
from ..robot.model import RobotModel
from ..robot.parts import Box as UrdfBox
from ..robot.parts import Mesh
from .pair_names import ObstacleEntry, PairNames
from .reach import link_reach

if TYPE_CHECKING:  # scipy is imported where a hull is made (it costs about 0.3 s)
    from scipy.spatial import ConvexHull

log = logging.getLogger(__name__)

#: Distance [m] at or below ``padding + CONTACT_TOL`` counts as collision.
CONTACT_TOL = _core.CONTACT_TOL
#: Joint values may exceed their limits by this much [rad or m] before they count as outside.
LIMIT_TOL = 1e-9

Scope = Literal["all", "self", "world"]


@dataclass(frozen=True)
class DistanceResult:
    """Minimum signed distance [m] of one configuration (negative: penetration depth).

    ``pair``: the two bodies (link or obstacle names) realising it;
    ``point_a``/``point_b``: witness points (3,) in the world frame [m] on each;
    ``in_collision``: ``distance <= padding + CONTACT_TOL``. With no pair to
    check, ``distance`` is ``inf`` and ``pair`` is ``None``.
    """

    distance: float
    pair: tuple[str, str] | None
    point_a: np.ndarray
    point_b: np.ndarray
    in_collision: bool


@dataclass(frozen=True, slots=True)
class DistanceBatch:
    """Minimum signed distances of a batch of configurations of shape (...,).

    ``distances`` (...,) [m]; ``pair_index`` (...,) into ``pairs`` (-1: no pair);
    ``points_a``/``points_b`` (..., 3) world witnesses [m]; ``in_collision`` (...,).
    Arrays are read-only; ``batch[i]`` is the :class:`DistanceResult` of one configuration.
    """

    distances: np.ndarray
    pair_index: np.ndarray
    pairs: tuple[tuple[str, str], ...]
    points_a: np.ndarray
    points_b: np.ndarray
    in_collision: np.ndarray

    def __len__(self) -> int:
        return len(self.distances)

    def __getitem__(self, i) -> DistanceResult:
        if np.ndim(self.distances[i]) != 0:
            raise BatchIndexError(f"index {i!r} does not select one configuration of a batch {self.distances.shape}")
        k = int(self.pair_index[i])
        return DistanceResult(
            float(self.distances[i]),
            self.pairs[k] if k >= 0 else None,
            readonly(self.points_a[i].copy()),
            readonly(self.points_b[i].copy()),
            bool(self.in_collision[i]),
        )


@dataclass(frozen=True, slots=True)
class PairDistances:
    """Signed distance of every checked pair: ``distances`` (..., P) [m], witnesses (..., P, 3), read-only."""

    pairs: tuple[tuple[str, str], ...]
    distances: np.ndarray
    points_a: np.ndarray
    points_b: np.ndarray
    in_collision: np.ndarray


@dataclass(frozen=True)
class GeometryReport:
    """What each link got, and what was left out.

    ``links``: per link :class:`LinkGeometry`; ``without_geometry``: links
    that are not protected at all; ``active_pairs`` / ``skipped_pairs``: the
    pair selection with reasons.
    """

    links: tuple[LinkGeometry, ...]
    without_geometry: tuple[str, ...]
    active_pairs: tuple[tuple[str, str], ...]
    skipped_pairs: tuple[SkippedPair, ...]

    def __str__(self) -> str:
        lines = []
        for g in self.links:
            kinds = ", ".join(g.kinds) or "-"
            extra = f"; {g.degenerate}" if g.degenerate else ""
            extra += "".join(f"; skipped {s}" for s in g.skipped)
            lines.append(f"{g.link:<28} {g.source:<9} {kinds}{extra}")
        lines.append(f"active pairs: {len(self.active_pairs)}")
        by_reason: dict[str, int] = {}
        for s in self.skipped_pairs:
            by_reason[s.reason.value] = by_reason.get(s.reason.value, 0) + 1
        lines.append("skipped pairs: " + ", ".join(f"{k} {v}" for k, v in sorted(by_reason.items())))
        if self.without_geometry:
            lines.append(f"links without geometry: {', '.join(self.without_geometry)}")
        return "\n".join(lines)




class CollisionChecker:
    """Exact self- and environment-collision checking for a URDF robot.

    Arguments (the first three are those of ``ManipulaPy.potential_field.CollisionChecker``):

    - ``urdf_path``: a URDF file (``str`` or path), or a :class:`RobotModel` already loaded. A
      missing file raises :class:`~fieldplan.errors.MissingFileError`.
    - ``backend``: the parser that reads the URDF: ``"builtin"`` (default), ``"urchin"`` or
      ``"pybullet"`` (optional extras, an ImportError naming the extra when absent).
    - ``load_meshes``: False skips mesh files (links with meshes only are then reported as
      without geometry).
    - ``package_dirs``: where ``package://NAME/...`` mesh URIs are looked up first: a folder, a
      list of folders, or a dict ``{NAME: folder}`` (then ``ROS_PACKAGE_PATH``,
      ``AMENT_PREFIX_PATH`` and the URDF's own folders; see docs/robots.md).
    - ``srdf``: an SRDF file or text whose ``<disable_collisions>`` pairs are not checked.
    - ``ignore_pairs``: more ``(link, link)`` pairs not to check (unknown names raise).
    - ``padding``: safety margin [m] >= 0: a pair collides when its clearance (signed distance)
      is at most ``padding + 1e-9``.
    - ``scene``: a :class:`fieldplan.Scene` of obstacles (also :meth:`set_scene`); its edits are
      picked up by the next query.
    - ``exclude_grandparent``: also skip pairs of links two joints apart.
    - ``joint_limits``: ``"raise"`` (default): a configuration outside the joint limits raises
      :class:`~fieldplan.errors.JointLimitError` naming the value and its joint; ``"ignore"``:
      the geometry is evaluated as given.
    - ``strict``: URDF and SRDF problems that otherwise warn are errors (see
      :func:`~fieldplan.robot.urdf.load_robot`, :func:`~fieldplan.robot.srdf.load_srdf`).
    - ``missing_meshes``: ``"error"`` (default) raises for a collision mesh that cannot be found;
      ``"fallback"`` drops it with a warning (builtin backend; see
      :func:`~fieldplan.robot.urdf.load_robot`).
    - ``link_triangles``: links checked as the triangles of their collision meshes (and boxes)
      instead of their hull, for grippers and hands whose hull fills the gap between the fingers:
      True for every mesh link, or link names (:attr:`triangle_links`). A closed link mesh is a
      solid, against convex bodies, triangle-mesh obstacles and other such links alike. Links
      left as hulls of more than :data:`~fieldplan.geometry.link_meshes.HULL_OVERSTATEMENT_WARNING`
      times their closed meshes' volume are named in a warning.
    - ``link_decomposition``: links checked as the union of convex pieces of their collision
      meshes and boxes, made by CoACD (extra ``decompose``) with ``decomposition``
      (:class:`~fieldplan.geometry.decomposition.CoacdParameters`) and cached on disk: True for
      every mesh link, or link names (:attr:`decomposed_links`, :attr:`link_pieces`). Faster than
      triangles and approximate (see :mod:`fieldplan.geometry.decomposition`); a link is checked
      one way, so naming it in both options is an error.
    """

    def __init__(
        self,
        urdf_path: str | PathLike | RobotModel,
        backend: str = "builtin",
        load_meshes: bool = True,
        *,
        package_dirs: PackageDirs = None,
        srdf: Any = None,
        ignore_pairs: Iterable[tuple[str, str]] = (),
        padding: float = 0.0,
        scene: Scene | None = None,
        exclude_grandparent: bool = False,
        joint_limits: Literal["raise", "ignore"] = "raise",
        strict: bool = False,
        missing_meshes: Literal["error", "fallback"] = "error",
        link_triangles: bool | Iterable[str] = False,
        link_decomposition: bool | Iterable[str] = False,
        decomposition: CoacdParameters | None = None,
    ):
        from ..robot.backends import load_robot_with
        from ..robot.srdf import load_srdf

        if isinstance(urdf_path, RobotModel):
            self.robot = urdf_path
        else:
            if not Path(urdf_path).is_file():
                raise MissingFileError(f"URDF file not found: {urdf_path}")
            self.robot = load_robot_with(backend, urdf_path, package_dirs, strict, missing_meshes)
        if not np.isfinite(padding) or padding < 0:
            raise ParameterError(f"padding must be a finite distance >= 0 m, got {padding!r}")
        _check_joint_limits(joint_limits)
        self.padding = float(padding)
        self._joint_limits = joint_limits
        self.load_meshes = load_meshes
        self.kinematics = self.robot.kinematics
        self.srdf = load_srdf(srdf, self.robot, strict=strict) if srdf is not None else None
        self._geometry = robot_geometry(self.robot, load_meshes)
        self.body_links: tuple[str, ...] = tuple(n for n, g in self._geometry.items() if g.has_geometry)
        self._convex_hulls: dict[str, ConvexHull] | None = None  # made on first use (scipy)
        centroids = []
        for name in self.body_links:  # each link's fine hull: its size and any degeneracy recorded
            g = self._geometry[name]
            vertices, why = hull_vertices(g.points())
            if why:
                log.warning("link %r: %s", name, why)
            self._geometry[name] = dataclasses.replace(g, degenerate=why, n_hull_vertices=len(vertices))
            centroids.append(vertices.mean(axis=0))
        #: (B, 3) centroid [m] of each body's hull vertices in its link frame (``body_links`` order).
        self.body_centroids: np.ndarray = readonly(np.array(centroids).reshape(-1, 3))
        srdf_pairs = [(p.link1, p.link2, p.reason) for p in self.srdf.disabled_pairs] if self.srdf else []
        self.pair_selection: PairSelection = select_pairs(
            self.robot,
            self.body_links,
            srdf_pairs=srdf_pairs,
            ignore_pairs=ignore_pairs,
            exclude_grandparent=exclude_grandparent,
        )
        #: Links checked as their triangles (``link_triangles``), in ``body_links`` order.
        self.triangle_links: tuple[str, ...] = self._mesh_links(link_triangles, "link_triangles")
        #: Links checked as convex pieces (``link_decomposition``), in ``body_links`` order.
        self.decomposed_links: tuple[str, ...] = self._mesh_links(link_decomposition, "link_decomposition")
        both = [n for n in self.decomposed_links if n in self.triangle_links]
        if both:
            raise ParameterError(f"links {both} are named in both link_triangles and link_decomposition; "
                                 "a link is checked one way")
        if decomposition is not None and not isinstance(decomposition, CoacdParameters):
            raise ParameterError(f"decomposition must be a CoacdParameters, got {decomposition!r}")
        #: Link name -> its convex pieces, each (n, 3) hull vertices [m] in the link frame.
        self.link_pieces: dict[str, tuple[np.ndarray, ...]] = {
            n: tuple(readonly(p) for p in decompose(*link_triangles_of(self.robot.link[n]), decomposition))
            for n in self.decomposed_links}
        # A decomposed link's body is the hull of its elements and its pieces: its bounds hold them.
        links = [list(self._geometry[n].elements) + ([ConvexElement.points(np.concatenate(self.link_pieces[n]))]
                                                     if n in self.link_pieces else [])
                 for n in self.body_links]
        self._robot_packed: PackedBodies | None = pack_bodies(links) if links else None
        checked: dict[int, tuple[str, ...]] = {}
        for r in self._robot_packed.reports if self._robot_packed is not None else ():
            checked[r.body] = checked.get(r.body, ()) + (describe_packed(r),)
        self._robot_bodies = self._robot_packed.native if self._robot_packed else _core.BodySet.concat([])
        for b, name in enumerate(self.body_links):
            if name in self.triangle_links:
                mesh = TriangleMesh(*link_triangles_of(self.robot.link[name]))
                self._robot_bodies = self._robot_bodies.with_mesh(b, mesh.vertices, mesh.faces, mesh.solid)
                checked[b] = (f"{len(mesh.faces)} triangles ({'solid' if mesh.solid else 'surface'})",)
            elif name in self.link_pieces:
                pieces = pack_bodies([[ConvexElement.points(p)] for p in self.link_pieces[name]]).native
                self._robot_bodies = self._robot_bodies.with_pieces(b, pieces)
                checked[b] = (f"{len(self.link_pieces[name])} convex pieces (CoACD)",)
        for b, name in enumerate(self.body_links):
            self._geometry[name] = dataclasses.replace(self._geometry[name], checked_as=checked[b])
        if load_meshes:
            self._warn_coarse_hulls()
        index = {n: i for i, n in enumerate(self.body_links)}
        self._self_pairs = np.array([[index[a], index[b]] for a, b in self.pair_selection.active],
                                    np.int32).reshape(-1, 2)
        self._reach = link_reach(self.kinematics, self.robot, self.body_spheres())
        self._native = self._new_world()
        self._lock = threading.Lock()  # one scene update at a time
        self._obstacle_cache: dict = {}  # shape -> its bodies (obstacle frame), clouds excepted
        self._layout: tuple | None = None  # what the native obstacles were built from (see _apply_scene)
        self._obstacles: list[Obstacle] = []  # as handed to the core, in its order
        self._index: dict[str, int] = {}  # obstacle name -> its index in the core
        self._applied: tuple = (None, None)  # (scene, its layout_version) the core holds
        self._names = PairNames(self.pair_selection.active, self.body_links, [])
        self._scene = None
        self.set_scene(scene)
        missing = [n for n, g in self._geometry.items() if not g.has_geometry]
        if missing:
            log.info("links without collision geometry (not checked): %s", ", ".join(missing))

    def _mesh_links(self, link_triangles, option: str) -> tuple[str, ...]:
        """The links option ``link_triangles`` (or ``link_decomposition``) names: True every link
        whose collision geometry is meshes (and boxes), False none, or an iterable of link names
        (each must have geometry)."""
        if link_triangles is True:
            return tuple(n for n in self.body_links if self._geometry[n].source == "collision"
                         and all(isinstance(c.geometry, (Mesh, UrdfBox)) for c in self.robot.link[n].collisions)
                         and any(isinstance(c.geometry, Mesh) for c in self.robot.link[n].collisions))
        if link_triangles is False or link_triangles is None:
            return ()
        if isinstance(link_triangles, str):
            link_triangles = (link_triangles,)
        try:
            names = set(link_triangles)
        except TypeError:
            raise ParameterError(f"{option} must be True, False or link names, got {link_triangles!r}") from None
        unknown = sorted(n for n in names if n not in self.body_links)
        if unknown:
            raise ParameterError(f"{option} names {unknown}, not links with collision geometry; "
                                 f"those are {list(self.body_links)}")
        return tuple(n for n in self.body_links if n in names)

    def _warn_coarse_hulls(self) -> None:
        """One warning naming the links checked as hulls far larger than their closed meshes."""
        coarse = []
        for name in self.body_links:
            if name in self.triangle_links or name in self.decomposed_links or self._geometry[name].source != "collision":
                continue
            link = self.robot.link[name]
            if not any(isinstance(c.geometry, Mesh) for c in link.collisions):
                continue
            ratio = hull_overstatement(link)
            if ratio is not None and ratio > HULL_OVERSTATEMENT_WARNING:
                coarse.append(f"{name!r} ({ratio:.1f}x)")
        if coarse:
            warn(f"link(s) {', '.join(coarse)} are checked as convex hulls of more than "
                 f"{HULL_OVERSTATEMENT_WARNING:g} times their meshes' volume; "
                 "CollisionChecker(..., link_triangles=[...]) checks them as their triangles (exact), "
                 "link_decomposition=[...] as convex pieces (CoACD: faster, approximate)")

    def _new_world(self) -> _core.CollisionWorld:
        """The core's world of the robot (no obstacles yet), refusing values outside the limits
        under joint_limits='raise'."""
        n = self.robot.n_dof
        if self._joint_limits == "raise":  # every value a query sees is checked against these
            lo, hi = self.robot.lower_limits - LIMIT_TOL, self.robot.upper_limits + LIMIT_TOL
        else:
            lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
        world = _core.CollisionWorld(
            self.kinematics.native,
            self._robot_bodies,
            self.kinematics.link_indices(self.body_links).astype(np.int32),
            self._self_pairs,
            np.asarray(lo, dtype=float).reshape(n),
            np.asarray(hi, dtype=float).reshape(n),
        )
        # the speed bounds of certified motion checks, made with the world so no check runs without
        world.set_reach(self._reach)
        return world

    @property
    def joint_limits(self) -> Literal["raise", "ignore"]:
        """'raise': a configuration outside the joint limits raises :class:`JointLimitError`;
        'ignore': its geometry is evaluated as given. Assignable; another value raises
        :class:`ParameterError`."""
        return self._joint_limits

    @joint_limits.setter
    def joint_limits(self, value: Literal["raise", "ignore"]) -> None:
        _check_joint_limits(value)
        if value == self._joint_limits:
            return
        with self._lock:
            self._joint_limits = value
            self._native = self._new_world()  # the core checks the limits: a world with the new ones
            self._layout, self._applied = None, (None, None)
        self.set_scene(self._scene)  # the obstacles again, into the new world

    # ------------------------------------------------------------ seed API

    @property
    def convex_hulls(self) -> dict[str, ConvexHull]:
        """Link name -> ``scipy.spatial.ConvexHull`` (link frame) of all its collision elements merged."""
        if self._convex_hulls is None:
            self._convex_hulls = self._create_convex_hulls()
        return self._convex_hulls

    def _create_convex_hulls(self) -> dict[str, ConvexHull]:
        """Link name -> ``ConvexHull`` (link frame) of all its collision elements merged."""
        return {name: fine_hull(self._geometry[name].points())[0] for name in self.body_links}

    @staticmethod
    def _transform_convex_hull(convex_hull: ConvexHull, transform) -> ConvexHull:
        """A new ``ConvexHull`` of ``convex_hull.points`` moved by the (4, 4) ``transform``."""
        from scipy.spatial import ConvexHull, QhullError

        T = np.asarray(transform, dtype=float)
        if T.shape != (4, 4) or not np.isfinite(T).all():
            raise ConfigurationError(f"transform must be a finite (4, 4) matrix, got shape {T.shape}")
        pts = convex_hull.points @ T[:3, :3].T + T[:3, 3]
        try:
            return ConvexHull(pts)
        except QhullError:
            return ConvexHull(pts, qhull_options="QJ")

    def check_collision(self, thetalist, *, scope: Scope = "all") -> bool:
        """True when configuration ``thetalist`` (n_dof,) or dict collides (self or world)."""
        self._refresh_world()
        code = native_scope(scope)
        return self._one(self._native.check_one, thetalist, "check_collision", code, self.padding)

    # ------------------------------------------------------------ scene

    def set_scene(self, scene) -> None:
        """Use ``scene`` (a :class:`fieldplan.Scene`, or None) for every later query."""
        self._scene = scene
        self._scene_version: int | None = -1
        self._refresh_world()

    @property
    def scene(self):
        return self._scene

    @property
    def scene_version(self) -> tuple[int, int] | None:
        """Changes whenever the obstacles may have (another scene, or an edit of this one); what
        caches of per-scene data compare. None without a scene."""
        scene = self._scene
        return None if scene is None else (id(scene), scene.version)

    def native_world(self) -> _core.CollisionWorld:
        """The core's world of this checker (robot bodies, pairs, obstacles), up to date with the
        scene: what the native planners, controllers and fields run on. Ask again before each use,
        so that a scene edit made since reaches the core."""
        self._refresh_world()
        return self._native

    def _refresh_world(self) -> None:
        """Bring the native obstacles up to date when the scene changed since the last query."""
        version = None if self._scene is None else self._scene.version
        if self._scene_version == version:
            return
        with self._lock:
            if self._scene_version != version:
                self._apply_scene()
                self._scene_version = version

    def _obstacle_bodies(self, shape) -> _core.BodySet:
        """The bodies of one obstacle shape in its own frame (one sphere per point of a cloud).

        A triangle mesh is one body holding its triangles and their hierarchy. Shapes other than
        clouds are cached: a scene rebuilt around them does not pack them
        again. Clouds are not (packing their spheres costs about as much as looking them up,
        and a cloud replaced at every tick would fill the cache).
        """
        if isinstance(shape, PointCloud):
            return _core.BodySet.spheres(shape.points, shape.radius)
        packed = self._obstacle_cache.get(shape)
        if packed is None:
            if isinstance(shape, TriangleMesh):  # one body: the triangles and their hierarchy
                packed = _core.BodySet.triangle_mesh(shape.vertices, shape.faces, shape.solid)
            else:
                packed = pack_bodies([shape.elements(np.eye(4))]).native
            self._obstacle_cache[shape] = packed
        return packed

    def _apply_scene(self) -> None:
        """Hand the scene's obstacles to the core.

        When only moves and replacements happened since the last update (the same scene, the
        same layout version), just the obstacles they name are updated in place. When the same
        obstacles (names, speed bounds) and allowed pairs remain, each obstacle given a new pose
        is moved in place and each given a new shape gets new bodies in place (in time linear in
        the obstacle bodies); otherwise every obstacle is handed over again, shapes other than
        clouds from a cache.
        """
        scene = self._scene
        if scene is not None and self._applied == (scene, scene.layout_version):
            self._update_obstacles(scene.updated_since(self._scene_version))
            return
        obstacles: list[Obstacle] = list(scene) if scene is not None else []
        # point clouds after the other obstacles: pairs list link-shape pairs, then link-point pairs
        obstacles.sort(key=lambda ob: isinstance(ob.shape, PointCloud))
        allowed: frozenset[tuple[str, str]] = scene.allowed if scene is not None else frozenset()
        layout = (tuple((ob.name, ob.max_speed, ob.max_acceleration) for ob in obstacles), allowed)
        if layout == self._layout:
            self._update_obstacles(obstacles)
        else:
            self._set_obstacles(obstacles, allowed)
            self._layout = layout
        self._applied = (scene, None if scene is None else scene.layout_version)

    def _update_obstacles(self, updated: list[Obstacle]) -> None:
        """Move in place, or give new bodies in place, each of ``updated`` that differs from the
        obstacle of its name the core holds."""
        reshaped = False
        for ob in updated:
            i = self._index[ob.name]
            old = self._obstacles[i]
            shape = ob.shape
            if shape is not old.shape:
                if isinstance(shape, PointCloud):  # straight into the core's storage
                    self._native.replace_obstacle_spheres(i, shape.points, shape.radius)
                    n_bodies = len(shape.points)
                else:
                    bodies = self._obstacle_bodies(shape)
                    self._native.replace_obstacle(i, bodies)
                    n_bodies = len(bodies)
                if not reshaped:
                    entries = list(self._names.entries)
                    reshaped = True
                entries[i] = dataclasses.replace(entries[i], n_bodies=n_bodies, cloud=isinstance(shape, PointCloud))
            if (ob.pose is not old.pose and ob.pose.tobytes() != old.pose.tobytes()) \
                    or ob.velocity is not old.velocity:  # bytes: cheapest compare
                self._native.move_obstacle(i, ob.pose, ob.velocity)
            self._obstacles[i] = ob
        if reshaped:
            self._names = PairNames(self.pair_selection.active, self.body_links, entries)

    def _set_obstacles(self, obstacles: list[Obstacle], allowed: frozenset[tuple[str, str]]) -> None:
        """Hand every obstacle to the core (in the given order), with the pairs ``allowed`` left out."""
        unknown = sorted({link for link, _ in allowed} - set(self.robot.link_names))
        if unknown:
            raise SceneError(
                f"scene allows unknown link(s) {unknown} to touch obstacles; links: {list(self.robot.link_names)}"
            )
        shapes = {ob.shape for ob in obstacles}
        self._obstacle_cache = {s: b for s, b in self._obstacle_cache.items() if s in shapes}
        links = self.body_links
        bodies = [self._obstacle_bodies(ob.shape) for ob in obstacles]
        entries = [
            ObstacleEntry(ob.name, len(b), isinstance(ob.shape, PointCloud),
                          np.array([k for k, link in enumerate(links) if (link, ob.name) not in allowed], np.int32))
            for ob, b in zip(obstacles, bodies)
        ]
        self._native.set_obstacles(
            bodies,
            np.array([ob.pose for ob in obstacles]).reshape(-1, 4, 4),
            np.array([ob.max_speed for ob in obstacles], dtype=float),
            np.array([np.inf if ob.max_acceleration is None else ob.max_acceleration for ob in obstacles], dtype=float),
            [e.checked for e in entries],
        )
        self._names = PairNames(self.pair_selection.active, links, entries)
        self._obstacles = obstacles
        self._index = {ob.name: i for i, ob in enumerate(obstacles)}

    def pairs(self, scope: Scope = "all") -> tuple[tuple[str, str], ...]:
        """The checked pairs (link-link, then link-obstacle) for ``scope``."""
        self._refresh_world()
        native_scope(scope)
        return self._names.names(scope)

    def pair_name(self, index: int, scope: Scope = "all") -> tuple[str, str]:
        """``pairs(scope)[index]``, without naming every pair (a point cloud has one per point and link)."""
        self._refresh_world()
        native_scope(scope)
        if not 0 <= index < self._names.count(scope):
            raise ParameterError(f"pair index {index} outside the {self._names.count(scope)} pairs of scope {scope!r}")
        return self._names.name(scope, index)

    def report(self) -> GeometryReport:
        """Per-link geometry, unprotected links and the pair selection with reasons."""
        self._refresh_world()
        links = tuple(self._geometry.values())
        return GeometryReport(
            links,
            tuple(g.link for g in links if not g.has_geometry),
            self._names.names("all"),
            self.pair_selection.skipped + self._names.skipped(),
        )

    # ------------------------------------------------------------ configurations

    def configurations(self, Q) -> np.ndarray:
        """float64 (..., n_dof) of ``Q`` (array-like or dict joint name -> values), checked: finite,
        and within the limits under joint_limits='raise'.

        Raises :class:`ConfigurationError` (or :class:`JointLimitError`) naming the value and its
        joint. The core checks every value it is given; callers of the native world run this when
        it refused one, for that error.
        """
        q = self.kinematics.as_configuration(Q)
        if self.joint_limits == "raise":
            lo, hi = self.robot.lower_limits, self.robot.upper_limits
            outside = (q < lo - LIMIT_TOL) | (q > hi + LIMIT_TOL)
            if outside.any():
                idx = tuple(int(i) for i in np.argwhere(outside)[0])
                j = idx[-1]
                raise JointLimitError(
                    f"q[{', '.join(map(str, idx))}] = {q[idx]:.6g} is outside the limits "
                    f"[{lo[j]:.6g}, {hi[j]:.6g}] of joint {self.robot.actuated_joint_names[j]!r}",
                    "to evaluate it anyway, make the checker with CollisionChecker(..., "
                    "joint_limits='ignore') or set checker.joint_limits = 'ignore'",
                )
        return q

    def configuration(self, q, what: str = "configuration") -> np.ndarray:
        """(n_dof,) float64 C array of one configuration ``q``, checked as :meth:`configurations`;
        an error's message starts with ``what``, the name of the argument."""
        try:
            return self._single(q, what)
        except ConfigurationError as exc:
            raise type(exc)(f"{what}: {exc}") from None

    def _single(self, q, query: str) -> np.ndarray:
        """(n_dof,) float64 C array of one configuration, checked (raises naming the bad value)."""
        q = self.configurations(q)
        if q.ndim != 1:
            raise ConfigurationError(f"{query} takes one configuration, got shape {q.shape}")
        return np.ascontiguousarray(q, dtype=np.float64)

    def _one(self, query, thetalist, name: str, *args):
        """A native single-configuration ``query``; the core checks a float64 array itself (the
        common case), anything else, or a value it refused, goes through :meth:`_single`, whose
        error names the value and its joint."""
        try:
            return query(thetalist, *args)
        except (TypeError, ValueError):  # ValueError: also the core's RefusedConfiguration
            pass  # raised below, outside this handler, so that tracebacks show our error alone
        return query(self._single(thetalist, name), *args)

    def _batch(self, Q) -> tuple[np.ndarray, tuple[int, ...]]:
        """(N, n_dof) C rows of ``Q`` (..., n_dof) and its leading shape (values not yet checked)."""
        q = self.kinematics.as_array(Q)
        lead = q.shape[:-1]
        rows = int(np.prod(lead))  # not -1: a robot without joints has n_dof = 0
        return np.ascontiguousarray(q.reshape(rows, self.robot.n_dof), dtype=np.float64), lead

    def _call(self, query, rows: np.ndarray, *args):
        """A native batch query on ``rows``; a refused value is named by :meth:`configurations`."""
        try:
            return query(rows, *args)
        except _core.RefusedConfiguration as exc:
            refused = str(exc)
        self.configurations(rows)  # raises naming the value; outside the handler, so alone in tracebacks
        raise ConfigurationError(refused)

    @staticmethod
    def _threads(parallel: bool) -> int:
        return _core.num_threads() if parallel else 1

    # ------------------------------------------------------------ queries

    def check_batch(self, Q, *, scope: Scope = "all", parallel: bool = False) -> np.ndarray:
        """(...,) bool: does each configuration of ``Q`` (..., n_dof) collide.

        ``parallel``: share the configurations among all threads (same answers).
        """
        self._refresh_world()
        code = native_scope(scope)
        rows, lead = self._batch(Q)
        hit = self._call(self._native.check, rows, code, self.padding, self._threads(parallel))
        return hit.reshape(lead)

    def colliding_pairs(self, thetalist, *, scope: Scope = "all") -> list[tuple[str, str]]:
        """The pairs (names) in collision at one configuration, in pair order."""
        self._refresh_world()
        code = native_scope(scope)
        q = self._single(thetalist, "colliding_pairs")
        hit = self._native.pair_collisions(q[None], code, self.padding)[0]
        return [self._names.name(scope, int(k)) for k in np.flatnonzero(hit)]

    def distance_batch(self, Q, *, scope: Scope = "all", parallel: bool = False) -> DistanceBatch:
        """Minimum signed distance of each configuration of ``Q`` (..., n_dof)."""
        self._refresh_world()
        code = native_scope(scope)
        rows, lead = self._batch(Q)
        d, k, pa, pb = self._call(self._native.min_distance, rows, code, self._threads(parallel))
        d = d.reshape(lead)
        return DistanceBatch(
            readonly(d), readonly(k.reshape(lead)), self._names.names(scope), readonly(pa.reshape(lead + (3,))),
            readonly(pb.reshape(lead + (3,))), readonly(d <= self.padding + CONTACT_TOL),
        )

    def distance(self, thetalist, *, scope: Scope = "all") -> DistanceResult:
        """Minimum signed distance [m] at one configuration, with its pair and witness points."""
        self._refresh_world()
        code = native_scope(scope)
        d, k, pa, pb = self._one(self._native.distance_one, thetalist, "distance", code)
        return frozen_record(DistanceResult, distance=d, pair=self._names.name(scope, k) if k >= 0 else None,
                             point_a=pa, point_b=pb, in_collision=d <= self.padding + CONTACT_TOL)

    def pair_distances(self, Q, *, scope: Scope = "all", cutoff=None, parallel: bool = False) -> PairDistances:
        """Signed distance of every checked pair at ``Q`` (..., n_dof): distances (..., P) [m].

        ``cutoff`` [m], a scalar or one value per pair: in a configuration
        where a pair's bounding spheres are farther apart than it, the pair
        is not evaluated and reports ``inf`` (its true distance exceeds the
        cutoff) with NaN witnesses. ``None`` evaluates every pair.
        """
        self._refresh_world()
        code = native_scope(scope)
        rows, lead = self._batch(Q)
        P = self._names.count(scope)
        if cutoff is not None:
            cutoff = np.ascontiguousarray(np.broadcast_to(np.asarray(cutoff, dtype=float), (P,)))
            if np.isnan(cutoff).any():
                raise ParameterError("cutoff must not be NaN")
        d, pa, pb = self._call(self._native.all_distances, rows, code, cutoff, self._threads(parallel))
        d = d.reshape(lead + (P,))
        return PairDistances(
            self._names.names(scope), readonly(d), readonly(pa.reshape(lead + (P, 3))),
            readonly(pb.reshape(lead + (P, 3))), readonly(d <= self.padding + CONTACT_TOL),
        )

    def clearance_radius(self, Q, rates, *, scope: Scope = "all") -> tuple[np.ndarray, np.ndarray]:
        """How far each configuration is certified free along a motion.

        ``Q`` (..., n_dof); ``rates`` (P,) > 0 [m per unit of motion]: a bound on
        how fast each pair of ``pairs(scope)`` can approach. Returns
        ``radius`` (...,) = ``min_p (d_p - padding - CONTACT_TOL) / rates_p``
        (<= 0 means in collision) and ``dmin`` (...,), the smallest distance
        evaluated exactly [m].
        """
        self._refresh_world()
        code = native_scope(scope)
        rows, lead = self._batch(Q)
        P = self._names.count(scope)
        rates = np.ascontiguousarray(rates, dtype=np.float64).reshape(-1)
        if rates.shape[0] != P or not np.all(np.isfinite(rates) & (rates > 0)):
            raise ShapeError(
                f"rates must be ({P},) finite and > 0 (one per pair of scope {scope!r}), got {rates.shape}"
            )
        radius, dmin = self._call(self._native.clearance, rows, code, rates, self.padding + CONTACT_TOL)
        return radius.reshape(lead), dmin.reshape(lead)

    def body_spheres(self) -> dict[str, tuple[np.ndarray, float]]:
        """Link name -> (centre (3,) in the link frame [m], radius [m]) of a sphere enclosing its body."""
        p = self._robot_packed
        if p is None:
            return {}
        return {n: (p.body_center[b].copy(), float(p.body_radius[b])) for b, n in enumerate(self.body_links)}

    def warm_up(self) -> float:
        """Nothing to prepare: the queries are compiled ahead of time. Returns 0.0 [s].

        Kept for code written against versions that compiled on first use.
        """
        return 0.0


_SCOPES = {scope.name.lower(): scope for scope in _core.Scope}


def _check_joint_limits(value) -> None:
    if not (isinstance(value, str) and value in ("raise", "ignore")):
        raise ParameterError(f"joint_limits must be 'raise' or 'ignore', got {value!r}")


def native_scope(scope) -> _core.Scope:
    """The core's :class:`Scope` of a scope name: 'all', 'self' or 'world' (else ParameterError)."""
    code = _SCOPES.get(scope) if isinstance(scope, str) else None
    if code is None:
        raise ParameterError(f"scope must be 'all', 'self' or 'world', got {scope!r}")
    return code


__all__ = [
    "CONTACT_TOL",
    "CollisionChecker",
    "DistanceBatch",
    "DistanceResult",
    "GeometryReport",
    "PairDistances",
]
