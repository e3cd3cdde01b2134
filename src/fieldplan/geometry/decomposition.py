"""Convex decomposition of non-convex links with CoACD, cached on disk by the mesh's content.

A link whose hull fills a gap (a gripper's fingers, a hand) can be checked as the union of a
few convex pieces instead (``CollisionChecker(..., link_decomposition=...)``): each piece is a
convex body, as fast as a hull, and the union follows the mesh's shape. The pieces come from
CoACD (Wei et al., SIGGRAPH 2022; the ``coacd`` package, extra ``decompose``), a well-kept
implementation of approximate convex decomposition: fieldplan does not write its own.

What a decomposition guarantees and what it does not: CoACD is *approximate*. Each piece is the
convex hull of a part of the mesh cut by planes, so the union stays close to the mesh, within
about CoACD's concavity ``threshold`` (relative to the mesh's size) of it, but it is not the mesh:
the union may fill a shallow concavity or leave a thin sliver uncovered, and with ``preprocess``
on CoACD first remeshes the mesh on a voxel grid (``preprocess_resolution`` cells across), which
moves the surface by up to about a cell. For exact answers check the link as triangles
(``link_triangles``); the decomposition is the faster, approximate choice.

Decompositions are cached in :func:`cache_dir` (``$FIELDPLAN_CACHE_DIR``, else the platform's
user cache directory) under the SHA-256 of the mesh's vertices and faces, the parameters and
CoACD's version, so a second load costs a file read. Entries are written atomically (a temporary
file renamed into place); an entry that cannot be read, or whose recorded digest does not match
its arrays, is logged and recomputed; a cache that cannot be written is logged and skipped.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError, require

__all__ = ["CoacdParameters", "cache_dir", "decompose"]

log = logging.getLogger(__name__)

#: Bumped when the cache files' layout changes (old entries are then never read).
CACHE_FORMAT = 1


@dataclass(frozen=True)
class CoacdParameters:
    """CoACD's parameters (its names and defaults, except ``seed``, fixed for repeatable pieces).

    ``threshold``: concavity allowed in a piece, relative to the mesh's size (smaller: more,
    tighter pieces); ``max_convex_hull``: at most this many pieces (-1: no limit);
    ``preprocess``: "auto" (remesh only a mesh that is not manifold), "on" or "off";
    ``preprocess_resolution``: voxel cells across the mesh for that remesh; ``resolution``: surface
    samples for the concavity measure; ``mcts_*``: the cut search (fewer: faster, coarser).
    """

    threshold: float = 0.05
    max_convex_hull: int = -1
    preprocess: str = "auto"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    seed: int = 0

    def __post_init__(self):
        if not (np.isfinite(self.threshold) and 0.0 < self.threshold <= 1.0):
            raise ParameterError(f"CoacdParameters.threshold must lie in (0, 1], got {self.threshold!r}")
        if self.preprocess not in ("auto", "on", "off"):
            raise ParameterError(f"CoacdParameters.preprocess must be 'auto', 'on' or 'off', got {self.preprocess!r}")
        for name in ("preprocess_resolution", "resolution", "mcts_nodes", "mcts_iterations", "mcts_max_depth"):
            if int(getattr(self, name)) < 1:
                raise ParameterError(f"CoacdParameters.{name} must be >= 1, got {getattr(self, name)!r}")

    def coacd_arguments(self) -> dict:
        """Keyword arguments of ``coacd.run_coacd``."""
        return {"threshold": float(self.threshold), "max_convex_hull": int(self.max_convex_hull),
                "preprocess_mode": self.preprocess, "preprocess_resolution": int(self.preprocess_resolution),
                "resolution": int(self.resolution), "mcts_nodes": int(self.mcts_nodes),
                "mcts_iterations": int(self.mcts_iterations), "mcts_max_depth": int(self.mcts_max_depth),
                "seed": int(self.seed)}


def cache_dir() -> Path:
    """Where decompositions are cached: ``$FIELDPLAN_CACHE_DIR``, else the user cache directory
    (``$XDG_CACHE_HOME`` or ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS,
    ``%LOCALAPPDATA%`` on Windows) joined with ``fieldplan``; entries under ``coacd/``."""
    env = os.environ.get("FIELDPLAN_CACHE_DIR")
    if env:
        return Path(env)
    if sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    elif os.name == "nt":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "fieldplan"


def cache_key(vertices: np.ndarray, faces: np.ndarray, parameters: CoacdParameters, version: str) -> str:
    """SHA-256 (hex) of the mesh's content, the parameters and CoACD's version."""
    h = hashlib.sha256()
    h.update(f"fieldplan-coacd/{CACHE_FORMAT}/{version}/".encode())
    h.update(repr(sorted(dataclasses.asdict(parameters).items())).encode())
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
    return h.hexdigest()


def _digest(counts: np.ndarray, vertices: np.ndarray) -> str:
    return hashlib.sha256(counts.astype("<i8").tobytes() + vertices.astype("<f8").tobytes()).hexdigest()


def _read(path: Path, key: str) -> list[np.ndarray] | None:
    """The pieces of cache entry ``path``, None when it is absent or not a sound entry for ``key``."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            counts, vertices = np.asarray(z["counts"]), np.asarray(z["vertices"])
            ok = (str(z["key"]) == key and str(z["digest"]) == _digest(counts, vertices)
                  and counts.ndim == 1 and len(counts) > 0 and np.all(counts >= 4)
                  and vertices.shape == (int(counts.sum()), 3) and np.all(np.isfinite(vertices)))
    except Exception as exc:  # a truncated or foreign file: any reader error means recompute
        log.warning("decomposition cache entry %s cannot be read (%s); recomputing it", path, exc)
        return None
    if not ok:
        log.warning("decomposition cache entry %s does not match its digest; recomputing it", path)
        return None
    return np.split(vertices, np.cumsum(counts)[:-1])


