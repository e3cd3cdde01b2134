"""The collision checker and its result records."""

from .checker import (
    CONTACT_TOL,
    LIMIT_TOL,
    CollisionChecker,
    DistanceBatch,
    DistanceResult,
    GeometryReport,
    PairDistances,
)

__all__ = [
    "CONTACT_TOL",
    "LIMIT_TOL",
    "CollisionChecker",
    "DistanceBatch",
    "DistanceResult",
    "GeometryReport",
    "PairDistances",
]
