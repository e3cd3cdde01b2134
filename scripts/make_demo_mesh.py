"""Generate the demo arm's wrist/gripper housing mesh (deterministic binary STL).

Usage: python scripts/make_demo_mesh.py [output.stl]
Default output: src/fieldplan/data/meshes/wrist.stl

The mesh is in the ``link7`` frame [m]: a flange disc (z 0..0.02), a gripper
housing box (z 0.02..0.09) and two fingers (z 0.09..0.14, y = +-0.035).
Pieces are concatenated, not unioned: only its convex hull matters to fieldplan.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

DEFAULT_OUT = (
    Path(__file__).resolve().parents[1] / "src" / "fieldplan" / "data" / "meshes" / "wrist.stl"
)


def _translated(mesh: trimesh.Trimesh, xyz) -> trimesh.Trimesh:
    mesh.apply_translation(np.asarray(xyz, dtype=float))
    return mesh


def make_wrist_mesh() -> trimesh.Trimesh:
    """The wrist mesh, ~120 triangles, coordinates rounded to 1e-6 m."""
    flange = _translated(
        trimesh.creation.cylinder(radius=0.045, height=0.02, sections=24), (0, 0, 0.01)
    )
    housing = _translated(trimesh.creation.box(extents=(0.07, 0.13, 0.07)), (0, 0, 0.055))
    fingers = [
        _translated(trimesh.creation.box(extents=(0.02, 0.015, 0.05)), (0, y, 0.115))
        for y in (-0.035, 0.035)
    ]
    mesh = trimesh.util.concatenate([flange, housing, *fingers])
    mesh = trimesh.Trimesh(np.round(mesh.vertices, 6), mesh.faces, process=False)
    return mesh


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else DEFAULT_OUT
    out.parent.mkdir(parents=True, exist_ok=True)
    mesh = make_wrist_mesh()
    out.write_bytes(trimesh.exchange.stl.export_stl(mesh))  # binary STL
    print(f"wrote {out} ({len(mesh.faces)} triangles, {out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
