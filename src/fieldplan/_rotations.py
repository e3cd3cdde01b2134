"""Rotation matrices of quaternions ``(x, y, z, w)``, the one formula every layer uses."""

from __future__ import annotations

__all__ = ["quaternion_rows"]


def quaternion_rows(x: float, y: float, z: float, w: float) -> list[list[float]]:
    """Rows of the rotation matrix (3 x 3) of the quaternion ``(x, y, z, w)``, scalar last.

    The quaternion is taken as its direction (scaled to unit norm); its norm must be > 0,
    which callers check with their own error.
    """
    s = 2.0 / (x * x + y * y + z * z + w * w)
    return [
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
    ]
