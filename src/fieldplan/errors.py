"""Every error fieldplan raises on purpose derives from :class:`FieldplanError`.

Errors are raised at the boundary where bad input enters (a file, a
configuration, a parameter) and their messages name the offending element.
Problems that do not stop a load (an unknown URDF attribute, an SRDF entry
naming a link the robot lacks) are reported as :class:`FieldplanWarning`
through :mod:`warnings`; ``strict=True`` turns them into errors.
"""

from __future__ import annotations

import importlib
import warnings
from types import ModuleType


class FieldplanError(Exception):
    """Root of all fieldplan errors."""


class FieldplanWarning(UserWarning):
    """Input fieldplan accepted but had to skip or reinterpret (the message names the element)."""


def warn(message: str, stacklevel: int = 3) -> None:
    """Issue ``message`` as a :class:`FieldplanWarning` (shown once per message and call site)."""
    warnings.warn(message, FieldplanWarning, stacklevel=stacklevel)


class MissingFileError(FieldplanError, FileNotFoundError):
    """A file named by the caller does not exist (also a built-in ``FileNotFoundError``)."""


class URDFError(FieldplanError):
    """A URDF or SRDF document is malformed, unsafe or inconsistent."""


class URDFParseError(URDFError):
    """The document is not well-formed XML, is too large, or declares a DTD/entities."""


class URDFValidationError(URDFError):
    """The document parses but describes an invalid robot (names the element)."""


class UnsupportedJointError(URDFError):
    """A joint type fieldplan does not model (``floating``, ``planar``)."""


class MJCFError(URDFError):
    """An MJCF (MuJoCo) document cannot be read as a fieldplan robot or scene: MuJoCo refuses
    it, or it holds an element fieldplan does not model (the message names it)."""


class MeshError(FieldplanError):
    """A mesh file referenced by the robot cannot be used."""


class MeshNotFoundError(MeshError):
    """A mesh path could not be resolved; the message lists every path tried."""


class MeshLoadError(MeshError):
    """A mesh file exists but cannot be read or holds no vertices."""


class ConfigurationError(FieldplanError, ValueError):
    """A joint configuration is malformed: wrong length, NaN/inf, unknown names."""


class JointLimitError(ConfigurationError):
    """A configuration lies outside the joint limits where that is not allowed.

    ``problem``: the message without the advice after it (``fix``), for a caller whose
    way of evaluating anyway differs (the command line's ``--ignore-limits``).
    """

    def __init__(self, problem: str, fix: str = ""):
        super().__init__(f"{problem}; {fix}" if fix else problem)
        self.problem = problem


class ShapeError(FieldplanError, ValueError):
    """Array arguments have incompatible shapes (the message names both)."""


class BatchIndexError(FieldplanError, IndexError):
    """An index into a batch result does not select one configuration (also an ``IndexError``)."""


class ParameterError(FieldplanError, ValueError):
    """A numeric parameter is out of its valid range (e.g. non-positive step)."""


class KinematicLimitError(ParameterError):
    """A velocity, acceleration or jerk limit is missing, zero, negative or NaN (names the joint)."""


class UncertifiedPathError(FieldplanError):
    """A path given to be timed is not certified collision-free (names the segment)."""


class SceneError(FieldplanError):
    """A scene or MoveIt file is invalid: unknown/duplicate names, bad dimensions."""


class OptionalDependencyError(FieldplanError, ImportError):
    """An optional package is missing; the message names the extra to install."""


def require(module: str, extra: str) -> ModuleType:
    """Import and return ``module``, or raise naming ``pip install fieldplan[extra]``."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise OptionalDependencyError(
            f"{module!r} is not installed; install it with: pip install 'fieldplan[{extra}]'"
        ) from exc
