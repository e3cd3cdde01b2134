"""Mesh files -> vertex arrays: STL (binary and ASCII) read here, other formats through trimesh.

Vertices are returned in the mesh file's own frame with the file's internal
node transforms (e.g. COLLADA ``<node><matrix>``) applied and then the URDF
``scale`` per axis; the ``<origin>`` of the geometry element is *not* applied
(callers place the element). Units are whatever the file holds, normally [m].
A scale with an odd number of negative factors mirrors the mesh; its triangles
are then re-wound so that they keep facing outwards.

Loads are cached (LRU) by resolved path, scale, file size and modification
time, so repeated loads are free; returned arrays are read-only.
"""

from __future__ import annotations

import logging
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MeshLoadError, MeshNotFoundError, ParameterError
from .parts import Mesh

__all__ = [
    "MESH_CACHE_SIZE",
    "clear_mesh_cache",
    "load_mesh",
    "load_mesh_vertices",
    "mesh_cache_info",
]

log = logging.getLogger(__name__)

#: Number of (path, scale) entries kept in the mesh cache.
MESH_CACHE_SIZE = 512


def _key(mesh: Mesh) -> tuple[str, tuple[float, float, float], int, int]:
    if not isinstance(mesh, Mesh):
        raise ParameterError(f"expected a Mesh geometry, got {type(mesh).__name__}")
    if mesh.path is None:
        raise MeshNotFoundError(
            f"mesh {mesh.filename!r} has no resolved path (the robot was loaded with resolve_meshes=False)"
        )
    path = Path(mesh.path)
    try:
        st = path.stat()
    except OSError as exc:
        raise MeshNotFoundError(
            f"mesh {mesh.filename!r}: file {str(path)!r} does not exist"
        ) from exc
    if not path.is_file():
        raise MeshNotFoundError(f"mesh {mesh.filename!r}: {str(path)!r} is not a file")
    scale = tuple(float(s) for s in mesh.scale)
    return str(path.resolve()), scale, st.st_size, st.st_mtime_ns  # type: ignore[return-value]


#: Bytes of a binary STL's header, of its triangle count, and of each triangle record.
_STL_HEADER, _STL_COUNT, _STL_TRIANGLE = 80, 4, 50
_STL_VERTEX = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")


def _read_stl(path: str, data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3), faces (m, 3)) of an STL file's bytes, shared corners merged."""
    head = _STL_HEADER + _STL_COUNT
    count = int.from_bytes(data[_STL_HEADER:head], "little") if len(data) >= head else -1
    if count >= 0 and len(data) == head + _STL_TRIANGLE * count:  # binary ("solid" may open its header)
        record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
        corners = np.frombuffer(data, record, count, head)["corners"].reshape(-1, 3)
    elif data.lstrip()[:5].lower() == b"solid":
        try:
            corners = np.array(_STL_VERTEX.findall(data), dtype=np.float64).reshape(-1, 3)
        except ValueError as exc:
            raise MeshLoadError(f"cannot read mesh file {path!r}: ASCII STL vertex that is not 3 numbers") from exc
        if len(corners) % 3:
            raise MeshLoadError(f"cannot read mesh file {path!r}: ASCII STL facet without 3 vertices")
    else:
        raise MeshLoadError(f"cannot read mesh file {path!r}: neither a binary nor an ASCII STL file")
    vertices, index = np.unique(corners.astype(np.float64), axis=0, return_inverse=True)
    return vertices, index.reshape(-1, 3).astype(np.int64)


def _read_with_trimesh(path: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Vertices and faces of each geometry of a mesh file, node transforms applied."""
    import trimesh

    try:
        scene: Any = trimesh.load(path, force="scene")  # a trimesh.Scene
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshLoadError(f"cannot read mesh file {path!r}: {type(exc).__name__}: {exc}") from exc
    verts, faces, offset = [], [], 0
    for node in scene.graph.nodes_geometry:
        T, geom_name = scene.graph[node]
        geom = scene.geometry.get(geom_name)
        v = np.asarray(getattr(geom, "vertices", np.empty((0, 3))), dtype=np.float64).reshape(-1, 3)
        if len(v) == 0:
            continue
        v = v @ np.asarray(T, dtype=np.float64)[:3, :3].T + np.asarray(T, dtype=np.float64)[:3, 3]
        f = getattr(geom, "faces", None)
        if f is not None and len(f):
            faces.append(np.asarray(f, dtype=np.int64).reshape(-1, 3) + offset)
        verts.append(v)
        offset += len(v)
    return verts, faces


@lru_cache(maxsize=MESH_CACHE_SIZE)
def _load(
    path: str, scale: tuple[float, float, float], size: int, mtime_ns: int
) -> tuple[np.ndarray, np.ndarray]:
    if path.lower().endswith(".stl"):  # the common case, without trimesh's import (about 0.5 s)
        try:
            data = Path(path).read_bytes()
        except OSError as exc:
            raise MeshLoadError(f"cannot read mesh file {path!r}: {exc}") from exc
        v, f = _read_stl(path, data)
        verts, faces = ([v], [f]) if len(v) else ([], [])
    else:
        verts, faces = _read_with_trimesh(path)
    if not verts:
        raise MeshLoadError(f"mesh file {path!r} holds no vertices")
    V = np.concatenate(verts) * np.asarray(scale, dtype=np.float64)
    if not np.all(np.isfinite(V)):
        raise MeshLoadError(f"mesh file {path!r} holds non-finite vertex coordinates")
    F = np.concatenate(faces) if faces else np.empty((0, 3), dtype=np.int64)
    if np.prod(np.sign(scale)) < 0:
        F = np.ascontiguousarray(F[:, ::-1])
    V.flags.writeable = False
    F.flags.writeable = False
    log.debug("loaded mesh %s: %d vertices, %d faces", path, len(V), len(F))
    return V, F


def load_mesh(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(n, 3)`` float64 (scaled, file frame) and triangle faces ``(m, 3)`` int64.

    Faces index into the vertices; point-cloud files give ``m = 0``. Both
    arrays are read-only and shared between calls. Raises
    :class:`MeshNotFoundError` (no path / missing file) or :class:`MeshLoadError`.
    """
    return _load(*_key(mesh))


def load_mesh_vertices(mesh: Mesh) -> np.ndarray:
    """Vertices ``(n, 3)`` float64 of ``mesh`` with node transforms and ``scale`` applied (read-only)."""
    return load_mesh(mesh)[0]


def clear_mesh_cache() -> None:
    """Forget every cached mesh."""
    _load.cache_clear()


def mesh_cache_info():
    """``functools`` cache statistics of the mesh loader (hits, misses, size)."""
    return _load.cache_info()
