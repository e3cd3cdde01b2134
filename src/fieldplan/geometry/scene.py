"""Environment obstacles: shapes, poses and a mutable, versioned :class:`Scene`.

All poses are ``T_world_obstacle`` (4, 4) homogeneous transforms in the
robot's base (planning) frame, lengths in [m]. Shapes are centred on their
own frame; round shapes (cylinder, capsule) run along the frame's z axis.

Quaternions are ``(x, y, z, w)`` (ROS / MoveIt order). One of norm within
:data:`QUATERNION_NORM_TOLERANCE` of 1 is normalised silently; any other norm
(including zero) raises :class:`~fieldplan.errors.SceneError`.

A scene turns into convex bodies with :meth:`Scene.to_bodies`: one body per
obstacle, except a :class:`PointCloud`, which gives one sphere body per point
(named ``"<name>[<i>]"``), and a :class:`TriangleMesh`, which the checker keeps as its
triangles (its body here is its hull, a bound for drawing and peers). Obstacle bodies are static: their elements are
placed directly in the world frame (the body frame *is* the world frame).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._arrays import readonly_copy
from .._checks import finite_real
from .._rotations import quaternion_rows
from ..errors import MeshLoadError, SceneError, ShapeError
from .convex import ConvexElement
from .triangle_mesh import TriangleMesh, read_mesh_file

__all__ = [
    "QUATERNION_NORM_TOLERANCE",
    "ROTATION_TOLERANCE",
    "Box",
    "Capsule",
    "ConvexMesh",
    "Cylinder",
    "Obstacle",
    "PointCloud",
    "Scene",
    "Shape",
    "Sphere",
    "TriangleMesh",
    "matrix_from_quaternion",
    "pose_from_position_quaternion",
]

#: A quaternion whose norm differs from 1 by less than this is normalised; otherwise it is rejected.
QUATERNION_NORM_TOLERANCE = 1e-3

#: Largest accepted ``max |R^T R - I|`` for the rotation block of a 4x4 pose.
ROTATION_TOLERANCE = 1e-6


# ----------------------------------------------------------------- helpers


def _positive(value, what: str) -> float:
    """A shape's size [m]: finite and > 0."""
    return finite_real(value, what, positive=True, error=SceneError)


def _points(value, what: str, *, allow_empty: bool) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{what} must be an (n, 3) array of points [m]") from exc
    if p.size == 0 and allow_empty:
        p = p.reshape(0, 3)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ShapeError(f"{what} must have shape (n, 3), got {p.shape}")
    if p.shape[0] == 0 and not allow_empty:
        raise SceneError(f"{what} needs at least one point")
    if not np.all(np.isfinite(p)):
        raise SceneError(f"{what} contains NaN or inf")
    return readonly_copy(p)


def _numbers(value, n: int, what: str, example: str) -> tuple[float, ...]:
    """``value`` as n finite floats, or SceneError naming ``what``."""
    try:  # a flat tuple or list of numbers (a pose per tick from a tracker) without numpy
        out = tuple(map(float, value)) if isinstance(value, (tuple, list)) else ()
    except (TypeError, ValueError):
        out = ()
    if len(out) != n:
        try:
            v = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise SceneError(f"{what} must be {n} numbers {example}, got {value!r}") from exc
        if v.shape != (n,):
            raise SceneError(f"{what} must be {n} numbers {example}, got {v.size}")
        out = tuple(v.tolist())
    if not all(map(math.isfinite, out)):
        raise SceneError(f"{what} contains NaN or inf: {list(out)}")
    return out


def _rotation_rows(q_xyzw) -> list[list[float]]:
    """Rows of the rotation matrix of ``q_xyzw`` after the norm rule (see matrix_from_quaternion)."""
    x, y, z, w = q = _numbers(q_xyzw, 4, "quaternion", "(x, y, z, w)")
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm == 0.0:
        raise SceneError("quaternion (0, 0, 0, 0) is not a rotation")
    if abs(norm - 1.0) >= QUATERNION_NORM_TOLERANCE:
        raise SceneError(
            f"quaternion {list(q)} has norm {norm:.6g}; expected 1 "
            f"(within {QUATERNION_NORM_TOLERANCE} it is normalised)"
        )
    return quaternion_rows(x, y, z, w)


