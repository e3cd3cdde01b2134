"""Checks of numeric arguments that several layers make; the error class is the caller's."""

from __future__ import annotations

import math

from .errors import ParameterError


def finite_real(
    value, name: str, *, positive: bool = False, nonneg: bool = False, error: type[Exception] = ParameterError
) -> float:
    """``value`` as a finite float (> 0 with ``positive``, >= 0 with ``nonneg``); else ``error``
    with a message naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(v):
        raise error(f"{name} must be finite, got {v}")
    if positive and v <= 0.0:
        raise error(f"{name} must be > 0, got {v}")
    if nonneg and v < 0.0:
        raise error(f"{name} must be >= 0, got {v}")
    return v
