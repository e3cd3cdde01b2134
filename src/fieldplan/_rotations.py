"""Rotation matrices of quaternions ``(x, y, z, w)``, the one formula every layer uses."""

from __future__ import annotations

import math

__all__ = ["quaternion_rows"]


def quaternion_rows(x: float, y: float, z: float, w: float) -> list[list[float]]:
    """Rows of the rotation matrix (3 x 3) of the quaternion ``(x, y, z, w)``, scalar last.

    The quaternion is taken as its direction (scaled to unit norm first, which keeps the
    rows orthonormal to round-off); its norm must be > 0, which callers check with their own
    error.
    """
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
