"""The same collision problem handed to pinocchio + coal, for oracle tests and benchmarks.

:class:`CoalPeer` mirrors a :class:`~fieldplan.collision.CollisionChecker`:
every link body becomes one ``coal`` shape attached to the link's pinocchio
frame (a primitive when the body is one primitive, else a ``coal.Convex`` of
the body's hull), every obstacle a shape on the universe (a
:class:`~fieldplan.TriangleMesh` a ``coal.BVHModelOBBRSS`` of its triangles;
coal sees only its surface, never its inside), and exactly the
checker's active pairs become pinocchio collision pairs. Requires the
``test`` extra (``pin`` and ``coal``).

A body of several elements at least one of which is round (a sphere,
cylinder or capsule beside a box, say) has no exact coal shape: coal gets the
hull of sampled surface points, which lies inside the true body. Such bodies
are listed in :attr:`CoalPeer.sampled_bodies`; coal's distances to them are
upper bounds of the true ones.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from ..errors import FieldplanError, require
from ..geometry.convex import ElementKind
from ..geometry.hulls import element_points
from ..geometry.triangle_mesh import TriangleMesh

_POLYTOPES = (ElementKind.POINTS, ElementKind.BOX)


def coal_mesh(mesh):
    """A ``coal.BVHModelOBBRSS`` of a :class:`~fieldplan.TriangleMesh`'s triangles (its frame)."""
    coal = require("coal", "test")
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(mesh.faces), len(mesh.vertices))
    model.addVertices(np.ascontiguousarray(mesh.vertices, dtype=float))
    model.addTriangles(np.ascontiguousarray(mesh.faces, dtype=np.int64))
    model.endModel()
    return model


def is_exact_in_coal(elements) -> bool:
    """True when :func:`coal_shape` gives coal the body itself, not a sampled hull of it."""
    return len(elements) == 1 or all(e.kind in _POLYTOPES for e in elements)


def coal_shape(elements):
    """(coal geometry, (4, 4) placement in the body frame) of a body's element list."""
    coal = require("coal", "test")
    if len(elements) == 1 and elements[0].kind != ElementKind.POINTS:
        el = elements[0]
        p = el.params
        shape = {
            ElementKind.SPHERE: lambda: coal.Sphere(p[0]),
            ElementKind.BOX: lambda: coal.Box(*(2 * p)),
            ElementKind.CYLINDER: lambda: coal.Cylinder(p[0], 2 * p[1]),
            ElementKind.CAPSULE: lambda: coal.Capsule(p[0], 2 * p[1]),
        }[el.kind]()
        return shape, el.T_body_elem
    pts = np.concatenate([element_points(e) for e in elements])
    hull = ConvexHull(pts)
    v = coal.StdVec_Vec3s()
    for p in pts[hull.vertices]:
        v.append(np.ascontiguousarray(p))
    return coal.Convex.convexHull(v, False, ""), np.eye(4)


