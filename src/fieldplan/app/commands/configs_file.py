"""Configurations read from a file named on the command line (``check --batch``): ``.npy`` or CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import ConfigurationError
from .common import existing

#: What a configurations file may be, as the errors say it.
ACCEPTED = ("a .npy file of numbers, shape (N, n_dof) (np.save; object arrays are never loaded), "
            "or a CSV file of N rows of n_dof numbers, optionally under a line of joint names "
            "(the path.csv that 'fieldplan plan' writes)")

_NPY_MAGIC = b"\x93NUMPY"


def load_configurations(path, joint_names) -> np.ndarray:
    """(N, n_dof) float64 configurations from ``path``; ``joint_names``: the actuated joints.

    A ``.npy`` file (recognised by its header, whatever its name) is read without unpickling;
    anything else is read as CSV. A CSV header of joint names may list them in any order: the
    columns are put into ``joint_names`` order. :class:`ConfigurationError` says what is wrong
    and which formats are accepted.
    """
    p = existing(path, "batch")
    with p.open("rb") as fh:
        is_npy = fh.read(len(_NPY_MAGIC)) == _NPY_MAGIC
    Q = _npy(p) if is_npy else _csv(p, list(joint_names))
    if Q.ndim == 1 and Q.shape == (len(joint_names),):
        Q = Q[None]
    if Q.ndim != 2 or Q.shape[1] != len(joint_names):
        raise ConfigurationError(
            f"{p} holds an array of shape {Q.shape}; expected (N, {len(joint_names)}) for joints "
            f"{list(joint_names)}"
        )
    return Q


def _npy(p: Path) -> np.ndarray:
    try:
        Q = np.load(p, allow_pickle=False)
    except ValueError:  # numpy's refusal of object data
        raise ConfigurationError(f"{p} holds Python objects, not numbers; accepted: {ACCEPTED}") from None
    except OSError as exc:
        raise ConfigurationError(f"cannot read {p} as .npy ({exc}); accepted: {ACCEPTED}") from None
    if not np.issubdtype(Q.dtype, np.number) or np.issubdtype(Q.dtype, np.complexfloating):
        raise ConfigurationError(f"{p} holds {Q.dtype} data, not real numbers; accepted: {ACCEPTED}")
    return np.asarray(Q, dtype=float)


def _csv(p: Path, joint_names: list[str]) -> np.ndarray:
    try:
        lines = [ln.strip() for ln in p.read_text(encoding="utf-8").splitlines()]
    except UnicodeDecodeError:
        raise ConfigurationError(f"{p} is neither .npy nor CSV text; accepted: {ACCEPTED}") from None
    numbered = [(i + 1, ln) for i, ln in enumerate(lines) if ln and not ln.startswith("#")]
    if not numbered:
        raise ConfigurationError(f"{p} holds no configurations; accepted: {ACCEPTED}")
    order = list(range(len(joint_names)))
    first = [c.strip() for c in numbered[0][1].split(",")]
    if not all(_is_number(c) for c in first):  # a header of joint names
        unknown = [c for c in first if c not in joint_names]
        missing = [n for n in joint_names if n not in first]
        if unknown or missing or len(first) != len(joint_names):
            raise ConfigurationError(
                f"{p} line {numbered[0][0]}: the header {first} must name each joint once, "
                f"{joint_names} in any order (unknown: {unknown}, missing: {missing})"
            )
        order = [first.index(n) for n in joint_names]
        numbered = numbered[1:]
    rows = []
    for line_no, line in numbered:
        cells = [c.strip() for c in line.split(",")]
        bad = [c for c in cells if not _is_number(c)]
        if bad or len(cells) != len(joint_names):
            why = f"{bad[0]!r} is not a number" if bad else f"{len(cells)} values, expected {len(joint_names)}"
            raise ConfigurationError(f"{p} line {line_no}: {why}; accepted: {ACCEPTED}")
        rows.append([float(cells[k]) for k in order])
    return np.array(rows, dtype=float).reshape(-1, len(joint_names))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
