"""Allowed-collision matrix: which pairs of bodies are never checked, and why.

Rules for a pair of links that both have geometry, in the order applied:

1. ``adjacent``: the links are joined by a joint. A link without geometry
   attached by a *fixed* joint is transparent, so the Panda's ``link7`` and
   ``hand`` (joined through the empty ``link8``) count as adjacent.
2. ``grandparent``: the links are two joints apart (only when asked for).
3. ``srdf``: the SRDF disables the pair (its reason is kept).
4. ``user``: the caller listed the pair.

A model with its own collision filter (an MJCF's, :attr:`RobotModel.collision_filter`) replaces
rule 1 by its own: ``mjcf`` with the filter's reason (see :mod:`fieldplan.robot.mjcf_pairs`).
Every other pair is active. Unknown names in the SRDF or the user list raise.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import combinations

from ..errors import URDFValidationError
from ..robot.model import RobotModel
from ..robot.parts import JointType


class SkipReason(enum.Enum):
    """Why a pair is not checked."""

    ADJACENT = "adjacent"
    GRANDPARENT = "grandparent"
    SRDF = "srdf"
    USER = "user"
    MJCF = "mjcf"  # the model's own filter (an MJCF's contact rules)
    ALLOWED = "allowed"  # a link-obstacle pair the scene allows to touch


@dataclass(frozen=True)
class SkippedPair:
    """A pair excluded from checking, with the rule and any detail (e.g. the SRDF reason)."""

    a: str
    b: str
    reason: SkipReason
    detail: str = ""


@dataclass(frozen=True)
class PairSelection:
    """Active pairs ``(a, b)`` (document order of links) and the skipped ones with reasons."""

    active: tuple[tuple[str, str], ...]
    skipped: tuple[SkippedPair, ...]

    def reason(self, a: str, b: str) -> SkippedPair | None:
        """Why ``(a, b)`` is skipped, or None when it is active."""
        key = frozenset((a, b))
        for s in self.skipped:
            if frozenset((s.a, s.b)) == key:
                return s
        return None


def geometric_parent(model: RobotModel, link: str, has_geometry: set[str]) -> str | None:
    """The nearest ancestor joined to ``link`` through transparent links only (or None)."""
    parent_joint = model.parent_joint
    joint = parent_joint.get(link)
    seen = set()
    while joint is not None and joint.parent not in seen:
        p = joint.parent
        seen.add(p)
        if p in has_geometry:
            return p
        up = parent_joint.get(p)
        if up is None or up.type is not JointType.FIXED:
            return None
        joint = up
    return None


def _check_names(pairs: Iterable[tuple[str, str]], known: Sequence[str], what: str) -> None:
    known_set = set(known)
    unknown = sorted({n for pair in pairs for n in pair if n not in known_set})
    if unknown:
        raise URDFValidationError(
            f"{what} names unknown link(s) {unknown}; known links: {sorted(known_set)}"
        )


def select_pairs(
    model: RobotModel,
    has_geometry: Iterable[str],
    *,
    srdf_pairs: Iterable[tuple[str, str, str]] = (),
    ignore_pairs: Iterable[tuple[str, str]] = (),
    exclude_grandparent: bool = False,
) -> PairSelection:
    """Split all pairs of links with geometry into active and skipped ones.

    ``srdf_pairs``: ``(link1, link2, reason)`` from the SRDF; ``ignore_pairs``:
    ``(link1, link2)`` given by the user. Both are validated against the model.
    """
    geo = set(has_geometry)
    srdf_pairs, given = list(srdf_pairs), [tuple(p) for p in ignore_pairs]
    for p in given:
        if len(p) != 2:
            raise URDFValidationError(f"ignore_pairs entry {p!r} is not a pair of link names")
    ignore_pairs = [(p[0], p[1]) for p in given]
    _check_names([(a, b) for a, b, _ in srdf_pairs], model.link_names, "SRDF disable_collisions")
    _check_names(ignore_pairs, model.link_names, "ignore_pairs")

    skip: dict[frozenset, SkippedPair] = {}

    def mark(a: str, b: str, reason: SkipReason, detail: str = "") -> None:
        key = frozenset((a, b))
        if key not in skip and a != b:
            skip[key] = SkippedPair(a, b, reason, detail)

    ordered = [n for n in model.link_names if n in geo]  # document order: reports are reproducible
    gparent = {n: geometric_parent(model, n, geo) for n in ordered}
    if model.collision_filter is None:
        for child, parent in gparent.items():
            if parent is not None:
                mark(parent, child, SkipReason.ADJACENT)
    else:
        for rule in model.collision_filter.excluded:
            mark(rule.a, rule.b, SkipReason.MJCF, rule.reason)
    if exclude_grandparent:
        for child, parent in gparent.items():
            grand = gparent.get(parent) if parent is not None else None
            if grand is not None:
                mark(grand, child, SkipReason.GRANDPARENT)
    for a, b, why in srdf_pairs:
        mark(a, b, SkipReason.SRDF, why)
    for a, b in ignore_pairs:
        mark(a, b, SkipReason.USER)

    active = tuple((a, b) for a, b in combinations(ordered, 2) if frozenset((a, b)) not in skip)
    kept = tuple(s for s in skip.values() if s.a in geo and s.b in geo)
    return PairSelection(active, kept)
