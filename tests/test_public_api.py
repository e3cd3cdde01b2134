"""The public surface: every exported name exists and the seed signatures are honoured."""

from __future__ import annotations

import inspect

import fieldplan
from fieldplan import CollisionChecker, PotentialField


def test_all_names_exist():
    missing = [n for n in fieldplan.__all__ if not hasattr(fieldplan, n)]
    assert missing == []


def test_seed_signatures_are_drop_in():
    pf = inspect.signature(PotentialField.__init__).parameters
    assert [(n, p.default) for n, p in pf.items() if n != "self"] == [
        ("attractive_gain", 1.0),
        ("repulsive_gain", 100.0),
        ("influence_distance", 0.5),
    ]
    cc = list(inspect.signature(CollisionChecker.__init__).parameters.values())[1:4]
    assert [(p.name, p.default) for p in cc] == [
        ("urdf_path", inspect.Parameter.empty),
        ("backend", "builtin"),
        ("load_meshes", True),
    ]
    seed_methods = {
        (PotentialField, "compute_attractive_potential"): ["q", "q_goal"],
        (PotentialField, "compute_repulsive_potential"): ["q", "obstacles"],
        (PotentialField, "compute_gradient"): ["q", "q_goal", "obstacles"],
        (CollisionChecker, "check_collision"): ["thetalist"],
        (CollisionChecker, "_create_convex_hulls"): [],
        (CollisionChecker, "_transform_convex_hull"): ["convex_hull", "transform"],
    }
    for (cls, method), names in seed_methods.items():
        params = inspect.signature(getattr(cls, method)).parameters.values()
        positional = [p.name for p in params if p.kind is p.POSITIONAL_OR_KEYWORD and p.name != "self"]
        assert positional == names, (cls.__name__, method, positional)


def test_names_users_need_are_exported():
    from fieldplan.planning.motion import path_is_free, segment_is_free
    from fieldplan.planning.planner import PlanOptions, RepairResult

    assert fieldplan.PlanOptions is PlanOptions and fieldplan.RepairResult is RepairResult
    assert fieldplan.path_is_free is path_is_free and fieldplan.segment_is_free is segment_is_free
    assert {"PlanOptions", "RepairResult", "path_is_free", "segment_is_free"} <= set(fieldplan.__all__)


def test_every_exported_error_derives_from_fieldplan_error():
    errors = [getattr(fieldplan, n) for n in fieldplan.__all__ if n.endswith("Error")]
    assert len(errors) >= 15
    assert all(issubclass(e, fieldplan.FieldplanError) for e in errors)
    assert issubclass(fieldplan.MissingFileError, FileNotFoundError)
    assert issubclass(fieldplan.FieldplanWarning, UserWarning)


def test_the_package_is_marked_typed():
    """PEP 561: ``py.typed`` ships beside the modules (CI runs this on the installed wheel)."""
    from importlib.resources import files

    assert files("fieldplan").joinpath("py.typed").is_file()


def test_import_does_not_load_plotting():
    import subprocess
    import sys

    code = "import sys, fieldplan; print('matplotlib' in sys.modules, 'plotly' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False False"


def test_collision_checker_docstring_documents_every_argument():
    params = [p for p in inspect.signature(CollisionChecker.__init__).parameters if p != "self"]
    doc = CollisionChecker.__doc__ or ""
    undocumented = [p for p in params if f"``{p}``" not in doc]
    assert len(params) >= 12 and undocumented == []
