"""Mesh loading: STL (binary/ASCII), OBJ, DAE node transforms, scale, cache, errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import erd_path

from fieldplan.errors import MeshLoadError, MeshNotFoundError
from fieldplan.robot.meshes import clear_mesh_cache, load_mesh, load_mesh_vertices, mesh_cache_info
from fieldplan.robot.model import Mesh
from fieldplan.robot.urdf import load_robot

BOX = trimesh.creation.box(extents=(1.0, 2.0, 3.0))  # corners at +-0.5, +-1, +-1.5


def corners(extents=(1.0, 2.0, 3.0), offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    h = np.asarray(extents) / 2
    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * h
    return c + np.asarray(offset)


def same_point_set(a: np.ndarray, b: np.ndarray, tol=1e-6) -> bool:
    a = np.unique(np.round(np.asarray(a) / tol).astype(np.int64), axis=0)
    b = np.unique(np.round(np.asarray(b) / tol).astype(np.int64), axis=0)
    return a.shape == b.shape and bool(np.all(a == b))


def mesh_at(path: Path, scale=(1.0, 1.0, 1.0)) -> Mesh:
    return Mesh(str(path), tuple(scale), path)


@pytest.mark.parametrize(
    "file_type, name",
    [("stl", "b.stl"), ("stl_ascii", "a.stl"), ("obj", "m.obj"), ("dae", "m.dae")],
)
def test_formats_give_the_box_corners(tmp_path, file_type, name):
    f = tmp_path / name
    BOX.export(f, file_type=file_type)
    if file_type == "stl_ascii":
        assert f.read_text().startswith("solid")
    elif file_type == "stl":
        assert not f.read_bytes().startswith(b"solid")
    v = load_mesh_vertices(mesh_at(f))
    assert v.dtype == np.float64 and v.ndim == 2 and v.shape[1] == 3
    assert same_point_set(v, corners())


def test_scale_is_applied_per_axis(tmp_path):
    f = tmp_path / "b.stl"
    BOX.export(f)
    v = load_mesh_vertices(mesh_at(f, (2.0, 0.5, 0.001)))
    assert same_point_set(v, corners((2.0, 1.0, 0.003)), tol=1e-9)


def test_dae_node_transform_is_honoured(tmp_path):
    plain = tmp_path / "plain.dae"
    BOX.export(plain)
    text = plain.read_text()
    # rotate 90 deg about z and translate by (10, 20, 30) inside the file's node
    matrix = "<matrix>0 -1 0 10 1 0 0 20 0 0 1 30 0 0 0 1</matrix>"
    moved, n = re.subn(r"(<node[^>]*>)", r"\1" + matrix, text, count=1)
    assert n == 1
    f = tmp_path / "moved.dae"
    f.write_text(moved)
    v = load_mesh_vertices(mesh_at(f, (1.0, 1.0, 2.0)))
    # after Rz(90): x extent 2, y extent 1; then translate; then scale z by 2
    expected = corners((2.0, 1.0, 3.0), (10.0, 20.0, 30.0)) * np.array([1.0, 1.0, 2.0])
    assert same_point_set(v, expected)


def test_load_mesh_returns_faces(tmp_path):
    f = tmp_path / "m.obj"
    BOX.export(f)
    v, faces = load_mesh(mesh_at(f))
    assert faces.shape == (12, 3) and faces.dtype == np.int64
    assert faces.min() >= 0 and faces.max() < len(v)


def test_cache_returns_the_same_read_only_array(tmp_path):
    f = tmp_path / "b.stl"
    BOX.export(f)
    clear_mesh_cache()
    a = load_mesh_vertices(mesh_at(f))
    b = load_mesh_vertices(mesh_at(f))
    assert a is b
    assert mesh_cache_info().hits >= 1
    assert not a.flags.writeable
    with pytest.raises(ValueError):
        a[0, 0] = 1.0
    c = load_mesh_vertices(mesh_at(f, (2.0, 2.0, 2.0)))  # a different scale is a different entry
    assert c is not a and np.allclose(c, 2 * a)


def test_cache_notices_a_rewritten_file(tmp_path):
    import os

    f = tmp_path / "b.stl"
    BOX.export(f)
    a = load_mesh_vertices(mesh_at(f))
    trimesh.creation.box(extents=(4.0, 4.0, 4.0)).export(f)
    os.utime(f, ns=(1, 10**18))  # force a different mtime even on coarse clocks
    b = load_mesh_vertices(mesh_at(f))
    assert same_point_set(b, corners((4.0, 4.0, 4.0))) and not same_point_set(a, b)


def test_mesh_without_path_raises_mesh_not_found_error():
    with pytest.raises(MeshNotFoundError, match="'package://x/m.stl'.*resolve_meshes=False"):
        load_mesh_vertices(Mesh("package://x/m.stl"))


def test_missing_file_raises_mesh_not_found_error(tmp_path):
    with pytest.raises(MeshNotFoundError, match="gone.stl"):
        load_mesh_vertices(mesh_at(tmp_path / "gone.stl"))


def test_garbage_file_raises_mesh_load_error(tmp_path):
    f = tmp_path / "junk.stl"
    f.write_bytes(b"\x00\x01 this is not a mesh" * 3)
    with pytest.raises(MeshLoadError, match="junk.stl"):
        load_mesh_vertices(mesh_at(f))


def test_unknown_format_raises_mesh_load_error(tmp_path):
    f = tmp_path / "m.xyzformat"
    f.write_text("hello")
    with pytest.raises(MeshLoadError, match="m.xyzformat"):
        load_mesh_vertices(mesh_at(f))


def test_non_mesh_geometry_raises_parameter_error():
    from fieldplan.errors import ParameterError
    from fieldplan.robot.model import Box

    with pytest.raises(ParameterError, match="Box"):
        load_mesh_vertices(Box((1.0, 1.0, 1.0)))


def test_empty_mesh_raises_mesh_load_error(tmp_path):
    f = tmp_path / "empty.stl"
    f.write_text("solid empty\nendsolid empty\n")
    with pytest.raises(MeshLoadError, match="empty.stl"):
        load_mesh_vertices(mesh_at(f))


def test_panda_meshes_load_within_a_plausible_size():
    r = load_robot(erd_path("panda_description/urdf/panda.urdf"))
    for link in r.links:
        for g in link.collisions:
            if not isinstance(g.geometry, Mesh):
                continue
            v = load_mesh_vertices(g.geometry)
            assert len(v) > 10 and np.all(np.isfinite(v))
            assert np.ptp(v, axis=0).max() < 0.5, link.name  # metres, not millimetres


def test_kinova_dae_meshes_load():
    r = load_robot(erd_path("kinova_description/robots/kinova.urdf"))
    meshes = [
        g.geometry for link in r.links for g in link.collisions if isinstance(g.geometry, Mesh)
    ]
    assert meshes
    for m in meshes:
        assert m.path.suffix == ".dae"
        assert load_mesh_vertices(m).shape[1] == 3


def test_mirrored_mesh_is_the_reflection_with_outward_faces(tmp_path):
    """A negative scale factor reflects the vertices; the triangles are re-wound to face outwards."""
    wedge = trimesh.Trimesh(  # a tetrahedron off the origin: its reflection is a different solid
        vertices=[[0.1, 0.0, 0.0], [0.5, 0.0, 0.0], [0.1, 0.3, 0.0], [0.1, 0.0, 0.2]],
        faces=[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    assert wedge.is_volume
    f = tmp_path / "wedge.stl"
    wedge.export(f)
    v, faces = load_mesh(mesh_at(f, (-1.0, 1.0, 1.0)))
    assert same_point_set(v, wedge.vertices * [-1, 1, 1])
    mirrored = trimesh.Trimesh(v, faces, process=False)
    assert mirrored.volume == pytest.approx(wedge.volume)  # > 0: the faces still point outwards
    v2, faces2 = load_mesh(mesh_at(f, (-1.0, -1.0, 1.0)))  # two reflections: a rotation, same winding
    assert trimesh.Trimesh(v2, faces2, process=False).volume == pytest.approx(wedge.volume)


def test_mirrored_mesh_link_hull_is_the_mirrored_hull(tmp_path):
    from fieldplan.collision import CollisionChecker

    f = tmp_path / "wedge.stl"
    trimesh.Trimesh(
        vertices=[[0.1, 0.0, 0.0], [0.5, 0.0, 0.0], [0.1, 0.3, 0.0], [0.1, 0.0, 0.2]],
        faces=[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    ).export(f)
    urdf = tmp_path / "r.urdf"
    link = '<link name="{n}"><collision><geometry><mesh filename="wedge.stl" scale="{s}"/></geometry></collision></link>'
    urdf.write_text(
        '<robot name="r">' + link.format(n="left", s="1 1 1") + link.format(n="right", s="-1 1 1")
        + '<joint name="j" type="fixed"><parent link="left"/><child link="right"/></joint></robot>'
    )
    c = CollisionChecker(urdf)
    left, right = c.convex_hulls["left"], c.convex_hulls["right"]
    assert same_point_set(right.points[right.vertices], left.points[left.vertices] * [-1, 1, 1])
    assert right.volume == pytest.approx(left.volume)
    assert right.points[:, 0].max() < 0 < left.points[:, 0].min()  # the mirror image lies at x < 0


def _triangles(v: np.ndarray, f: np.ndarray) -> set:
    """Each face as the set of its corners' coordinates (rounded to 1e-9 m)."""
    return {frozenset(map(tuple, np.round(v[face] * 1e9).astype(np.int64))) for face in f}


