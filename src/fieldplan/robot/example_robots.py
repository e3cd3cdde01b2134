"""Locating the robots of the ``example-robot-data`` package (installed by the ``test`` extra)."""

from __future__ import annotations

import functools
import importlib.metadata
from pathlib import Path

from ..errors import OptionalDependencyError, ParameterError

DISTRIBUTION = "example-robot-data"

#: Short name -> (URDF, SRDF) paths inside the package's ``robots`` folder.
ROBOTS = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf"),
}


@functools.lru_cache(maxsize=1)
def robots_dir() -> Path | None:
    """The ``robots`` folder installed by example-robot-data, or None when it is not installed."""
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "robots" in parts:
            i = parts.index("robots")
            if i > 0 and parts[i - 1] == DISTRIBUTION:
                folder = Path(str(dist.locate_file(Path(*parts[: i + 1]))))
                if folder.is_dir():
                    return folder.resolve()
    return None


def robot_files(name: str) -> tuple[Path, Path]:
    """(URDF, SRDF) of a robot of :data:`ROBOTS`; raises when the package is missing."""
    root = robots_dir()
    if root is None:
        raise OptionalDependencyError(
            f"{DISTRIBUTION!r} is not installed; install it with: pip install 'fieldplan[test]'"
        )
    if name not in ROBOTS:
        raise ParameterError(f"unknown example robot {name!r}; known: {sorted(ROBOTS)}")
    urdf, srdf = ROBOTS[name]
    return root / urdf, root / srdf
