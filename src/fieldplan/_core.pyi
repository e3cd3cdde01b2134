# The native core (cpp/bindings.cpp) is typed at its Python boundary: its wrappers in
# fieldplan.geometry.convex, fieldplan.robot.kinematics and fieldplan.collision check and
# document every argument. To type checkers its attributes are Any.
from typing import Any

def __getattr__(name: str) -> Any: ...
