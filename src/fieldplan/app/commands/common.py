"""What every command shares: exit status, usage errors, the argument parser, the robot options,
and reading values and files named on the command line."""

from __future__ import annotations

import argparse
import difflib
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from ...collision.checker import CollisionChecker
from ...errors import ConfigurationError, MissingFileError
from ...io.mjcf import load_mjcf_scene
from ...io.moveit import load_scene_with_acm
from ...robot.backends import load_robot_with
from ...robot.loader import is_mjcf
from ...robot.model import RobotModel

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
    """argparse that raises :class:`UsageError` instead of printing usage and exiting.

    Options must be spelt out (no abbreviations: ``--pad`` is not ``--padding``), and an
    unknown option is reported by the command it was given to, with its usage and the
    nearest option names.
    """

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        if extras:  # a command's parser reports them itself, before its caller's parser does
            self.error(f"unrecognized arguments: {' '.join(extras)}{self._suggestion(extras)}")
        return namespace, extras

    def _suggestion(self, extras: Sequence[str]) -> str:
        known = [s for s in self._option_string_actions if s.startswith("--")]
        hints: dict[str, str] = {}
        for arg in extras:
            option = arg.partition("=")[0]
            if option.startswith("-"):
                hints.update((option, m) for m in difflib.get_close_matches(option, known, n=1, cutoff=0.6))
        if len(hints) == 1:
            return f"; did you mean {next(iter(hints.values()))}?"
        return f"; did you mean {', '.join(f'{m} for {o}' for o, m in hints.items())}?" if hints else ""

    def error(self, message: str):
        usage = " ".join(self.format_usage().split())
        raise UsageError(f"{message} ({usage}; see '{self.prog} --help')")


def integer_at_least(minimum: int, rule: str):
    """An argparse type: an integer >= ``minimum``; ``rule`` states it in the error."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{rule}, got {value}")
        return value

    return parse


#: An argparse type: a random seed, a non-negative integer.
seed = integer_at_least(0, "a seed is a non-negative integer")
#: An argparse type: a count, an integer >= 1.
count = integer_at_least(1, "must be at least 1")


def add_robot_options(p: argparse.ArgumentParser) -> None:
    """The robot argument and the options of how to read it (``info``, ``check``, ``plan``)."""
    p.add_argument("robot", metavar="ROBOT.urdf", help="URDF or MJCF file of the robot")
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
    """The checker of the robot options of ``args`` (:func:`add_robot_options`), with ``scene``: a
    :class:`~fieldplan.Scene`, the path of a MoveIt planning scene whose allowed-collision
    matrix is honoured as the ``batch`` jobs honour it (:func:`~fieldplan.io.moveit.load_scene_with_acm`),
    or the path of an MJCF (:func:`~fieldplan.io.mjcf.load_mjcf_scene`). A planning scene's meshes
    are triangles, or hulls with ``--mesh-hulls``."""
    robot: str | Path | RobotModel = existing(args.robot, "URDF")
    srdf = getattr(args, "srdf", None)
    package_dirs = getattr(args, "package_dir", None) or None
    strict = getattr(args, "strict", False)
    missing_meshes: Literal["error", "fallback"] = getattr(args, "missing_meshes", "error")
    ignore: tuple[tuple[str, str], ...] = ()
    if isinstance(scene, (str, Path)) and is_mjcf(existing(scene, "scene")):
        scene = load_mjcf_scene(scene)  # an MJCF's world-body geoms, with MuJoCo's allowed pairs
    elif isinstance(scene, (str, Path)):  # the robot first: the matrix names its links
        robot = load_robot_with("builtin", robot, package_dirs, strict, missing_meshes)
        meshes = "hull" if getattr(args, "mesh_hulls", False) else "triangles"
        scene, ignore = load_scene_with_acm(existing(scene, "scene"), robot.link_names, meshes=meshes)
    return CollisionChecker(
        robot,
        package_dirs=package_dirs,
        srdf=None if srdf is None else existing(srdf, "SRDF"),
        ignore_pairs=ignore,
        padding=getattr(args, "padding", 0.0) or 0.0,
        scene=scene,
        joint_limits=joint_limits,
        strict=strict,
        missing_meshes=missing_meshes,
    )