def matrix_from_quaternion(q_xyzw) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion ``(x, y, z, w)`` after the norm rule.

    A norm within :data:`QUATERNION_NORM_TOLERANCE` of 1 is normalised; a zero,
    non-finite or clearly non-unit quaternion raises :class:`SceneError`.
    """
    return np.array(_rotation_rows(q_xyzw))


def pose_from_position_quaternion(position=(0.0, 0.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0)):
    """4x4 pose from a position (3,) [m] and a quaternion ``(x, y, z, w)`` (norm rule applies)."""
    p = _numbers(position, 3, "position", "[m]")
    r = _rotation_rows(quaternion)
    return np.array((*r[0], p[0], *r[1], p[1], *r[2], p[2], 0.0, 0.0, 0.0, 1.0)).reshape(4, 4)


def _validate_pose(pose) -> np.ndarray:
    try:
        T = np.asarray(pose, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"pose must be a (4, 4) transform, got {pose!r}") from exc
    if T.shape != (4, 4):
        raise ShapeError(f"pose must have shape (4, 4), got {T.shape}")
    if not np.isfinite(T).all():
        raise SceneError("pose contains NaN or inf")
    rows = T.tolist()  # scalar checks: a pose is validated at every Scene.move
    bottom = rows[3]
    if max(abs(bottom[0]), abs(bottom[1]), abs(bottom[2]), abs(bottom[3] - 1.0)) > 1e-12:
        raise SceneError(f"pose bottom row must be (0, 0, 0, 1), got {bottom}")
    (a, b, c, _), (d, e, f, _), (g, h, i, _) = rows[:3]
    err = max(abs(a * a + d * d + g * g - 1.0), abs(b * b + e * e + h * h - 1.0),  # |R^T R - I|
              abs(c * c + f * f + i * i - 1.0), abs(a * b + d * e + g * h),
              abs(a * c + d * f + g * i), abs(b * c + e * f + h * i))
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if err > ROTATION_TOLERANCE or det <= 0.0:
        raise SceneError(
            f"pose rotation is not a proper rotation (max |R^T R - I| = {err:.3g}, det = {det:.6g})"
        )
    return T


def _resolve_pose(pose, position, quaternion) -> np.ndarray:
    if pose is not None:
        if position is not None or quaternion is not None:
            raise SceneError("give either pose= or position=/quaternion=, not both")
        return _validate_pose(pose)
    return pose_from_position_quaternion(
        (0.0, 0.0, 0.0) if position is None else position,
        (0.0, 0.0, 0.0, 1.0) if quaternion is None else quaternion,
    )


# ------------------------------------------------------------------ shapes


@dataclass(frozen=True)
class Box:
    """Box of full side lengths ``size`` (3,) [m], centred on its frame."""

    size: tuple[float, float, float]

    def __post_init__(self):
        try:
            vals = tuple(self.size)
        except TypeError as exc:
            raise SceneError(f"Box size must be 3 side lengths [m], got {self.size!r}") from exc
        if len(vals) != 3:
            raise SceneError(f"Box size must be 3 side lengths [m], got {len(vals)}")
        object.__setattr__(self, "size", tuple(_positive(v, "Box size") for v in vals))

    def elements(self, T: np.ndarray) -> list[ConvexElement]:
        return [ConvexElement.box(self.size, T)]


@dataclass(frozen=True)
class Sphere:
    """Sphere of ``radius`` [m] centred on its frame."""

    radius: float

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, "Sphere radius"))

    def elements(self, T: np.ndarray) -> list[ConvexElement]:
        return [ConvexElement.sphere(self.radius, T)]


@dataclass(frozen=True)
class Cylinder:
    """Cylinder of ``radius`` [m] and full ``height`` [m] along its frame's z axis, centred."""

    radius: float
    height: float

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, "Cylinder radius"))
        object.__setattr__(self, "height", _positive(self.height, "Cylinder height"))

    def elements(self, T: np.ndarray) -> list[ConvexElement]:
        return [ConvexElement.cylinder(self.radius, self.height, T)]


