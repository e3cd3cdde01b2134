"""TriangleMesh: an obstacle checked as its triangles, concavities and holes kept.

The core builds a bounding-volume hierarchy over the triangles once (per shape object) and
checks each link hull against the triangles it cannot rule out. A *closed* mesh (every edge
shared by exactly two faces, oriented consistently) is a solid by default: a link wholly inside
it collides, and its signed distance is minus its distance to the surface. An open mesh (a
surface: a terrain, a sheet, a bowl without a lid) only has its triangles.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._arrays import readonly_copy
from ..errors import MeshLoadError, MeshNotFoundError, SceneError, ShapeError
from .convex import ConvexElement

__all__ = ["TriangleMesh", "is_closed"]


def is_closed(faces: np.ndarray) -> bool:
    """Is the mesh of ``faces`` (m, 3) closed: every directed edge once, and its reverse once?

    That is, every edge is shared by exactly two faces that traverse it in opposite directions
    (a watertight, consistently oriented surface).
    """
    f = np.asarray(faces, dtype=np.int64)
    n = int(f.max()) + 1 if f.size else 0
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    if np.any(directed[:, 0] == directed[:, 1]):
        return False  # a face repeating a vertex has an edge of one point
    key = directed[:, 0] * n + directed[:, 1]
    reverse = directed[:, 1] * n + directed[:, 0]
    unique, counts = np.unique(key, return_counts=True)
    if np.any(counts != 1):
        return False
    return bool(np.isin(reverse, unique, assume_unique=False).all())


def read_mesh_file(path, scale) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (n, 3) [file units] and faces (m, 3) of a mesh file trimesh reads (either may be
    empty), and ``scale`` (a number or 3 per-axis factors) as (3,). Raises
    :class:`~fieldplan.errors.MeshNotFoundError` for a missing file,
    :class:`~fieldplan.errors.MeshLoadError` for one trimesh cannot read and
    :class:`~fieldplan.errors.SceneError` for a scale that is not finite and non-zero."""
    import trimesh

    p = Path(path)
    if not p.is_file():
        raise MeshNotFoundError(f"mesh file not found: {p}")
    s = np.broadcast_to(np.asarray(scale, dtype=float), (3,))
    if not np.all(np.isfinite(s)) or np.any(s == 0):
        raise SceneError(f"mesh scale must be finite and non-zero, got {np.asarray(scale)}")
    try:
        loaded = trimesh.load(str(p), force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshLoadError(f"cannot read mesh {p}: {exc}") from exc
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=float).reshape(-1, 3)
    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))), dtype=np.int64).reshape(-1, 3)
    return vertices, faces, s


def _vertices(value) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError("TriangleMesh vertices must be an (n, 3) array of points [m]") from exc
    if v.ndim != 2 or v.shape[1] != 3:
        raise ShapeError(f"TriangleMesh vertices must have shape (n, 3), got {v.shape}")
    if v.shape[0] < 3:
        raise SceneError(f"TriangleMesh needs at least 3 vertices, got {v.shape[0]}")
    bad = np.argwhere(~np.isfinite(v).all(axis=1))
    if bad.size:
        raise SceneError(f"TriangleMesh vertex {int(bad[0, 0])} contains NaN or inf: {v[bad[0, 0]].tolist()}")
    return readonly_copy(v)


def _faces(value, n_vertices: int) -> np.ndarray:
    try:
        f = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ShapeError("TriangleMesh faces must be an (m, 3) array of vertex indices") from exc
    if f.ndim != 2 or f.shape[1] != 3:
        raise ShapeError(f"TriangleMesh faces must have shape (m, 3), got {f.shape}")
    if f.shape[0] == 0:
        raise SceneError("TriangleMesh needs at least one face")
    if not np.issubdtype(f.dtype, np.integer):
        raise ShapeError(f"TriangleMesh faces must be integers (vertex indices), got {f.dtype}")
    bad = np.argwhere(((f < 0) | (f >= n_vertices)).any(axis=1))
    if bad.size:
        k = int(bad[0, 0])
        raise SceneError(f"TriangleMesh face {k} {f[k].tolist()} names a vertex outside 0..{n_vertices - 1}")
    out = np.ascontiguousarray(f, dtype=np.int32)
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """Triangles ``faces`` (m, 3) over ``vertices`` (n, 3) [m] in the shape frame, checked exactly.

    ``solid``: whether the inside counts (a link wholly inside collides); None (the default)
    means "if the mesh is closed" (:attr:`closed`). ``solid=True`` on an open mesh raises
    :class:`~fieldplan.errors.SceneError` (its inside is not defined). Use
    :class:`~fieldplan.ConvexMesh` for the faster hull.
    """

    vertices: np.ndarray
    faces: np.ndarray
    solid: bool | None = None

    def __post_init__(self):
        v = _vertices(self.vertices)
        f = _faces(self.faces, len(v))
        closed = is_closed(f)
        solid = self.solid
        if solid is None:
            solid = closed
        elif not isinstance(solid, (bool, np.bool_)):
            raise SceneError(f"TriangleMesh solid must be True, False or None, got {solid!r}")
        elif solid and not closed:
            raise SceneError("TriangleMesh solid=True needs a closed mesh (every edge shared by two faces, "
                             "consistently oriented); this one is open: leave solid=None or False")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "solid", bool(solid))
        object.__setattr__(self, "_closed", closed)

    @property
    def closed(self) -> bool:
        """Every edge shared by exactly two faces in opposite directions (see :func:`is_closed`)."""
        return self._closed  # type: ignore[attr-defined]

    @classmethod
    def from_file(cls, path, scale=1.0, *, solid: bool | None = None) -> TriangleMesh:
        """The triangles of a mesh file (STL, OBJ, DAE, PLY: what trimesh reads), scaled by ``scale``.

        ``scale`` is a number or 3 per-axis factors (a mirroring one reverses the faces, so a
        closed mesh stays consistently oriented). Coincident vertices are merged (trimesh's
        processing), so an STL's separate triangles join into a closed mesh where they are one.
        Raises :class:`~fieldplan.errors.MeshNotFoundError` for a missing file and
        :class:`~fieldplan.errors.MeshLoadError` for one without triangles.
        """
        vertices, faces, s = read_mesh_file(path, scale)
        if len(faces) == 0:
            raise MeshLoadError(f"mesh {Path(path)} holds no triangles")
        if np.prod(np.sign(s)) < 0:
            faces = faces[:, ::-1]
        return cls(vertices * s, faces, solid)

    def elements(self, T: np.ndarray) -> list[ConvexElement]:
        """The hull of the vertices placed by ``T`` (4, 4): a bound of the mesh, for callers that
        need convex pieces (the collision core uses the triangles themselves)."""
        return [ConvexElement.points(self.vertices, T)]

    def world_vertices(self, T: np.ndarray) -> np.ndarray:
        """Vertices (n, 3) [m] placed by ``T`` (4, 4)."""
        return self.vertices @ T[:3, :3].T + T[:3, 3]
