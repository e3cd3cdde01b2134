"""MuJoCo's contact filter, read off a compiled model, as fieldplan's link pairs.

MuJoCo decides per pair of geoms (``engine_collision_driver.c``); the rules, in the order
applied here:

1. an explicit ``<contact><pair>`` is always checked, whatever the rules below say;
2. geoms of bodies welded together (the same body, or bodies joined without a joint, the
   world body included) are never checked: ``"same weld group"``;
3. geoms of a body and of its parent (both taken at their weld groups) are not checked unless
   ``<option><flag filterparent="disable"/>``; the world body is exempt: ``"parent-child"``;
4. a ``<contact><exclude body1= body2=>`` body pair is not checked: ``"exclude"``;
5. otherwise two geoms are checked when ``(contype1 & conaffinity2) || (contype2 &
   conaffinity1)``, else not: ``"contype/conaffinity"``.

fieldplan checks one convex body per link (the hull of the link's collision geoms), so a pair
of links is checked when *any* pair of their geoms is: the reading is conservative where a
body's geoms have different bits (the hull of all of them is checked against the other link).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import require
from .parts import ExcludedPair

__all__ = ["geom_rules", "link_exclusions", "world_allowed"]


def _explicit(m: Any) -> set[frozenset[int]]:
    return {frozenset((int(a), int(b))) for a, b in zip(m.pair_geom1, m.pair_geom2)}


def geom_rules(m: Any, g1: np.ndarray, g2: np.ndarray) -> list[str | None]:
    """For geom ids ``g1[k]``, ``g2[k]`` of compiled model ``m``: None when MuJoCo checks the pair,
    else the rule that leaves it out (see the module docstring)."""
    g1, g2 = np.asarray(g1, dtype=int), np.asarray(g2, dtype=int)
    b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
    w1, w2 = m.body_weldid[b1], m.body_weldid[b2]
    p1, p2 = m.body_weldid[m.body_parentid[w1]], m.body_weldid[m.body_parentid[w2]]
    mujoco = require("mujoco", "mujoco")
    filter_parent = not (int(m.opt.disableflags) & int(mujoco.mjtDisableBit.mjDSBL_FILTERPARENT))
    parent = filter_parent & (w1 != 0) & (w2 != 0) & ((w1 == p2) | (w2 == p1))
    lo, hi = np.minimum(b1, b2), np.maximum(b1, b2)
    excluded = np.isin((lo << 16) + hi, np.asarray(m.exclude_signature, dtype=int))
    ct1, ca1, ct2, ca2 = (m.geom_contype[g1], m.geom_conaffinity[g1], m.geom_contype[g2],
                          m.geom_conaffinity[g2])
    bits = ((ct1 & ca2) | (ct2 & ca1)) != 0
    explicit = _explicit(m)
    out: list[str | None] = []
    for k in range(g1.size):
        if frozenset((int(g1[k]), int(g2[k]))) in explicit:
            out.append(None)
        elif w1[k] == w2[k]:
            out.append("same weld group")
        elif parent[k]:
            out.append("parent-child")
        elif excluded[k]:
            out.append("exclude")
        elif not bits[k]:
            out.append("contype/conaffinity")
        else:
            out.append(None)
    return out


def _link_pair_rules(m: Any, geoms_a, geoms_b) -> str | None:
    """None when some geom of ``geoms_a`` and some of ``geoms_b`` are checked, else the rules
    (joined with ", " when the geom pairs differ)."""
    ga, gb = np.meshgrid(np.asarray(geoms_a, dtype=int), np.asarray(geoms_b, dtype=int))
    rules = geom_rules(m, ga.ravel(), gb.ravel())
    if any(r is None for r in rules):
        return None
    return ", ".join(sorted({r for r in rules if r is not None}))


def link_exclusions(m: Any, link_geoms: Mapping[str, list[int]]) -> tuple[ExcludedPair, ...]:
    """Every pair of links (``link_geoms``: link name -> its collision geom ids, in link order)
    that MuJoCo never lets touch, with its rules."""
    names = [n for n, g in link_geoms.items() if g]
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            why = _link_pair_rules(m, link_geoms[a], link_geoms[b])
            if why is not None:
                out.append(ExcludedPair(a, b, why))
    return tuple(out)


def world_allowed(m: Any, world_geom: int, link_geoms: Mapping[str, list[int]]) -> tuple[str, ...]:
    """The links MuJoCo never lets touch world geom ``world_geom`` (a scene's allowed pairs)."""
    return tuple(n for n, g in link_geoms.items()
                 if g and _link_pair_rules(m, [world_geom], g) is not None)