@dataclass(frozen=True)
class Capsule:
    """Capsule: a segment of ``length`` [m] along z, centred, swept by a sphere of ``radius`` [m].

    The overall extent along z is ``length + 2 * radius``.
    """

    radius: float
    length: float

    def __post_init__(self):
        object.__setattr__(self, "radius", _positive(self.radius, "Capsule radius"))
        object.__setattr__(self, "length", _positive(self.length, "Capsule length"))

    def elements(self, T: np.ndarray) -> list[ConvexElement]:
        return [ConvexElement.capsule(self.radius, self.length, T)]


@dataclass(frozen=True, eq=False)
class ConvexMesh:
    """The convex hull of ``vertices`` (n, 3) [m] in the shape frame (n >= 1).

    Only the hull matters for collision: concave meshes are filled in.
    """

    vertices: np.ndarray

    def __post_init__(self):
        object.__setattr__(
            self, "vertices", _points(self.vertices, "ConvexMesh vertices", allow_empty=False)
        )

    @classmethod
    def from_file(cls, path, scale=1.0) -> ConvexMesh:
        """Vertices of a mesh file (any format trimesh reads), multiplied by ``scale``.

        ``scale`` is a number or 3 per-axis factors. Raises
        :class:`~fieldplan.errors.MeshNotFoundError` for a missing file and
        :class:`~fieldplan.errors.MeshLoadError` for one without vertices.
        """
        vertices, _, s = read_mesh_file(path, scale)
        if vertices.shape[0] == 0:
            raise MeshLoadError(f"mesh {Path(path)} holds no vertices")
        return cls(vertices * s)

    def elements(self, T: np.ndarray) -> list[ConvexElement]:
        return [ConvexElement.points(self.vertices, T)]


@dataclass(frozen=True, eq=False)
class PointCloud:
    """Points (n, 3) [m] in the shape frame, each inflated to a sphere of ``radius`` [m].

    Every point becomes its own sphere body (see :meth:`Scene.to_bodies`); the
    checker packs them in one step and finds the ones near a link through a
    bounding-volume tree, so queries cost in proportion to the points near
    the robot. Dense clouds are worth downsampling (e.g. one point per voxel
    of about ``radius``). An empty cloud is allowed and contributes no body.
    """

    points: np.ndarray
    radius: float

    def __post_init__(self):
        object.__setattr__(
            self, "points", _points(self.points, "PointCloud points", allow_empty=True)
        )
        object.__setattr__(self, "radius", _positive(self.radius, "PointCloud radius"))

    def elements(self, T: np.ndarray) -> list[ConvexElement]:
        """One sphere element per point; :meth:`Scene.to_bodies` makes each its own body."""
        centres = self.points @ T[:3, :3].T + T[:3, 3]
        out = []
        for c in centres:
            Tc = np.eye(4)
            Tc[:3, 3] = c
            out.append(ConvexElement.sphere(self.radius, Tc))
        return out


Shape = Box | Sphere | Cylinder | Capsule | ConvexMesh | TriangleMesh | PointCloud
_SHAPE_TYPES = (Box, Sphere, Cylinder, Capsule, ConvexMesh, TriangleMesh, PointCloud)

_NAME_RESERVED = re.compile(r"[\[\]]")


# --------------------------------------------------------------- obstacles


