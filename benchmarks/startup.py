"""Where a new user meets fieldplan: import, building checkers, the first and later demo runs.

Each measurement runs in a fresh Python process (nothing cached in memory),
the median of --repeat runs:

    python benchmarks/startup.py [--repeat 5] [--only panda g1]

* ``import fieldplan``;
* ``CollisionChecker`` for the Panda with its SRDF, and for the G1 humanoid
  (example-robot-data's 29-DOF G1, which it ships without an SRDF), after the
  import;
* ``fieldplan demo`` end to end (the first run after install is the first line
  of the repeats; there is no compile step or cache to warm).

The peer is pinocchio + coal building the same Panda collision model
(``buildModelFromUrdf`` + ``buildGeomFromUrdf`` with its meshes) in a fresh process.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from fieldplan.robot.example_robots import ROBOTS as LIBRARY_ROBOTS

#: Robots whose checker is timed: short name -> (URDF, SRDF or None), inside example-robot-data's
#: ``robots`` folder (``fieldplan.robot.example_robots.robots_dir``).
ROBOTS = {
    "panda": LIBRARY_ROBOTS["panda"],
    "g1": ("g1_description/urdf/g1_29dof_rev_1_0.urdf", None),
}


def fresh(code: str) -> float:
    """Seconds that ``code`` (which prints its own timing) reports from a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


IMPORT = "import time; t = time.perf_counter(); import fieldplan; print(time.perf_counter() - t)"
CHECKER = """
import time, fieldplan
from fieldplan.robot.example_robots import robots_dir
urdf, srdf = {files!r}
root = robots_dir()
t = time.perf_counter()
fieldplan.CollisionChecker(root / urdf, srdf=None if srdf is None else root / srdf)
print(time.perf_counter() - t)
"""
PINOCCHIO = """
import time
from fieldplan.robot.example_robots import robot_files
urdf, srdf = robot_files("panda")
t = time.perf_counter()
import pinocchio as pin
m = pin.buildModelFromUrdf(str(urdf))
g = pin.buildGeomFromUrdf(m, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(urdf.parents[4])])
g.addAllCollisionPairs()
pin.removeCollisionPairs(m, g, str(srdf))
print(time.perf_counter() - t)
"""


def demo_seconds() -> float:
    exe = shutil.which("fieldplan")
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        subprocess.run([exe, "demo", "--out", out], check=True, capture_output=True)
        return time.perf_counter() - t


#: The rows, in the order they run.
ROWS = ("import", "panda", "pinocchio", "g1", "demo")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", nargs="+", choices=ROWS, default=list(ROWS), help="rows to time (default: all)")
    args = ap.parse_args(argv)
    rows = {
        "import": ("import fieldplan", lambda: fresh(IMPORT)),
        "panda": ("CollisionChecker, Panda + SRDF", lambda: fresh(CHECKER.format(files=ROBOTS["panda"]))),
        "pinocchio": ("pinocchio + coal model, Panda + SRDF", lambda: fresh(PINOCCHIO)),
        "g1": ("CollisionChecker, G1 humanoid (no SRDF)", lambda: fresh(CHECKER.format(files=ROBOTS["g1"]))),
        "demo": ("fieldplan demo (whole run)", demo_seconds),
    }
    print(f"median of {args.repeat} fresh processes [s] (first run in brackets)")
    for key in ROWS:
        if key not in args.only:
            continue
        name, fn = rows[key]
        t = [fn() for _ in range(args.repeat)]
        print(f"  {name:<40} {np.median(t):7.3f}   ({t[0]:.3f})")
    print("targets: import <= 0.4 s; Panda checker <= 0.3 s; G1 checker <= 3 s; first demo <= 15 s, later <= 6 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
