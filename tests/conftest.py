"""Shared fixtures: locating the example-robot-data robots."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from fieldplan.example_robots import DISTRIBUTION as ERD_DIST
from fieldplan.example_robots import robots_dir as erd_robots_dir


def erd_path(rel: str) -> Path:
    """Path of ``rel`` inside example-robot-data's ``robots`` folder; skips the test if absent."""
    root = erd_robots_dir()
    if root is None:
        pytest.skip(f"the {ERD_DIST!r} package is not installed (pip install 'fieldplan[test]')")
    path = root / rel
    if not path.exists():
        pytest.skip(f"{ERD_DIST} is installed at {root} but has no {rel!r}")
    return path


@pytest.fixture(name="erd_path")
def erd_path_fixture():
    """Fixture form of :func:`erd_path`: ``erd_path('panda_description/urdf/panda.urdf')``."""
    return erd_path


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
