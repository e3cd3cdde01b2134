"""Paths of the bundled demo robot, scene and request (files in ``fieldplan/data``).

The demo arm is a 7-DOF revolute manipulator (~0.95 m reach from the
shoulder); see the comments at the top of each file.
"""

from __future__ import annotations

from importlib.resources import as_file, files
from pathlib import Path

__all__ = ["demo_request_path", "demo_scene_path", "demo_srdf_path", "demo_urdf_path"]


def _data_file(name: str) -> Path:
    resource = files("fieldplan.data") / name
    # A regular installation (wheel or editable) keeps real files; as_file only
    # copies out of zip archives, which fieldplan is not distributed as.
    with as_file(resource) as path:
        path = Path(path)
    if not path.is_file():
        from ..errors import FieldplanError

        raise FieldplanError(f"bundled demo file {name!r} is missing (looked at {path})")
    return path


def demo_urdf_path() -> Path:
    """The demo arm URDF (its mesh ``meshes/wrist.stl`` is relative to it)."""
    return _data_file("demo_arm.urdf")


def demo_srdf_path() -> Path:
    """The demo arm SRDF: group ``arm``, state ``home``, disabled collision pairs."""
    return _data_file("demo_arm.srdf")


def demo_scene_path() -> Path:
    """MoveIt planning-scene YAML: a table and an open bin in front of the arm."""
    return _data_file("demo_scene.yaml")


def demo_request_path() -> Path:
    """MoveIt motion-plan request YAML: start beside the bin, goal inside it."""
    return _data_file("demo_request.yaml")
