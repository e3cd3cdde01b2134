"""Loading MJCF robots with meshes into a checker, each in a fresh Python process (median of
--repeat runs):

    python benchmarks/mjcf_load.py [--repeat 5]

The models are example-robot-data's xArm7 and Panda (7 DOF, STL collision meshes) as MuJoCo
itself converts them to MJCF (``MjModel.from_xml_path(urdf)`` then ``mj_saveLastXML``, into a
temporary folder), and robosuite-models' ViperX 300 S (6 DOF, the meshes robosuite ships).
Each row times, in one fresh process: ``import mujoco`` (after ``import fieldplan``), then
``CollisionChecker(path)``: MuJoCo's compile (visual geoms discarded), reading the model and
building the hulls and pairs. The peer is MuJoCo itself compiling the whole file
(``MjModel.from_xml_path``, after its import) in a fresh process.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from fieldplan.robot.example_robots import robots_dir

ERD = {"xarm7 (erd)": "xarm_description/urdf/xarm7.urdf", "panda (erd)": "panda_description/urdf/panda.urdf"}

CHECKER = """
import time, fieldplan
t = time.perf_counter()
import mujoco
t1 = time.perf_counter()
c = fieldplan.CollisionChecker({path!r})
print(c.robot.n_dof, len(c.body_links), t1 - t, time.perf_counter() - t1)
"""
MUJOCO = """
import time, mujoco
t = time.perf_counter()
mujoco.MjModel.from_xml_path({path!r})
print(time.perf_counter() - t)
"""


def fresh(code: str) -> list[str]:
    """The last line ``code`` prints in a fresh interpreter, split."""
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return out.strip().splitlines()[-1].split()


def converted(urdf: Path, out: Path) -> Path:
    """MuJoCo's MJCF of an example-robot-data URDF (mesh paths made absolute)."""
    text = urdf.read_text().replace("package://example-robot-data/robots/", f"{robots_dir()}/")
    text = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler strippath="false" fusestatic="false" '
                  r'discardvisual="true"/></mujoco>', text, count=1)
    out.mkdir(parents=True)
    (out / "robot.urdf").write_text(text)
    mujoco.mj_saveLastXML(str(out / "robot.xml"), mujoco.MjModel.from_xml_path(str(out / "robot.urdf")))
    return out / "robot.xml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="fresh processes per row (median)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        models = {name: converted(robots_dir() / rel, Path(tmp) / name.split()[0]) for name, rel in ERD.items()}
        spec = importlib.util.find_spec("robosuite_models")
        if spec is not None:
            root = Path(next(iter(spec.submodule_search_locations)))
            models["vx300s (robosuite-models)"] = root / "assets" / "robots" / "vx300s" / "robot.xml"
        print(f"{'model':<28} {'dof':>4} {'links':>6} {'import mujoco s':>16} {'checker s':>10} "
              f"{'mujoco compile s':>17}")
        for name, path in models.items():
            runs = [fresh(CHECKER.format(path=str(path))) for _ in range(args.repeat)]
            imp, ours = (float(np.median([float(r[i]) for r in runs])) for i in (2, 3))
            peer = float(np.median([float(fresh(MUJOCO.format(path=str(path)))[0]) for _ in range(args.repeat)]))
            print(f"{name:<28} {runs[0][0]:>4} {runs[0][1]:>6} {imp:>16.3f} {ours:>10.3f} {peer:>17.3f}")


if __name__ == "__main__":
    main()
