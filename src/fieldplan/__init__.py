"""fieldplan: exact convex-hull collision checking and potential-field planning for URDF robots."""

from .errors import FieldplanError
from .model import RobotModel

__all__ = ["FieldplanError", "RobotModel"]
__version__ = "0.1.0"
