"""The collision checker: a drop-in for ``ManipulaPy.potential_field.CollisionChecker``.

One convex body per link (see :mod:`fieldplan.geometry.hulls`), active pairs from the
allowed-collision rules (see :mod:`fieldplan.geometry.acm`), an optional scene of
obstacles, and exact compiled convex-convex tests (see :mod:`fieldplan.collision.kernels`).

Collision rule: a pair collides when its signed distance is at most
``padding + CONTACT_TOL``; the boolean queries and the distances use the
same rule, so touching counts as collision.

Joint limits: with ``joint_limits="raise"`` (default) a configuration outside
the limits (beyond ``LIMIT_TOL``) raises :class:`JointLimitError` naming the
joint; ``"ignore"`` evaluates the geometry as given. Nothing is clipped.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from . import batch, kernels
from ..geometry.acm import PairSelection, SkippedPair, SkipReason, select_pairs
from ..geometry.convex import PackedBodies, concat_packed, pack_bodies, pack_spheres
from ..errors import ConfigurationError, JointLimitError, ParameterError, SceneError, ShapeError
from ..geometry.hulls import LinkGeometry, element_points, fine_hull, robot_geometry
from ..robot.model import RobotModel
from ..geometry.scene import PointCloud

log = logging.getLogger(__name__)

#: Distance [m] at or below ``padding + CONTACT_TOL`` counts as collision.
CONTACT_TOL = kernels.CONTACT_TOL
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


@dataclass(frozen=True)
class DistanceBatch:
    """Minimum signed distances of N configurations.

    ``distances`` (N,) [m]; ``pair_index`` (N,) into ``pairs`` (-1: no pair);
    ``points_a``/``points_b`` (N, 3) world witnesses [m]; ``in_collision`` (N,).
    """

    distances: np.ndarray
    pair_index: np.ndarray
    pairs: tuple[tuple[str, str], ...]
    points_a: np.ndarray
    points_b: np.ndarray
    in_collision: np.ndarray

    def __len__(self) -> int:
        return len(self.distances)

    def __getitem__(self, i: int) -> DistanceResult:
        k = int(self.pair_index[i])
        return DistanceResult(
            float(self.distances[i]),
            self.pairs[k] if k >= 0 else None,
            self.points_a[i].copy(),
            self.points_b[i].copy(),
            bool(self.in_collision[i]),
        )


@dataclass(frozen=True)
class PairDistances:
    """Signed distance of every checked pair: ``distances`` (..., P) [m], witnesses (..., P, 3)."""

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

    ``urdf_path``: a URDF file (or a :class:`RobotModel`); ``backend``:
    "builtin", "urchin" or "pybullet" (parser used to read it);
    ``load_meshes``: False skips mesh files (mesh-only links are reported as
    without geometry); ``srdf``: SRDF file or text whose ``disable_collisions``
    are honoured; ``ignore_pairs``: extra ``(link, link)`` pairs to skip;
    ``padding``: safety margin [m]; ``scene``: a :class:`fieldplan.Scene`;
    ``exclude_grandparent``: also skip links two joints apart.
    """

    def __init__(
        self,
        urdf_path,
        backend: str = "builtin",
        load_meshes: bool = True,
        *,
        package_dirs=None,
        srdf=None,
        ignore_pairs: Iterable[tuple[str, str]] = (),
        padding: float = 0.0,
        scene=None,
        exclude_grandparent: bool = False,
        joint_limits: Literal["raise", "ignore"] = "raise",
    ):
        from ..robot.backends import load_robot_with
        from ..robot.srdf import load_srdf

        if isinstance(urdf_path, RobotModel):
            self.robot = urdf_path
        else:
            if not Path(urdf_path).is_file():
                raise FileNotFoundError(f"URDF file not found: {urdf_path}")
            self.robot = load_robot_with(backend, urdf_path, package_dirs=package_dirs)
        if not np.isfinite(padding) or padding < 0:
            raise ParameterError(f"padding must be a finite distance >= 0 m, got {padding!r}")
        if joint_limits not in ("raise", "ignore"):
            raise ParameterError(f"joint_limits must be 'raise' or 'ignore', got {joint_limits!r}")
        self.padding = float(padding)
        self.joint_limits = joint_limits
        self.load_meshes = load_meshes
        self.kinematics = self.robot.kinematics
        self.srdf = load_srdf(srdf, self.robot) if srdf is not None else None
        self._geometry = robot_geometry(self.robot, load_meshes)
        self.convex_hulls: dict[str, ConvexHull] = self._create_convex_hulls()
        self.body_links: tuple[str, ...] = tuple(n for n, g in self._geometry.items() if g.has_geometry)
        srdf_pairs = [(p.link1, p.link2, p.reason) for p in self.srdf.disabled_pairs] if self.srdf else []
        self.pair_selection: PairSelection = select_pairs(
            self.robot,
            self.body_links,
            srdf_pairs=srdf_pairs,
            ignore_pairs=ignore_pairs,
            exclude_grandparent=exclude_grandparent,
        )
        self._body_link_index = self.kinematics.link_indices(self.body_links)
        # the links' hulls and support tables, packed once; a scene change packs its obstacles
        links = [self._geometry[n].elements for n in self.body_links]
        self._robot_packed: PackedBodies | None = pack_bodies(links) if links else None
        # (2, n_dof) bounds the batch drivers check every value against, per joint_limits rule
        n = self.robot.n_dof
        self._bounds = {
            "raise": np.array([self.robot.lower_limits - LIMIT_TOL, self.robot.upper_limits + LIMIT_TOL]).reshape(2, n),
            "ignore": np.array([np.full(n, -np.inf), np.full(n, np.inf)]).reshape(2, n),
        }
        self._lock = threading.Lock()  # the drivers' reusable buffers serve one query at a time
        self._scene = None
        self.set_scene(scene)
        missing = [n for n, g in self._geometry.items() if not g.has_geometry]
        if missing:
            log.info("links without collision geometry (not checked): %s", ", ".join(missing))

    # ------------------------------------------------------------ seed API

    def _create_convex_hulls(self) -> dict[str, ConvexHull]:
        """Link name -> ``ConvexHull`` (link frame) of all its collision elements merged."""
        hulls = {}
        for name, g in self._geometry.items():
            if not g.has_geometry:
                continue
            points = np.concatenate([element_points(e) for e in g.elements])
            hull, why = fine_hull(points)
            if why:
                log.warning("link %r: %s", name, why)
            self._geometry[name] = LinkGeometry(
                g.link, g.source, g.elements, g.kinds, g.skipped, why, len(hull.vertices)
            )
            hulls[name] = hull
        return hulls

    @staticmethod
    def _transform_convex_hull(convex_hull: ConvexHull, transform) -> ConvexHull:
        """A new ``ConvexHull`` of ``convex_hull.points`` moved by the (4, 4) ``transform``."""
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
        q = self._configuration(thetalist)  # named as given: q[j], not q[0, j]
        if q.ndim != 1:
            raise ConfigurationError(f"check_collision takes one configuration, got shape {q.shape}")
        return bool(self.check_batch(q[None], scope=scope)[0])

    # ------------------------------------------------------------ scene

    def set_scene(self, scene) -> None:
        """Use ``scene`` (a :class:`fieldplan.Scene`, or None) for every later query."""
        self._scene = scene
        self._scene_version = None
        self._refresh_world()

    @property
    def scene(self):
        return self._scene

    def _refresh_world(self) -> None:
        """(Re)pack obstacles and the pair arrays when the scene changed."""
        version = None if self._scene is None else self._scene.version
        if self._scene_version == version and hasattr(self, "_packed"):
            return
        self._scene_version = version
        bodies = []  # obstacles other than point clouds
        names = list(self.body_links)
        obstacle_T = []
        world_pairs: list[tuple[str, str]] = []
        skipped_world: list[SkippedPair] = []
        world_idx = np.zeros((0, 2), dtype=np.int64)
        cloud_parts = []
        if self._scene is not None:
            unknown = sorted({link for link, _ in self._scene.allowed} - set(self.robot.link_names))
            if unknown:
                raise SceneError(
                    f"scene allows unknown link(s) {unknown} to touch obstacles; "
                    f"links: {list(self.robot.link_names)}"
                )
            allowed = self._scene.allowed
            obstacles = list(self._scene)
            clouds = [k for k, ob in enumerate(obstacles) if isinstance(ob.shape, PointCloud)]
            owner = []  # scene index of the obstacle each body comes from
            for k, ob in enumerate(obstacles):
                if k not in clouds:
                    bodies.append(ob.elements())  # world coordinates
                    names.append(ob.name)
                    owner.append(np.array([k]))
            for k in clouds:
                ob = obstacles[k]
                n = len(ob.shape.points)
                if n:
                    T = ob.pose
                    cloud_parts.append(pack_spheres(ob.shape.points @ T[:3, :3].T + T[:3, 3], ob.shape.radius))
                    names.extend(f"{ob.name}[{i}]" for i in range(n))
                    owner.append(np.full(n, k))
            n_links = len(self.body_links)
            links = self.body_links
            may_touch = np.array([[(link, ob.name) in allowed for link in links] for ob in obstacles], bool)
            touch = may_touch[np.concatenate(owner)] if owner else np.zeros((0, n_links), bool)
            skipped_world = [
                SkippedPair(links[i], names[n_links + j], SkipReason.ALLOWED) for j, i in np.argwhere(touch).tolist()
            ]
            jj, ii = np.nonzero(~touch)
            world_idx = np.stack([ii, jj + n_links], axis=1)
            world_pairs = [(links[i], names[n_links + j]) for j, i in zip(jj.tolist(), ii.tolist())]
            obstacle_T = [np.eye(4)] * (len(names) - n_links)
        parts = [self._robot_packed] if self._robot_packed is not None else []
        parts += ([pack_bodies(bodies)] if bodies else []) + cloud_parts
        self._packed: PackedBodies | None = concat_packed(parts) if parts else None
        self.body_names = tuple(names)
        index = {n: i for i, n in enumerate(self.body_links)}
        self._obstacle_T = np.array(obstacle_T, dtype=float).reshape(-1, 4, 4)
        self._pairs = {
            "self": self.pair_selection.active,
            "world": tuple(world_pairs),
        }
        self._pairs["all"] = self._pairs["self"] + self._pairs["world"]
        self_idx = [[index[a], index[b]] for a, b in self._pairs["self"]]
        self._pair_idx = {
            "self": np.array(self_idx, dtype=np.int64).reshape(-1, 2),
            "world": np.asarray(world_idx, dtype=np.int64).reshape(-1, 2),
        }
        self._pair_idx["all"] = np.concatenate([self._pair_idx["self"], self._pair_idx["world"]])
        self._skipped_world = tuple(skipped_world)
        self._plans = {}
        self._buffers = {}
        if self._packed is not None:
            links, arrays = self._body_link_index, self._packed.arrays
            boxes = batch.body_boxes(arrays, len(links), self._obstacle_T)
            make = partial(batch.make_plan, arrays, links, self._obstacle_T, obb=boxes)
            world = make(self._pair_idx["world"])
            self._plans = {
                "self": make(self._pair_idx["self"]),
                "world": world,
                "all": make(self._pair_idx["all"], tree_from=world),  # the same static bodies: one tree
            }

    def _query(self, driver, Q, key: str, *args, **kwargs):
        """``driver`` (a :mod:`fieldplan.collision.batch` entry point) on ``Q`` with the plan of scope ``key``.

        The drivers' buffers (static bodies filled in, one slot per thread)
        are made once per scene and scope, and again only for more threads,
        not per call: with a large point cloud, making them costs far more
        than a query.
        """
        with self._lock:
            threads = batch.threads_for(kwargs.get("parallel", False), len(Q))
            buf = self._buffers[key] = batch.ensure_buffers(self._buffers.get(key), threads, self.kinematics.arrays,
                                                            self._packed.arrays, self._plans[key])
            try:
                return driver(Q, self.kinematics.arrays, self._packed.arrays, self._plans[key], *args, buf=buf,
                              bounds=self._bounds[self.joint_limits], **kwargs)
            except ConfigurationError:
                self._configuration(Q)  # raises the error that names the value
                raise

    def pairs(self, scope: Scope = "all") -> tuple[tuple[str, str], ...]:
        """The checked pairs (link-link, then link-obstacle) for ``scope``."""
        self._refresh_world()
        return self._pairs[_scope(scope)]

    def report(self) -> GeometryReport:
        """Per-link geometry, unprotected links and the pair selection with reasons."""
        self._refresh_world()
        links = tuple(self._geometry.values())
        return GeometryReport(
            links,
            tuple(g.link for g in links if not g.has_geometry),
            self._pairs["all"],
            self.pair_selection.skipped + self._skipped_world,
        )

    # ------------------------------------------------------------ batch queries

    def _configuration(self, q) -> np.ndarray:
        """float64 (..., n_dof) of ``q``, checked: finite, and within the limits under joint_limits='raise'.

        The queries leave this check to their compiled drivers, which make
        it as they copy each configuration in; this one runs when a driver
        refused some value (to name it) or when no driver runs (:meth:`_batch`).
        """
        q = self.kinematics.as_configuration(q)
        if self.joint_limits == "raise":
            lo, hi = self.robot.lower_limits, self.robot.upper_limits
            outside = (q < lo - LIMIT_TOL) | (q > hi + LIMIT_TOL)
            if outside.any():
                idx = tuple(int(i) for i in np.argwhere(outside)[0])
                j = idx[-1]
                raise JointLimitError(
                    f"q[{', '.join(map(str, idx))}] = {q[idx]:.6g} is outside the limits "
                    f"[{lo[j]:.6g}, {hi[j]:.6g}] of joint {self.robot.actuated_joint_names[j]!r} "
                    "(pass joint_limits='ignore' to evaluate anyway)"
                )
        return q

    def _batch(self, Q, key: str) -> np.ndarray:
        """(N, n_dof) rows of ``Q`` for a query of scope ``key``. The query's driver checks the
        values; a scope without pairs runs no driver, so they are checked here."""
        q = self.kinematics.as_array(Q)
        if len(self._pair_idx[key]) == 0:
            self._configuration(q)
        return self._as_rows(q)

    def _as_rows(self, q: np.ndarray) -> np.ndarray:
        """(N, n_dof) writable C array (a read-only one would compile another kernel signature)."""
        rows = int(np.prod(q.shape[:-1]))  # not -1: a robot without joints has n_dof = 0
        return np.require(q.reshape(rows, self.robot.n_dof), np.float64, "CW")

    def check_batch(self, Q, *, scope: Scope = "all", parallel: bool = False) -> np.ndarray:
        """(N,) bool: does each configuration of ``Q`` (N, n_dof) collide."""
        self._refresh_world()
        key = _scope(scope)
        Q = self._batch(Q, key)
        if len(self._pair_idx[key]) == 0:
            return np.zeros(len(Q), dtype=bool)
        return self._query(batch.any_collision, Q, key, self.padding, parallel=parallel)

    def colliding_pairs(self, thetalist, *, scope: Scope = "all") -> list[tuple[str, str]]:
        """The pairs (names) in collision at one configuration, in pair order."""
        self._refresh_world()
        q = self._configuration(thetalist)
        if q.ndim != 1:
            raise ConfigurationError(f"colliding_pairs takes one configuration, got shape {q.shape}")
        key = _scope(scope)
        if not self._pairs[key]:
            return []
        hit = self._query(batch.pair_collisions, self._as_rows(q), key, self.padding)[0]
        return [p for p, h in zip(self._pairs[key], hit) if h]

    def distance_batch(self, Q, *, scope: Scope = "all", parallel: bool = False) -> DistanceBatch:
        """Minimum signed distance of each configuration of ``Q`` (N, n_dof)."""
        self._refresh_world()
        key = _scope(scope)
        Q = self._batch(Q, key)
        pairs = self._pair_idx[key]
        n = len(Q)
        d = np.full(n, np.inf)
        k = np.full(n, -1, dtype=np.int64)
        pa, pb = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
        if len(pairs):
            d, k, pa, pb = self._query(batch.min_distance, Q, key, parallel=parallel)
        return DistanceBatch(d, k, self._pairs[key], pa, pb, d <= self.padding + CONTACT_TOL)

    def distance(self, thetalist, *, scope: Scope = "all") -> DistanceResult:
        """Minimum signed distance [m] at one configuration, with its pair and witness points."""
        q = self._configuration(thetalist)  # named as given: q[j], not q[0, j]
        if q.ndim != 1:
            raise ConfigurationError(f"distance takes one configuration, got shape {q.shape}")
        return self.distance_batch(q[None], scope=scope)[0]

    def pair_distances(self, Q, *, scope: Scope = "all", cutoff=None) -> PairDistances:
        """Signed distance of every checked pair at ``Q`` (n_dof,) or (N, n_dof).

        ``cutoff`` [m], a scalar or one value per pair: in a configuration
        where a pair's bounding spheres are farther apart than it, the pair
        is not evaluated and reports ``inf`` (its true distance exceeds the
        cutoff) with NaN witnesses. ``None`` evaluates every pair.
        """
        self._refresh_world()
        q = self.kinematics.as_array(Q)
        single = q.ndim == 1
        key = _scope(scope)
        Q = self._batch(q, key)
        P = len(self._pair_idx[key])
        if cutoff is not None:
            cutoff = np.broadcast_to(np.asarray(cutoff, dtype=float), (P,))
            if np.isnan(cutoff).any():
                raise ParameterError("cutoff must not be NaN")
        if P:
            d, pa, pb = self._query(batch.all_distances, Q, key, cutoff=cutoff)
        else:
            d, pa, pb = np.full((len(Q), 0), np.inf), np.full((len(Q), 0, 3), np.nan), np.full((len(Q), 0, 3), np.nan)
        if single:
            d, pa, pb = d[0], pa[0], pb[0]
        return PairDistances(self._pairs[key], d, pa, pb, d <= self.padding + CONTACT_TOL)

    def clearance_radius(self, Q, rates, *, scope: Scope = "all") -> tuple[np.ndarray, np.ndarray]:
        """How far each configuration is certified free along a motion.

        ``Q`` (N, n_dof); ``rates`` (P,) > 0 [m per unit of motion]: a bound on
        how fast each pair of ``pairs(scope)`` can approach. Returns
        ``radius`` (N,) = ``min_p (d_p - padding - CONTACT_TOL) / rates_p``
        (<= 0 means in collision) and ``dmin`` (N,), the smallest distance
        evaluated exactly [m].
        """
        self._refresh_world()
        key = _scope(scope)
        Q = self._batch(Q, key)
        P = len(self._pair_idx[key])
        rates = np.ascontiguousarray(rates, dtype=np.float64).reshape(-1)
        if rates.shape[0] != P or not np.all(np.isfinite(rates) & (rates > 0)):
            raise ShapeError(f"rates must be ({P},) finite and > 0 (one per pair of scope {key!r}), got {rates.shape}")
        if P == 0:
            return np.full(len(Q), np.inf), np.full(len(Q), np.inf)
        return self._query(batch.clearance_radius, Q, key, rates, self.padding + CONTACT_TOL)

    def body_spheres(self) -> dict[str, tuple[np.ndarray, float]]:
        """Link name -> (centre (3,) in the link frame [m], radius [m]) of a sphere enclosing its body."""
        self._refresh_world()
        a = self._packed.arrays if self._packed is not None else None
        return {n: (a.body_center[b].copy(), float(a.body_radius[b])) for b, n in enumerate(self.body_links)}

    def warm_up(self) -> float:
        """Compile (or load from numba's cache) the queries the planner uses; returns the time [s].

        Those are :meth:`distance_batch`, :meth:`pair_distances`,
        :meth:`clearance_radius`, forward kinematics and the point
        Jacobians. The first call in a fresh install compiles them (about a
        minute on 2 cores); later calls and later processes take
        milliseconds. :func:`fieldplan.plan` calls it before its time budget
        starts. Other queries compile on their first use.
        """
        import time

        t0 = time.perf_counter()
        lo, hi = self.robot.lower_limits, self.robot.upper_limits
        q = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)[None]
        self.distance_batch(q)
        self.pair_distances(q, cutoff=0.1)
        P = len(self.pairs("all"))
        if P:
            self.clearance_radius(q, np.ones(P))
        self.kinematics.fk(q)
        if self.body_links:
            self.kinematics.points_and_jacobians(q, [self.body_links[0]], np.zeros((1, 3)))
        return time.perf_counter() - t0


def _scope(scope: str) -> str:
    if scope not in ("all", "self", "world"):
        raise ParameterError(f"scope must be 'all', 'self' or 'world', got {scope!r}")
    return scope


__all__ = [
    "CONTACT_TOL",
    "CollisionChecker",
    "DistanceBatch",
    "DistanceResult",
    "GeometryReport",
    "PairDistances",
]