def _write(path: Path, key: str, pieces: list[np.ndarray]) -> None:
    """Store ``pieces`` at ``path`` atomically (a temporary file renamed into place); a cache that
    cannot be written is logged, never raised."""
    counts = np.array([len(p) for p in pieces], dtype=np.int64)
    vertices = np.concatenate(pieces).astype(np.float64)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as f:
            tmp = f.name
            np.savez(f, key=np.array(key), counts=counts, vertices=vertices,
                     digest=np.array(_digest(counts, vertices)))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        log.warning("decomposition not cached at %s: %s", path, exc)
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


def _run_coacd(vertices: np.ndarray, faces: np.ndarray, parameters: CoacdParameters) -> list[np.ndarray]:
    """CoACD's pieces of the mesh, each its hull's vertices (n, 3) [m]."""
    from scipy.spatial import ConvexHull, QhullError

    coacd = require("coacd", "decompose")
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int32)),
                            **parameters.coacd_arguments())
    pieces = []
    for v, _ in parts:
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        try:
            v = v[ConvexHull(v).vertices]
        except (QhullError, ValueError):
            pass  # a flat piece: its points as they are (the core reduces them)
        if len(v) >= 4:
            pieces.append(np.ascontiguousarray(v))
    return pieces


def decompose(vertices, faces, parameters: CoacdParameters | None = None, *, cache: bool = True) -> list[np.ndarray]:
    """Convex pieces of the mesh ``vertices`` (V, 3) [m], ``faces`` (F, 3): a list of (n_i, 3)
    hull vertices, the mesh's frame. Cached on disk (see :func:`cache_dir`) unless ``cache`` is
    False. Raises :class:`~fieldplan.errors.OptionalDependencyError` naming the ``decompose``
    extra without CoACD, and :class:`~fieldplan.errors.ParameterError` when CoACD gives no piece."""
    parameters = parameters or CoacdParameters()
    coacd_version = _coacd_version()
    v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    key = cache_key(v, f, parameters, coacd_version)
    path = cache_dir() / "coacd" / f"{key}.npz"
    if cache:
        pieces = _read(path, key)
        if pieces is not None:
            return pieces
    pieces = _run_coacd(v, f, parameters)
    if not pieces:
        raise ParameterError(f"CoACD made no convex piece of a mesh of {len(f)} triangles")
    if cache:
        _write(path, key, pieces)
    return pieces


def _coacd_version() -> str:
    """The installed CoACD's version (raising, naming the extra, when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    require("coacd", "decompose")
    try:
        return version("coacd")
    except PackageNotFoundError:  # importable but not installed as a distribution
        return "unknown"
