"""Shared fixtures: locating the example-robot-data robots, the Panda's checker."""

from __future__ import annotations

import importlib
import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from fieldplan.collision.checker import CollisionChecker
from fieldplan.geometry.scene import Box, PointCloud, Scene
from fieldplan.robot.example_robots import DISTRIBUTION as ERD_DIST
from fieldplan.robot.example_robots import robots_dir as erd_robots_dir


def need(module: str):
    """Import and return ``module``; skip the test, saying why, only when it is not installed.

    An installed peer that fails to import is an error, not a skip, so a broken release is
    seen; with ``FIELDPLAN_REQUIRE_PEERS=1`` (set by ``.ci/run``) an absent peer fails too.
    """
    top = module.partition(".")[0]
    if importlib.util.find_spec(top) is None:
        why = f"{top!r} is not installed (pip install 'fieldplan[test]')"
        if os.environ.get("FIELDPLAN_REQUIRE_PEERS"):
            pytest.fail(f"{why}, and FIELDPLAN_REQUIRE_PEERS is set", pytrace=False)
        pytest.skip(why, allow_module_level=True)
    return importlib.import_module(module)


def erd_path(rel: str) -> Path:
    """Path of ``rel`` inside example-robot-data's ``robots`` folder; skips the test if absent."""
    root = erd_robots_dir()
    if root is None:
        need(ERD_DIST.replace("-", "_"))
    path = root / rel
    if not path.exists():
        pytest.skip(f"{ERD_DIST} is installed at {root} but has no {rel!r}")
    return path


@pytest.fixture(name="erd_path")
def erd_path_fixture():
    """Fixture form of :func:`erd_path`: ``erd_path('panda_description/urdf/panda.urdf')``."""
    return erd_path


@pytest.fixture(scope="module")
def panda():
    """A checker of the example-robot-data Panda with its SRDF, no obstacles (one per test module)."""
    return CollisionChecker(erd_path("panda_description/urdf/panda.urdf"),
                            srdf=erd_path("panda_description/srdf/panda.srdf"))


def _mbm_archive() -> Path | None:
    """The MotionBenchMaker archive in ``shared/`` beside the repository (or $FIELDPLAN_MBM_ARCHIVE)."""
    candidates = []
    if os.environ.get("FIELDPLAN_MBM_ARCHIVE"):
        candidates.append(Path(os.environ["FIELDPLAN_MBM_ARCHIVE"]))
    repo = Path(__file__).resolve().parents[1]
    candidates.append(repo.parent / "shared" / "benchmarks" / "mbm_panda" / "problems.tar.bz2")
    return next((p for p in candidates if p.is_file()), None)


MBM_ARCHIVE = _mbm_archive()
needs_mbm = pytest.mark.skipif(
    MBM_ARCHIVE is None,
    reason="MotionBenchMaker archive shared/benchmarks/mbm_panda/problems.tar.bz2 not present "
    "beside the repository (set FIELDPLAN_MBM_ARCHIVE to its path)",
)


#: A 0.2 m cube as vertices (8, 3) [m] and outward triangles (12, 3), for picture tests.
CUBE_V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.2
CUBE_F = np.array(
    [
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ]
)


def cloud_scene(n: int, seed: int = 0) -> Scene:
    """A table-top patch and a wall of sphere points in the Panda's reach, a box and a far cloud."""
    rng = np.random.default_rng(seed)
    k = n // 2
    top = np.c_[rng.uniform(0.2, 0.8, k), rng.uniform(-0.5, 0.5, k), np.zeros(k)]
    wall = np.c_[np.zeros(n - k), rng.uniform(-0.5, 0.5, n - k), rng.uniform(0.0, 0.8, n - k)]
    scene = Scene()
    scene.add("table_pts", PointCloud(top, 0.01), position=(0.0, 0.0, 0.2))
    scene.add("box", Box((0.2, 0.2, 0.2)), position=(-0.4, 0.3, 0.4))
    scene.add("wall_pts", PointCloud(wall, 0.02), position=(0.55, 0.0, 0.0), quaternion=(0, 0, 0.38268343, 0.92387953))
    scene.add("far_pts", PointCloud(rng.uniform(-1, 1, (50, 3)) + (9.0, 0, 0), 0.05))
    return scene


def boxes(*specs) -> trimesh.Trimesh:
    """One mesh of disjoint boxes, each (centre (3,), size (3,)) [m]."""
    parts = []
    for centre, size in specs:
        b = trimesh.creation.box(size)
        b.apply_translation(centre)
        parts.append(b)
    return trimesh.util.concatenate(parts)


def gripper_urdf(tmp_path: Path, second: bool = False) -> Path:
    """A one-joint arm whose 'gripper' link is one STL of a palm and two fingers 11 cm apart (three
    disjoint boxes: a closed mesh whose hull fills the gap, 3.9 times its volume); with `second`, a
    fixed 'jaw' link of the same mesh turned half a turn about z, facing it: one of its fingers
    reaches into the gap."""
    palm = ((0.3, 0.0, 0.0), (0.02, 0.13, 0.02))
    fingers = [((0.387, y, 0.0), (0.15, 0.01, 0.02)) for y in (-0.06, 0.06)]  # 2 mm from the palm
    boxes(palm, *fingers).export(tmp_path / "gripper.stl")
    jaw = ('<link name="jaw"><collision><geometry><mesh filename="gripper.stl"/></geometry></collision></link>'
           '<joint name="f" type="fixed"><parent link="base"/><child link="jaw"/>'
           '<origin xyz="0.862 0.03 0" rpy="0 0 3.14159265358979"/></joint>') if second else ""
    urdf = tmp_path / "gripper.urdf"
    urdf.write_text(
        '<robot name="g"><link name="base"/>'
        '<link name="gripper"><collision><geometry><mesh filename="gripper.stl"/></geometry></collision></link>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="gripper"/><axis xyz="0 0 1"/>'
        f'<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>{jaw}</robot>')
    return urdf
