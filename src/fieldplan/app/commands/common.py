"""What every command shares: exit status, usage errors, the argument parser, the robot options,
and reading values and files named on the command line."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from ...collision.checker import CollisionChecker
from ...errors import ConfigurationError, MissingFileError
from ...io.moveit import load_planning_scene

PROG = "fieldplan"

#: Exit status: the answer is yes (no collision, a path found).
EXIT_OK = 0
#: Exit status: the answer is no (a collision, no path).
EXIT_NO = 1
#: Exit status: no answer (usage error, or an error of the input).
EXIT_ERROR = 2


class UsageError(Exception):
    """Bad command-line usage (exit status 2)."""


class Parser(argparse.ArgumentParser):
    """argparse that raises :class:`UsageError` instead of printing usage and exiting."""

    def error(self, message: str):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def add_robot_options(p: argparse.ArgumentParser) -> None:
    """The robot argument and the options of how to read it (``info``, ``check``, ``plan``)."""
    p.add_argument("robot", metavar="ROBOT.urdf", help="URDF file of the robot")
    p.add_argument("--strict", action="store_true",
                   help="treat URDF/SRDF problems that otherwise only warn as errors (unknown "
                        "elements or attributes, SRDF entries naming links the robot lacks)")
    p.add_argument("--srdf", metavar="FILE", help="SRDF whose <disable_collisions> pairs are not checked")
    p.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                   help="folder holding ROS packages (or a package itself) for package:// "
                        "mesh URIs; repeat for several")
    p.add_argument("--missing-meshes", choices=("error", "fallback"), default="error",
                   help="'fallback' loads a robot whose collision mesh files are absent: each "
                        "missing element is dropped with a warning and its link is checked with "
                        "what is left (default: error)")


# ------------------------------------------------------------------ values


def floats(tokens: Sequence[str] | None, what: str) -> np.ndarray | None:
    """Numbers from ``--q 0.1 0.2`` or ``--q "0.1,0.2"`` (or a mix), as float64."""
    if tokens is None:
        return None
    parts = [p for tok in tokens for p in tok.replace(",", " ").split()]
    if not parts:
        raise UsageError(f"{what} needs at least one number")
    try:
        values = np.array([float(p) for p in parts], dtype=float)
    except ValueError:
        bad = next(p for p in parts if not _is_float(p))
        raise UsageError(f"{what}: {bad!r} is not a number") from None
    return values


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def joint_dict(text: str, what: str) -> dict[str, float]:
    """``"joint1=0.1,joint2=-0.3"`` -> ``{"joint1": 0.1, "joint2": -0.3}``."""
    out: dict[str, float] = {}
    for item in (t for t in text.replace(" ", ",").split(",") if t):
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{what}: expected joint=value, got {item!r}")
        if not _is_float(value):
            raise UsageError(f"{what}: value {value!r} of joint {name!r} is not a number")
        if name in out:
            raise UsageError(f"{what}: joint {name!r} given twice")
        out[name] = float(value)
    if not out:
        raise UsageError(f"{what} needs at least one joint=value")
    return out


def configuration(robot, values: np.ndarray | None, mapping: dict | None, what: str) -> np.ndarray:
    """One configuration (n_dof,) from a value list or a name -> value mapping."""
    if mapping is not None:
        q = robot.kinematics.as_configuration(mapping)
    elif values is None:
        raise UsageError(f"{what} needs joint values")
    else:
        if values.shape != (robot.n_dof,):
            raise ConfigurationError(
                f"{what} has {values.size} value(s); robot {robot.name!r} needs {robot.n_dof}, "
                f"for joints {list(robot.actuated_joint_names)}"
            )
        q = robot.kinematics.as_configuration(values)
    if q.shape != (robot.n_dof,):
        raise ConfigurationError(
            f"{what} must give {robot.n_dof} values for joints {list(robot.actuated_joint_names)}, "
            f"got {q.size}"
        )
    return q


# ------------------------------------------------------------------ files


def existing(path, what: str) -> Path:
    """``path`` as a Path, or :class:`~fieldplan.errors.MissingFileError` naming ``what``."""
    p = Path(path)
    if not p.is_file():
        raise MissingFileError(f"{what} file not found: {p}")
    return p


def checker_from(args, scene=None, *, joint_limits: Literal["raise", "ignore"] = "raise") -> CollisionChecker:
    """The checker of the robot options of ``args`` (:func:`add_robot_options`), with ``scene``."""
    robot = existing(args.robot, "URDF")
    srdf = getattr(args, "srdf", None)
    return CollisionChecker(
        robot,
        package_dirs=getattr(args, "package_dir", None) or None,
        srdf=None if srdf is None else existing(srdf, "SRDF"),
        padding=getattr(args, "padding", 0.0) or 0.0,
        scene=scene,
        joint_limits=joint_limits,
        strict=getattr(args, "strict", False),
        missing_meshes=getattr(args, "missing_meshes", "error"),
    )


def scene_from(path):
    """The MoveIt planning scene at ``path``, or None without one."""
    if path is None:
        return None
    return load_planning_scene(existing(path, "scene"))
