"""One entry for every robot format: a URDF (``<robot>``) or an MJCF (``<mujoco>``) document.

The format is told by the document's root element, read by fieldplan's safe XML reader (so an
MJCF is vetted as a URDF is: size bound, no DTD or entities) before either loader sees it.
"""

from __future__ import annotations

from typing import Any

from ..errors import ParameterError
from . import urdf
from .mesh_uri import PackageDirs
from .mjcf import load_mjcf
from .model import RobotModel
from .xml import parse_xml, read_xml_source

__all__ = ["is_mjcf", "load_robot"]


def is_mjcf(source: Any) -> bool:
    """True when ``source`` (a path, XML text or a file object) is an MJCF document (root
    element ``<mujoco>``)."""
    data, _ = read_xml_source(source, "robot")
    if data.lstrip()[:1] != b"<":  # a YAML scene, say
        return False
    return parse_xml(data, "robot").tag == "mujoco"


def load_robot(
    source: Any,
    package_dirs: PackageDirs = None,
    strict: bool = False,
    *,
    resolve_meshes: bool = True,
    missing_meshes: str = "error",
) -> RobotModel:
    """Load a URDF or an MJCF robot into a frozen :class:`RobotModel`.

    ``source``: a path (``str``/``Path``), XML text or a file-like object. A ``<robot>`` document
    is read by :func:`fieldplan.robot.urdf.load_robot` with every argument; a ``<mujoco>`` one
    by :func:`fieldplan.robot.mjcf.load_mjcf` (``pip install 'fieldplan[mujoco]'``), where MuJoCo
    finds the mesh files itself: ``package_dirs`` and ``resolve_meshes`` do not apply and
    ``missing_meshes="fallback"`` raises :class:`~fieldplan.errors.ParameterError`.
    """
    data, path = read_xml_source(source, "robot")
    what = f"robot {str(path)!r}" if path else "robot"
    root = parse_xml(data, what)
    if root.tag != "mujoco":  # read and vetted once; the URDF reader takes the parsed tree
        return urdf.robot_from_root(root, path, package_dirs, strict,
                                    resolve_meshes=resolve_meshes, missing_meshes=missing_meshes)
    if missing_meshes != "error":
        raise ParameterError(f"missing_meshes={missing_meshes!r} is for URDF robots; MuJoCo "
                             f"compiles the MJCF {what} with all of its meshes")
    return load_mjcf(path if path is not None else data.decode("utf-8"), strict=strict)
