"""fieldplan: exact convex-hull collision checking, distances and potential-field planning for URDF robots.

Drop-in for ``ManipulaPy.potential_field``::

    from fieldplan import PotentialField, CollisionChecker
"""

import logging

from .collision import CollisionChecker, DistanceBatch, DistanceResult, PairDistances
from .errors import (
    BatchIndexError,
    ConfigurationError,
    FieldplanError,
    FieldplanWarning,
    JointLimitError,
    KinematicLimitError,
    MeshError,
    MeshLoadError,
    MeshNotFoundError,
    MissingFileError,
    MJCFError,
    OptionalDependencyError,
    ParameterError,
    SceneError,
    ShapeError,
    UncertifiedPathError,
    UnsupportedJointError,
    URDFError,
    URDFParseError,
    URDFValidationError,
)
from .geometry.quaternions import quat_wxyz_to_xyzw, quat_xyzw_to_wxyz
from .geometry.scene import (
    Box,
    Capsule,
    ConvexMesh,
    Cylinder,
    PointCloud,
    Scene,
    Sphere,
    TriangleMesh,
)
from .io.mjcf import load_mjcf_scene
from .io.moveit import load_motion_request, load_planning_scene
from .planning.fields import PotentialField
from .planning.motion import path_is_free, segment_is_free
from .planning.planner import PlanOptions, PlanResult, PlanStatus, RepairResult, plan, repair_path
from .planning.poses import Pose
from .planning.reactive import ReactiveController, ReactiveStatus, ReactiveStep
from .planning.retime import retime
from .planning.trajectory import Trajectory
from .planning.workspace import WorkspaceField
from .robot.kinematics import Kinematics
from .robot.loader import load_robot
from .robot.model import RobotModel
from .robot.srdf import load_srdf

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "BatchIndexError",
    "Box",
    "Capsule",
    "CollisionChecker",
    "ConfigurationError",
    "ConvexMesh",
    "Cylinder",
    "DistanceBatch",
    "DistanceResult",
    "FieldplanError",
    "FieldplanWarning",
    "JointLimitError",
    "KinematicLimitError",
    "Kinematics",
    "MJCFError",
    "MeshError",
    "MeshLoadError",
    "MeshNotFoundError",
    "MissingFileError",
    "OptionalDependencyError",
    "PairDistances",
    "ParameterError",
    "PlanOptions",
    "PlanResult",
    "PlanStatus",
    "PointCloud",
    "Pose",
    "PotentialField",
    "ReactiveController",
    "ReactiveStatus",
    "ReactiveStep",
    "RepairResult",
    "RobotModel",
    "Scene",
    "SceneError",
    "ShapeError",
    "Sphere",
    "TriangleMesh",
    "Trajectory",
    "URDFError",
    "URDFParseError",
    "URDFValidationError",
    "UncertifiedPathError",
    "UnsupportedJointError",
    "WorkspaceField",
    "load_mjcf_scene",
    "load_motion_request",
    "load_planning_scene",
    "load_robot",
    "load_srdf",
    "path_is_free",
    "plan",
    "quat_wxyz_to_xyzw",
    "quat_xyzw_to_wxyz",
    "repair_path",
    "retime",
    "segment_is_free",
]
__version__ = "0.1.0"
