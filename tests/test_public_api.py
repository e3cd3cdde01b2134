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
    for method in ("compute_attractive_potential", "compute_repulsive_potential", "compute_gradient"):
        assert callable(getattr(PotentialField, method))
    for method in ("check_collision", "_create_convex_hulls", "_transform_convex_hull"):
        assert callable(getattr(CollisionChecker, method))


def test_import_does_not_load_plotting():
    import subprocess
    import sys

    code = "import sys, fieldplan; print('matplotlib' in sys.modules, 'plotly' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False False"
