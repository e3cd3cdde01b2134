"""The defaults of the core's option structs as plain Python values.

The public option defaults (:class:`~fieldplan.planning.planner.PlanOptions`,
:class:`~fieldplan.planning.workspace.WorkspaceField`,
:class:`~fieldplan.planning.reactive.ReactiveController`) are read from a default-constructed
struct of :mod:`fieldplan._core`, where each is written once. They are copied out so that no
module keeps a native object alive until the interpreter exits, after the core is gone.
"""

from __future__ import annotations

from types import SimpleNamespace


def native_defaults(struct_type) -> SimpleNamespace:
    """Every bound field of a default-constructed ``struct_type`` (nested structs as namespaces too)."""
    return _values(struct_type())


def _values(struct) -> SimpleNamespace:
    out = {}
    for name, attr in vars(type(struct)).items():
        if isinstance(attr, property):
            value = getattr(struct, name)
            out[name] = value if isinstance(value, (bool, int, float)) else _values(value)
    return SimpleNamespace(**out)
