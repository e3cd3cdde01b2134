"""Shared fixtures: locating the example-robot-data robots."""

from __future__ import annotations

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
