"""A scene from an MJCF: the world body's collision geoms as obstacles.

MuJoCo's world body holds the floor, walls and tables of a scene file (robosuite's and MuJoCo
Menagerie's ``scene.xml``); :func:`load_mjcf_scene` makes each of its collision geoms an obstacle
named after the geom (``geom<id>`` when unnamed), at its pose, and allows it the links MuJoCo's
contact filter never lets touch it (the bodies welded to the world, an ``<exclude>`` with the
world body, contype/conaffinity bits; see :mod:`fieldplan.robot.mjcf_pairs`). A plane is a box
whose top face is the plane (see :data:`fieldplan.robot.mjcf.PLANE_HALF_SIZE`); an ellipsoid its
covering polytope. The robot of the same file is :func:`fieldplan.load_robot`'s.
"""

from __future__ import annotations

from typing import Any

from ..geometry.hulls import ellipsoid_cover
from ..geometry.scene import Box, Capsule, ConvexMesh, Cylinder, Scene, Shape, Sphere
from ..robot import parts
from ..robot.mjcf import read_mjcf

__all__ = ["load_mjcf_scene"]


def _shape(g: parts.Geometry) -> Shape:
    if isinstance(g, parts.Box):
        return Box(g.size)
    if isinstance(g, parts.Sphere):
        return Sphere(g.radius)
    if isinstance(g, parts.Cylinder):
        return Cylinder(g.radius, g.length)
    if isinstance(g, parts.Capsule):
        return Capsule(g.radius, g.length)
    if isinstance(g, parts.Ellipsoid):
        return ConvexMesh(ellipsoid_cover(g.radii))
    if isinstance(g, parts.PointSet):
        return ConvexMesh(g.vertices)
    raise TypeError(f"no scene shape for {type(g).__name__}")  # read_mjcf makes none other


def load_mjcf_scene(source: Any, *, strict: bool = False) -> Scene:
    """The world-body collision geoms of the MJCF ``source`` (a path or XML text) as a
    :class:`~fieldplan.geometry.scene.Scene`, with MuJoCo's allowed pairs (see the module
    docstring; errors as :func:`fieldplan.robot.mjcf.read_mjcf`)."""
    scene = Scene()
    for geom in read_mjcf(source, strict=strict).world_geoms:
        scene.add(geom.name, _shape(geom.geometry), geom.T_world_geom)
        for link in geom.allowed_links:
            scene.allow(link, geom.name)
    return scene
