"""How commands print: JSON documents and the numbers of the text output."""

from __future__ import annotations

import enum
import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def plain(x: Any) -> Any:
    """``x`` with numpy types, paths, enums and tuples turned into JSON-ready Python values."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, set, frozenset)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, np.generic):
        return plain(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, enum.Enum):
        return x.name.lower() if not isinstance(x.value, str) else x.value
    if isinstance(x, Path):
        return str(x)
    return x


def print_json(doc: dict) -> None:
    print(json.dumps(plain(doc), indent=2))


def fmt_vec(v, digits: int = 4) -> str:
    return "(" + ", ".join(f"{float(x):.{digits}f}" for x in v) + ")"


def fmt_dist(d: float) -> str:
    return "inf (nothing to check)" if not math.isfinite(d) else f"{d:.4f} m"


def yes(flag: bool) -> str:
    return "yes" if flag else "NO"
