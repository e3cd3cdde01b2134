"""Results made once per query or control tick."""

from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")


def frozen_record(cls: type[T], **fields) -> T:
    """An instance of the frozen dataclass ``cls`` (without slots) from every field by name,
    skipping its ``__init__``'s setattr per field: half the cost, for results made per query."""
    record = cls.__new__(cls)
    record.__dict__.update(fields)
    return record