@pytest.mark.parametrize("relative", [
    "panda_description/meshes/collision/link4.stl",
    "ur_description/meshes/ur5/collision/forearm.stl",
    "g1_description/meshes/left_hip_pitch_link.STL",
])
def test_stl_reader_agrees_with_trimesh(relative):
    """STL files are read without trimesh: the same vertices and triangles as trimesh gives."""
    path = erd_path(relative)
    v, f = load_mesh(mesh_at(path))
    ref = trimesh.load(path, force="mesh")
    assert same_point_set(v, ref.vertices, tol=1e-9) and len(v) == len(ref.vertices)
    assert _triangles(v, f) == _triangles(np.asarray(ref.vertices), np.asarray(ref.faces))


def test_ascii_stl_with_several_solids_and_bad_stl_files(tmp_path):
    facet = "facet normal 0 0 1\n outer loop\n  vertex {} 0 0\n  vertex 0 1 0\n  vertex 0 0 1\n endloop\nendfacet\n"
    f = tmp_path / "two.stl"
    f.write_text(f"solid a\n{facet.format(1)}endsolid a\nsolid b\n{facet.format(2)}endsolid b\n")
    v, faces = load_mesh(mesh_at(f))
    assert same_point_set(v, [[1, 0, 0], [2, 0, 0], [0, 1, 0], [0, 0, 1]]) and faces.shape == (2, 3)
    cut = tmp_path / "cut.stl"
    BOX.export(cut)
    cut.write_bytes(cut.read_bytes()[:-7])  # a binary STL cut short
    with pytest.raises(MeshLoadError, match="neither a binary nor an ASCII STL"):
        load_mesh(mesh_at(cut))
    odd = tmp_path / "odd.stl"
    odd.write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid x\n")
    with pytest.raises(MeshLoadError, match="without 3 vertices"):
        load_mesh(mesh_at(odd))
    nan = tmp_path / "nan.stl"
    nan.write_text(f"solid x\n{facet.format('nan')}endsolid x\n")
    with pytest.raises(MeshLoadError, match="non-finite"):
        load_mesh(mesh_at(nan))
