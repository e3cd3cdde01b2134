"""Names of a checker's bodies and checked pairs, made only when asked for.

The core numbers its pairs: the link-link pairs first, then for each obstacle
(in the checker's obstacle order) each of its bodies against each link it is
checked against. A point cloud of n points gives n bodies, ``f"{name}[{i}]"``,
so a cloud replaced at every control tick would spend far more time naming
its pairs in Python than the core spends on the geometry; :class:`PairNames`
keeps the counts and names the pairs on demand.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..geometry.acm import SkippedPair, SkipReason

__all__ = ["ObstacleEntry", "PairNames"]


@dataclass(frozen=True, eq=False)
class ObstacleEntry:
    """One obstacle as the core holds it: ``n_bodies`` bodies, one per point when ``cloud``,
    checked against the links ``checked`` (indices into the body links, ascending)."""

    name: str
    n_bodies: int
    cloud: bool
    checked: np.ndarray

    def body_name(self, i: int) -> str:
        return f"{self.name}[{i}]" if self.cloud else self.name

    @property
    def n_pairs(self) -> int:
        return self.n_bodies * len(self.checked)


class PairNames:
    """Pair names per scope (``"all"``, ``"self"``, ``"world"``) of link-link pairs ``self_pairs``
    and the obstacles ``entries`` over the body links ``links``."""

    def __init__(self, self_pairs: tuple[tuple[str, str], ...], links: tuple[str, ...],
                 entries: list[ObstacleEntry]):
        self.self_pairs = self_pairs
        self.links = links
        self.entries = entries
        #: (K + 1,) first world pair of each obstacle; a list: one pair is named per control tick
        self._first = np.cumsum([0] + [e.n_pairs for e in entries]).tolist()
        self._checked = [e.checked.tolist() for e in entries]

    def count(self, scope: str) -> int:
        """Number of pairs of ``scope``."""
        n_self = len(self.self_pairs)
        return n_self if scope == "self" else self._first[-1] + (n_self if scope == "all" else 0)

    def name(self, scope: str, k: int) -> tuple[str, str]:
        """Pair ``k`` of ``scope``, without naming the others."""
        if scope != "world":
            if k < len(self.self_pairs):
                return self.self_pairs[k]
            k -= len(self.self_pairs)
        o = bisect_right(self._first, k) - 1
        checked = self._checked[o]
        body, link = divmod(k - self._first[o], len(checked))
        return self.links[checked[link]], self.entries[o].body_name(body)

    def names(self, scope: str) -> tuple[tuple[str, str], ...]:
        """Every pair of ``scope``, in the core's order."""
        if scope == "self":
            return self.self_pairs
        if scope == "world":
            return self._world
        return self._all

    @cached_property
    def _world(self) -> tuple[tuple[str, str], ...]:
        links = np.array(self.links, dtype=object)
        out: list[tuple[str, str]] = []
        for e in self.entries:
            checked = links[e.checked].tolist()
            for i in range(e.n_bodies):
                body = e.body_name(i)
                out.extend((link, body) for link in checked)
        return tuple(out)

    @cached_property
    def _all(self) -> tuple[tuple[str, str], ...]:
        return self.self_pairs + self._world

    def skipped(self) -> tuple[SkippedPair, ...]:
        """The link-obstacle pairs the scene allows to touch (not checked)."""
        out: list[SkippedPair] = []
        for e in self.entries:
            allowed = sorted(set(range(len(self.links))) - set(e.checked.tolist()))
            out.extend(SkippedPair(self.links[k], e.body_name(i), SkipReason.ALLOWED)
                       for i in range(e.n_bodies) for k in allowed)
        return tuple(out)
