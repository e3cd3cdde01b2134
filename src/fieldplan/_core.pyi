# The native core (cpp/bindings/) is typed at its Python boundary: its wrappers in
# fieldplan.geometry.convex, fieldplan.robot.kinematics, fieldplan.collision and
# fieldplan.planning check and document every argument. Its enums and option structs are typed
# here, since the Python API takes its codes and defaults from them; the rest is Any.
import enum
from typing import Any

class JointKind(enum.Enum):
    FIXED = 0
    REVOLUTE = 1
    PRISMATIC = 2

class ElementKind(enum.Enum):
    POINTS = 0
    SPHERE = 1
    BOX = 2
    CYLINDER = 3
    CAPSULE = 4

class ElementFlag(enum.Flag):
    BRUTE_FORCE = 1
    FLAT = 2
    JOGGLED = 4

class HullStatus(enum.Enum):
    SOLID = 0
    FLAT = 1
    FAILED = 2

class Scope(enum.Enum):
    ALL = 0
    SELF = 1
    WORLD = 2

class PlanStatus(enum.Enum):
    SUCCESS = 0
    START_IN_COLLISION = 1
    GOAL_IN_COLLISION = 2
    LOCAL_MINIMUM = 3
    BUDGET_EXHAUSTED = 4

class ReactiveStatus(enum.Enum):
    MOVING = 0
    REACHED = 1
    BLOCKED = 2
    LOCAL_MINIMUM = 3
    EVADING = 4

class ReactiveRule(enum.Enum):
    BACKUP = 0
    STOP = 1
    NONE = 2

class FieldGains:
    attractive: float
    repulsive: float
    influence: float
    floor: float
    limit: float
    limit_margin: float
    goal_relief: bool
    def __init__(self) -> None: ...

class PlanOptions:
    step_size: float
    min_step: float
    max_iterations: int
    time_limit: float
    smoothing: bool
    shortcut_attempts: int
    field: FieldGains
    stall_window: int
    connect_radius: float
    connect_every: int
    escape_attempts: int
    random_walk_length: int
    walk_step: float
    backtrack_after: int
    descent: bool
    sampling: bool
    rrt_range: float
    sampling_bounds: float
    max_samples: int
    clearance_tol: float
    def __init__(self) -> None: ...

class ReactiveOptions:
    scope: Scope
    padding: float
    gain: float
    approach_speed: float
    influence: float
    safety_distance: float
    anticipation: float
    damping: float
    null_gain: float
    stall_speed: float
    stall_time: float
    max_samples: int
    rule: ReactiveRule
    backup_horizon: float
    tracking_tolerance: float
    def __init__(self) -> None: ...

def __getattr__(name: str) -> Any: ...
