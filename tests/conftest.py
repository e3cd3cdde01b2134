"""Shared fixtures: locating the example-robot-data robots."""

from __future__ import annotations

import functools
import importlib.metadata
from pathlib import Path

import pytest

ERD_DIST = "example-robot-data"


@functools.lru_cache(maxsize=1)
def erd_robots_dir() -> Path | None:
    """The ``robots`` folder installed by the example-robot-data distribution, or None."""
    try:
        dist = importlib.metadata.distribution(ERD_DIST)
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("robots")
            if i > 0 and parts[i - 1] == "example-robot-data":
                folder = Path(dist.locate_file(Path(*parts[: i + 1])))
                if folder.is_dir():
                    return folder.resolve()
    return None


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