def _velocity(name: str, velocity) -> np.ndarray:
    """A read-only (3,) finite velocity [m/s], or a SceneError naming the obstacle."""
    try:
        v = np.array(velocity, dtype=float)
    except (TypeError, ValueError):
        v = np.full(1, np.nan)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise SceneError(f"obstacle {name!r}: velocity must be 3 finite values [m/s], got {velocity!r}")
    v.flags.writeable = False
    return v


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A named shape placed at ``pose`` = ``T_world_obstacle`` (4, 4), read-only.

    ``max_speed`` [m/s] bounds how fast any point of the obstacle moves (0: static). Motions
    certified over a time (the :class:`~fieldplan.ReactiveController`'s steps) treat the obstacle
    as grown by ``max_speed`` times that time, which holds every place it can reach meanwhile.
    ``max_acceleration`` [m/s^2] bounds how fast the velocity of any of its points changes (None:
    no bound declared); with it the controller bounds the obstacle's future as its estimated
    motion plus what the bounds allow (docs/reactive.md). ``velocity`` (3,) [m/s]: a tracker's
    measurement of its velocity at this pose (None: estimated from its poses), given to
    :meth:`Scene.move`.
    """

    name: str
    shape: Shape
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    max_speed: float = 0.0
    max_acceleration: float | None = None
    velocity: np.ndarray | None = None

    def __post_init__(self):
        _check_name(self.name)
        speed = self.max_speed
        if isinstance(speed, bool) or not isinstance(speed, (int, float, np.floating, np.integer)) \
                or not np.isfinite(speed) or speed < 0:
            raise SceneError(f"obstacle {self.name!r}: max_speed must be a finite speed >= 0 m/s, got {speed!r}")
        object.__setattr__(self, "max_speed", float(speed))
        accel = self.max_acceleration
        if accel is not None:
            if isinstance(accel, bool) or not isinstance(accel, (int, float, np.floating, np.integer)) \
                    or not np.isfinite(accel) or accel < 0:
                raise SceneError(f"obstacle {self.name!r}: max_acceleration must be a finite acceleration"
                                 f" >= 0 m/s^2 or None, got {accel!r}")
            object.__setattr__(self, "max_acceleration", float(accel))
        if self.velocity is not None:
            object.__setattr__(self, "velocity", _velocity(self.name, self.velocity))
        if not isinstance(self.shape, _SHAPE_TYPES):
            raise SceneError(
                f"obstacle {self.name!r}: shape must be one of "
                f"{', '.join(t.__name__ for t in _SHAPE_TYPES)}, got {type(self.shape).__name__}"
            )
        try:
            T = _validate_pose(self.pose)
        except (SceneError, ShapeError) as exc:
            raise type(exc)(f"obstacle {self.name!r}: {exc}") from exc
        object.__setattr__(self, "pose", readonly_copy(T))

    def _placed(self, pose: np.ndarray, velocity: np.ndarray | None = None) -> Obstacle:
        """This obstacle at ``pose`` (4, 4), validated by the caller, with a tracker's ``velocity``
        (validated by the caller) or none: nothing else is checked again."""
        ob = object.__new__(Obstacle)
        ob.__dict__.update(self.__dict__, pose=readonly_copy(pose), velocity=velocity)
        return ob

    @property
    def position(self) -> np.ndarray:
        """Translation (3,) [m] of :attr:`pose`."""
        return self.pose[:3, 3].copy()

    def elements(self) -> list[ConvexElement]:
        """Convex elements of this obstacle placed in the world frame."""
        return self.shape.elements(np.array(self.pose))


def _check_name(name) -> None:
    if not isinstance(name, str) or not name:
        raise SceneError(f"obstacle name must be a non-empty string, got {name!r}")
    if _NAME_RESERVED.search(name):
        raise SceneError(
            f"obstacle name {name!r} may not contain '[' or ']' "
            "(reserved for the bodies of point clouds)"
        )


# ------------------------------------------------------------------- scene


class Scene:
    """A mutable set of named obstacles plus the (link, obstacle) pairs allowed to touch.

    Every mutation (:meth:`add`, :meth:`move`, :meth:`replace`, :meth:`remove`, :meth:`allow`,
    :meth:`disallow`, :meth:`clear`) increments :attr:`version`, so a collision
    checker can cache its packed arrays and rebuild them only when the version
    changed; :attr:`layout_version` counts only those that change the set of
    obstacles or the allowed pairs, and :meth:`updated_since` names the obstacles
    moved or replaced after a version, so a checker updates just those. Queries never modify the scene. Iteration yields
    :class:`Obstacle` s in insertion order.
    """

    def __init__(self, obstacles: Iterable[Obstacle] = ()):
        self._obstacles: dict[str, Obstacle] = {}
        self._allowed: set[tuple[str, str]] = set()
        self._version = 0
        self._layout_version = 0
        # name -> version of its last add, move or replace, oldest first
        self._stamps: dict[str, int] = {}
        for ob in obstacles:
            if not isinstance(ob, Obstacle):
                raise SceneError(f"Scene() takes Obstacle records, got {type(ob).__name__}")
            self._insert(ob)

    # -------------------------------------------------------------- queries

    @property
    def version(self) -> int:
        """Incremented by every mutation."""
        return self._version

    @property
    def layout_version(self) -> int:
        """Incremented by every mutation but :meth:`move` and :meth:`replace`."""
        return self._layout_version

    def updated_since(self, version: int) -> list[Obstacle]:
        """The obstacles added, moved or replaced after :attr:`version` was ``version``, the most
        recently updated first, in time proportional to their number."""
        out = []
        for name in reversed(self._stamps):
            if self._stamps[name] <= version:
                break
            out.append(self._obstacles[name])
        return out

    @property
    def names(self) -> tuple[str, ...]:
        """Obstacle names in insertion order."""
        return tuple(self._obstacles)

    @property
    def allowed(self) -> frozenset[tuple[str, str]]:
        """``(link_name, obstacle_name)`` pairs allowed to touch."""
        return frozenset(self._allowed)

    def get(self, name: str) -> Obstacle:
        """The obstacle called ``name``; :class:`SceneError` listing known names if absent."""
        return self._lookup(name, "get")

    def __len__(self) -> int:
        return len(self._obstacles)

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(list(self._obstacles.values()))

    def __contains__(self, name) -> bool:
        return name in self._obstacles

    def __repr__(self) -> str:
        return f"Scene({len(self)} obstacles, version={self._version})"

    def to_bodies(self) -> list[tuple[str, list[ConvexElement]]]:
        """Convex bodies of all obstacles, in world coordinates.

        One ``(name, [element])`` per obstacle, except that a
        :class:`PointCloud` called ``name`` gives one single-sphere body per
        point, named ``f"{name}[{i}]"``.
        """
        bodies: list[tuple[str, list[ConvexElement]]] = []
        for ob in self._obstacles.values():
            elems = ob.elements()
            if isinstance(ob.shape, PointCloud):
                bodies.extend((f"{ob.name}[{i}]", [e]) for i, e in enumerate(elems))
            else:
                bodies.append((ob.name, elems))
        return bodies

    def body_owner(self, body_name: str) -> str:
        """Obstacle name a body of :meth:`to_bodies` belongs to (``"pc[3]"`` -> ``"pc"``)."""
        base = body_name.split("[", 1)[0]
        self._lookup(base, "body_owner")
        return base

    def allowed_body_pairs(self) -> frozenset[tuple[str, str]]:
        """:attr:`allowed` expanded to the body names of :meth:`to_bodies`."""
        out: set[tuple[str, str]] = set()
        for link, obstacle in self._allowed:
            ob = self._obstacles[obstacle]
            if isinstance(ob.shape, PointCloud):
                out.update((link, f"{obstacle}[{i}]") for i in range(len(ob.shape.points)))
            else:
                out.add((link, obstacle))
        return frozenset(out)

    def copy(self) -> Scene:
        """An independent scene with the same obstacles, allowed pairs and version."""
        new = Scene(self._obstacles.values())
        new._allowed = set(self._allowed)
        new._version = self._version
        new._layout_version = self._layout_version
        new._stamps = dict(self._stamps)
        return new

    # ------------------------------------------------------------ mutations

    def add(
        self, name: str, shape: Shape, pose=None, *, position=None, quaternion=None, max_speed: float = 0.0,
        max_acceleration: float | None = None,
    ) -> Obstacle:
        """Add ``shape`` as obstacle ``name`` and return its record.

        Place it with ``pose`` (4, 4), or with ``position`` (3,) [m] and/or
        ``quaternion`` (x, y, z, w); nothing means the identity. ``max_speed``
        [m/s]: the obstacle's declared speed bound (0: static); ``max_acceleration``
        [m/s^2]: its declared acceleration bound (None: none; see :class:`Obstacle`).
        A name already in the scene raises :class:`SceneError`.
        """
        T = self._pose_for(name, pose, position, quaternion)
        ob = Obstacle(name, shape, T, max_speed, max_acceleration)
        self._insert(ob)
        self._layout_version += 1
        return self._update(ob)

    def move(self, name: str, pose=None, *, position=None, quaternion=None, velocity=None) -> Obstacle:
        """Give obstacle ``name`` a new pose (same arguments as :meth:`add`) and, from a tracker,
        its ``velocity`` (3,) [m/s] there (None: the controller estimates it from the poses).

        A checker using this scene updates the obstacle in place at its next
        query: no other obstacle is packed again.
        """
        old = self._lookup(name, "move")
        v = None if velocity is None else _velocity(name, velocity)
        return self._update(old._placed(self._pose_for(name, pose, position, quaternion), v))

    def replace(self, name: str, shape: Shape) -> Obstacle:
        """Give obstacle ``name`` the new ``shape``, keeping its pose, speed bound and allowed pairs.

        A checker using this scene gives the obstacle its new bodies in place at its next query,
        in time linear in the obstacle bodies: a sensor's :class:`PointCloud` can be replaced at
        every control tick (``scene.replace("cloud", PointCloud(points, 0.01))``).
        """
        old = self._lookup(name, "replace")
        return self._update(Obstacle(name, shape, old.pose, old.max_speed, old.max_acceleration))

    def _update(self, ob: Obstacle) -> Obstacle:
        """``ob`` in place of the obstacle of its name (validated by its constructor)."""
        self._obstacles[ob.name] = ob
        self._version += 1
        self._stamps.pop(ob.name, None)
        self._stamps[ob.name] = self._version
        return ob

    def remove(self, name: str) -> Obstacle:
        """Remove obstacle ``name`` (and its allowed pairs); return the removed record."""
        ob = self._lookup(name, "remove")
        del self._obstacles[name]
        del self._stamps[name]
        self._allowed = {p for p in self._allowed if p[1] != name}
        self._version += 1
        self._layout_version += 1
        return ob

    def clear(self) -> None:
        """Remove every obstacle and allowed pair."""
        self._obstacles.clear()
        self._stamps.clear()
        self._allowed.clear()
        self._version += 1
        self._layout_version += 1

    def allow(self, link_name: str, obstacle_name: str) -> None:
        """Let ``link_name`` touch ``obstacle_name`` (the checker validates link names)."""
        if not isinstance(link_name, str) or not link_name:
            raise SceneError(f"link name must be a non-empty string, got {link_name!r}")
        self._lookup(obstacle_name, "allow")
        self._allowed.add((link_name, obstacle_name))
        self._version += 1
        self._layout_version += 1

    def disallow(self, link_name: str, obstacle_name: str) -> None:
        """Undo :meth:`allow`; a pair that was not allowed raises :class:`SceneError`."""
        pair = (link_name, obstacle_name)
        if pair not in self._allowed:
            raise SceneError(f"pair {pair!r} is not in the allowed pairs")
        self._allowed.discard(pair)
        self._version += 1
        self._layout_version += 1

    # -------------------------------------------------------------- private

    def _insert(self, ob: Obstacle) -> None:
        if ob.name in self._obstacles:
            raise SceneError(f"obstacle {ob.name!r} is already in the scene")
        self._obstacles[ob.name] = ob
        self._stamps[ob.name] = self._version

    def _lookup(self, name: str, action: str) -> Obstacle:
        try:
            return self._obstacles[name]
        except (KeyError, TypeError):
            known = ", ".join(repr(n) for n in self._obstacles) or "none"
            raise SceneError(f"cannot {action} unknown obstacle {name!r}; known: {known}") from None

    @staticmethod
    def _pose_for(name, pose, position, quaternion) -> np.ndarray:
        try:
            return _resolve_pose(pose, position, quaternion)
        except (SceneError, ShapeError) as exc:
            raise type(exc)(f"obstacle {name!r}: {exc}") from exc
