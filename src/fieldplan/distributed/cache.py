"""Per-worker cache of collision checkers: built once per (robot, scene), then kept.

A checker (hulls, support tables, pair list: about a second for the Panda) is
built once per robot description and allowed link pairs; switching it to
another scene only packs that scene's obstacles (about a millisecond), and a
checker already on the wanted scene is returned as it is. Each thread has its
own cache, so a worker with several threads never shares a checker between
two running chunks.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

from .jobs import RobotSpec
from .resolve import SceneData

#: Checkers kept per thread (different robots or allowed-pair sets); the least recently used goes.
MAX_CHECKERS = 4

_local = threading.local()


class CheckerCache:
    """Checkers keyed by (robot, ignored link pairs), each remembering the scene it holds."""

    def __init__(self, max_checkers: int = MAX_CHECKERS):
        self.max_checkers = max_checkers
        self._checkers: OrderedDict = OrderedDict()  # key -> [checker, scene digest]
        self.builds = 0  # checkers built so far (a diagnostic: one per robot, not per chunk)

    def checker(self, robot: RobotSpec, scene: SceneData):
        """A :class:`~fieldplan.CollisionChecker` of ``robot`` holding ``scene``."""
        from ..collision import CollisionChecker
        from ..io.moveit import load_planning_scene

        key = (robot, scene.ignore_pairs)
        entry = self._checkers.get(key)
        if entry is None:
            checker = CollisionChecker(robot.urdf, srdf=robot.srdf, padding=robot.padding,
                                       package_dirs=list(robot.package_dirs) or None,
                                       ignore_pairs=scene.ignore_pairs)
            self.builds += 1
            entry = self._checkers[key] = [checker, None]
            while len(self._checkers) > self.max_checkers:
                self._checkers.popitem(last=False)
        self._checkers.move_to_end(key)
        checker, held = entry
        if held != scene.digest:
            obstacles = load_planning_scene(scene.document)
            for link, obstacle in scene.allowed:
                obstacles.allow(link, obstacle)
            checker.set_scene(obstacles)
            entry[1] = scene.digest
        return checker


def thread_cache() -> CheckerCache:
    """The calling thread's cache (made on first use, kept for the life of the process)."""
    cache = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = CheckerCache()
    return cache
