"""The core's 3-D convex hull (quickhull), against qhull (scipy) on real meshes and made-up point sets:
a closed surface holding every point, the same hull as qhull's, and qhull where it gives up."""

from __future__ import annotations

import glob

import numpy as np
import pytest
from conftest import erd_path
from scipy.spatial import ConvexHull

from fieldplan import _core
from fieldplan.geometry.convex import HULL_MAX_TOLERANCE, HULL_TOLERANCE, _reduce_points, solid_hull
from fieldplan.robot.meshes import _read_stl


def _mesh_points(folder: str, pattern: str) -> list[np.ndarray]:
    files = sorted(glob.glob(str(erd_path(folder) / pattern)))
    assert files, (folder, pattern)
    return [np.unique(_read_stl(f, open(f, "rb").read())[0], axis=0) for f in files]


def _check_hull(P: np.ndarray) -> None:
    """The core's hull of P is closed, holds every point within its tolerance, and spans the
    same solid as qhull's hull of P."""
    scale = np.abs(P).max()
    status, vertices, triangles, tol = _core.convex_hull(P, HULL_TOLERANCE * scale, HULL_MAX_TOLERANCE * scale)
    assert status is _core.HullStatus.SOLID and tol <= HULL_MAX_TOLERANCE * scale * (1 + 1e-9)
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    directed = set(map(tuple, edges.tolist()))
    assert len(directed) == len(edges) and all((b, a) in directed for a, b in directed)
    assert set(np.unique(triangles).tolist()) == set(vertices.tolist())
    ours, ref = ConvexHull(P[vertices]), ConvexHull(P)
    # every point inside ours (qhull's facets of our vertices), ours inside qhull's, same volume
    assert (P @ ours.equations[:, :3].T + ours.equations[:, 3]).max() <= 10 * tol
    assert (P[vertices] @ ref.equations[:, :3].T + ref.equations[:, 3]).max() <= 10 * tol
    assert ours.volume == pytest.approx(ref.volume, rel=1e-9)
    # every qhull vertex is one of ours or within the tolerance of our surface
    missing = sorted(set(ref.vertices.tolist()) - set(vertices.tolist()))
    assert not missing or (P[missing] @ ours.equations[:, :3].T + ours.equations[:, 3]).max(axis=1).min() >= -10 * tol


@pytest.mark.parametrize("folder", ["panda_description/meshes/collision", "ur_description/meshes/ur5/collision"])
def test_hulls_of_robot_meshes_match_qhull(folder):
    for P in _mesh_points(folder, "*.stl"):
        _check_hull(P)


def test_hulls_of_made_up_point_sets_match_qhull():
    rng = np.random.default_rng(4)
    on_sphere = rng.normal(size=(3000, 3))
    on_sphere /= np.linalg.norm(on_sphere, axis=1)[:, None]
    grid = np.stack(np.meshgrid(*[np.linspace(0.0, 1.0, 7)] * 3), -1).reshape(-1, 3)  # coplanar faces
    noisy_box = grid + rng.normal(0.0, 1e-13, grid.shape)  # faces coplanar up to the tolerance
    float32_sphere = (0.05 * on_sphere).astype(np.float32).astype(float) + [0.3, -0.2, 0.1]
    for P in (rng.normal(size=(2000, 3)), on_sphere, grid, noisy_box, float32_sphere, rng.uniform(size=(5, 3))):
        _check_hull(P)


def test_flat_and_tiny_point_sets_are_reported_flat():
    rng = np.random.default_rng(5)
    plane = np.c_[rng.uniform(size=(50, 2)), np.zeros(50)]
    line = np.outer(np.linspace(0.0, 1.0, 10), [1.0, 2.0, 3.0])
    for P in (plane, line, np.eye(3), np.zeros((4, 3))):
        assert _core.convex_hull(P, 1e-12, 1e-10)[0] is _core.HullStatus.FLAT
        assert solid_hull(P) is None
    with pytest.raises(ValueError, match="finite"):
        _core.convex_hull(np.array([[0.0, 0.0, np.nan]] * 4), 1e-12, 1e-10)
    with pytest.raises(ValueError, match="tolerance"):
        _core.convex_hull(np.eye(3), 0.0, 1e-10)


def test_packing_falls_back_to_qhull_where_the_core_gives_up():
    """A G1 hand mesh whose near-coplanar facets the core cannot settle within its largest
    tolerance: the packed hull is qhull's, with the same vertices."""
    failing = [P for P in _mesh_points("g1_description/meshes", "*hand*0_link.STL") if solid_hull(P) is None]
    assert failing
    for P in failing:
        vertices, start, adjacency, flags = _reduce_points(P)
        ref = ConvexHull(P, qhull_options="Qc")
        assert {tuple(v) for v in vertices} == {tuple(v) for v in P[ref.vertices]}
        assert start[-1] == adjacency.size and flags == 0