class CoalPeer:
    """pinocchio ``Model``/``GeometryModel`` matching ``checker`` (self pairs and obstacles).

    ``gjk_tolerance``/``epa_tolerance``: coal's distance tolerances; the
    defaults (1e-6) stop GJK up to ~1e-6 m above the true distance, so the
    oracle tests tighten them. ``sampled_bodies``: the bodies coal holds as a
    sampled hull (see the module docstring).
    """

    def __init__(self, checker, scope: str = "all", *, gjk_tolerance=None, epa_tolerance=None):
        pin = require("pinocchio", "test")
        if checker.robot.source is None:
            raise FieldplanError("CoalPeer needs a checker loaded from a URDF file")
        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(checker.robot.source))
        self.data = self.model.createData()
        self.geom = pin.GeometryModel()
        index = {}
        geometry = {g.link: g for g in checker.report().links}
        packed_elements = {n: geometry[n].elements for n in checker.body_links}
        self.sampled_bodies: frozenset[str] = frozenset(
            n for n, elements in packed_elements.items() if not is_exact_in_coal(elements)
        )
        for name, elements in packed_elements.items():
            fid = self.model.getFrameId(name)
            frame = self.model.frames[fid]
            shape, T = coal_shape(elements)
            placement = frame.placement * pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())
            index[name] = self.geom.addGeometryObject(
                pin.GeometryObject(name, frame.parentJoint, fid, placement, shape)
            )
        #: obstacle name -> (geometry index, its placement in the obstacle's frame), for :meth:`move`
        self._obstacle_frames: dict[str, tuple[int, np.ndarray]] = {}
        #: point cloud name -> (geometry index, centre (3,) in the cloud's frame) of each of its spheres
        self._cloud_points: dict[str, list[tuple[int, np.ndarray]]] = {}
        if checker.scene is not None:
            sampled = set(self.sampled_bodies)
            for name, elements in checker.scene.to_bodies():
                mesh = checker.scene.get(name).shape if name in checker.scene else None
                if isinstance(mesh, TriangleMesh):
                    shape, T = coal_mesh(mesh), checker.scene.get(name).pose
                else:
                    if not is_exact_in_coal(elements):
                        sampled.add(name)
                    shape, T = coal_shape(elements)
                placement = pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())
                index[name] = self.geom.addGeometryObject(pin.GeometryObject(name, 0, 0, placement, shape))
                if name in checker.scene:
                    self._obstacle_frames[name] = (index[name], np.linalg.inv(checker.scene.get(name).pose) @ T)
                else:  # a point of a cloud: its sphere's centre in the cloud's frame
                    owner = checker.scene.body_owner(name)
                    local = np.linalg.inv(checker.scene.get(owner).pose) @ T[:, 3]
                    self._cloud_points.setdefault(owner, []).append((index[name], local[:3]))
            self.sampled_bodies = frozenset(sampled)
        self.pairs = checker.pairs(scope)
        for a, b in self.pairs:
            self.geom.addCollisionPair(pin.CollisionPair(index[a], index[b]))
        self.geom_data = pin.GeometryData(self.geom)
        for req in self.geom_data.distanceRequests:  # None keeps coal's defaults
            if gjk_tolerance is not None:
                req.gjk_tolerance = gjk_tolerance
            if epa_tolerance is not None:
                req.epa_tolerance = epa_tolerance
        self._q_map = _q_map(pin, self.model, checker.robot)

    def move(self, name: str, pose: np.ndarray) -> None:
        """Place obstacle ``name`` at world pose ``pose`` (4, 4); a point cloud's spheres all move
        with it (each placed at ``pose`` applied to its centre in the cloud's frame)."""
        if name in self._cloud_points:
            R, t, eye = pose[:3, :3], pose[:3, 3], np.eye(3)
            objects = self.geom.geometryObjects
            for i, c in self._cloud_points[name]:
                objects[i].placement = self.pin.SE3(eye, R @ c + t)
            return
        i, frame = self._obstacle_frames[name]
        T = pose @ frame
        self.geom.geometryObjects[i].placement = self.pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """pinocchio ``q`` (nq,) of a fieldplan configuration (n_dof,)."""
        out = np.zeros(self.model.nq)
        for idx_q, nq, src, mult, offset in self._q_map:
            v = mult * q[src] + offset
            if nq == 2:
                out[idx_q], out[idx_q + 1] = np.cos(v), np.sin(v)
            else:
                out[idx_q] = v
        return out

    def in_collision(self, q_pin: np.ndarray) -> bool:
        """pinocchio ``computeCollisions`` stopping at the first colliding pair."""
        return bool(self.pin.computeCollisions(self.model, self.data, self.geom, self.geom_data, q_pin, True))

    def min_distance(self, q_pin: np.ndarray) -> tuple[float, tuple[str, str]]:
        """pinocchio ``computeDistances``: (minimum signed distance [m], its pair)."""
        k = self.pin.computeDistances(self.model, self.data, self.geom, self.geom_data, q_pin)
        return self.geom_data.distanceResults[k].min_distance, self.pairs[k]

    def pair_distances(self, q_pin: np.ndarray) -> np.ndarray:
        """(P,) signed distance of every pair, in the checker's pair order."""
        self.pin.computeDistances(self.model, self.data, self.geom, self.geom_data, q_pin)
        return np.array([r.min_distance for r in self.geom_data.distanceResults])


def _q_map(pin, model, robot):
    """(idx_q, nq, our index, multiplier, offset) per pinocchio joint driven by our q."""
    ours = {n: i for i, n in enumerate(robot.actuated_joint_names)}
    out = []
    for jid in range(1, model.njoints):
        name = model.names[jid]
        joint = robot.joint.get(name)
        if joint is None:
            raise FieldplanError(f"pinocchio joint {name!r} is not in the fieldplan model")
        if joint.mimic is not None:
            src, mult, offset = ours[joint.mimic.joint], joint.mimic.multiplier, joint.mimic.offset
        else:
            src, mult, offset = ours[name], 1.0, 0.0
        out.append((model.joints[jid].idx_q, model.joints[jid].nq, src, mult, offset))
    return out


def dense_trajectory_clearance(peer: CoalPeer, run, *, step: float = 1e-3, obstacles_held: bool = False) -> np.ndarray:
    """(T - 1,) least signed distance [m] coal finds over each tick of a scenario ``run``
    (:class:`~fieldplan.app.scenarios.ScenarioRun`), sampled so that between samples no joint
    turns more than ``step`` [rad] and no obstacle moves more than ``step`` [m]; the arm moves
    linearly from tick to tick, each obstacle along its true trajectory (``obstacles_held``:
    held where it is at the tick's start, as the controller's reported clearance assumes).
    """
    scenario = run.scenario
    out = np.empty(len(run.times) - 1)
    pose = np.eye(4)
    for k in range(len(run.times) - 1):
        t0, t1 = run.times[k], run.times[k + 1]
        a, b = run.Q[k], run.Q[k + 1]
        travel = 0.0 if obstacles_held else max(
            (np.linalg.norm(ob.position(t1) - ob.position(t0)) for ob in scenario.obstacles), default=0.0)
        n = max(1, int(np.ceil(max(np.abs(b - a).max(), travel) / step)))
        best = np.inf
        for s in np.linspace(0.0, 1.0, n + 1):
            t = t0 if obstacles_held else t0 + s * (t1 - t0)
            for ob in scenario.obstacles:
                pose[:3, 3] = ob.position(t)
                peer.move(ob.name, pose)
            best = min(best, peer.min_distance(peer.configuration(a + s * (b - a)))[0])
        out[k] = best
    return out
