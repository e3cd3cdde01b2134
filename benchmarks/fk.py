"""Batched forward kinematics: fieldplan vs pinocchio, Panda, one thread, same process.

fieldplan: one ``Kinematics.fk(Q)`` call on N configurations (one thread).
pinocchio: the usual Python loop of ``forwardKinematics`` + ``updateFramePlacements``.
The cases run interleaved, round by round; prints configurations per second
(median round) and the ratio to pinocchio (median of the per-round ratios).

    python benchmarks/fk.py [--n-ours 100000] [--n-pin 10000] [--rounds 7]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import importlib.metadata
from pathlib import Path

import numpy as np

PANDA = "panda_description/urdf/panda.urdf"


def erd_file(rel: str) -> Path:
    base = importlib.metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots"
    )
    return Path(base) / rel


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-ours", type=int, default=100_000, help="configurations for fieldplan")
    ap.add_argument("--n-pin", type=int, default=10_000, help="configurations for pinocchio")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=7, help="interleaved timing rounds")
    args = ap.parse_args(argv)

    import pinocchio as pin

    from fieldplan.app.bench import interleaved_times, median_ratio
    from fieldplan.robot.urdf import load_robot

    path = erd_file(PANDA)
    robot = load_robot(path, resolve_meshes=False)
    kin = robot.kinematics
    rng = np.random.default_rng(args.seed)
    Q = rng.uniform(robot.lower_limits, robot.upper_limits, size=(args.n_ours, robot.n_dof))

    pm = pin.buildModelFromUrdf(str(path))
    pd = pm.createData()
    child = {j.name: kin.link_index(j.child) for j in robot.joints}
    pin_joints = [(pm.joints[i].idx_q, child[pm.names[i]]) for i in range(1, pm.njoints)]
    if any(pm.joints[i].nq != 1 for i in range(1, pm.njoints)):
        raise SystemExit("benchmark assumes one q per pinocchio joint")

    def to_pin(q):
        out = np.zeros(pm.nq)
        for idx_q, c in pin_joints:
            out[idx_q] = kin.mult[c] * q[kin.qidx[c]] + kin.offset[c]
        return out

    Q_pin = [to_pin(q) for q in Q[: args.n_pin]]  # conversion not timed

    # first touches of the caches, and agreement on a few configurations
    T = kin.fk(Q[:100], parallel=False)
    frame_ids = [pm.getFrameId(n, pin.BODY) for n in kin.link_names]
    worst = 0.0
    for n in range(100):
        pin.forwardKinematics(pm, pd, Q_pin[n])
        pin.updateFramePlacements(pm, pd)
        Tp = np.stack([pd.oMf[f].homogeneous for f in frame_ids])
        worst = max(worst, float(np.abs(Tp - T[n]).max()))

    def run_pin():
        fwd, upd = pin.forwardKinematics, pin.updateFramePlacements
        for q in Q_pin:
            fwd(pm, pd, q)
            upd(pm, pd)

    Q_small = Q[: args.n_pin]
    buf_small = np.empty((args.n_pin, kin.n_links, 4, 4))
    buf = np.empty((args.n_ours, kin.n_links, 4, 4))
    cases = [
        (f"fieldplan fk, same {args.n_pin} configs", args.n_pin,
         lambda: kin.fk(Q_small, parallel=False)),
        (f"fieldplan fk(out=buf), same {args.n_pin}", args.n_pin,
         lambda: kin.fk(Q_small, parallel=False, out=buf_small)),
        (f"fieldplan fk, {args.n_ours} configs", args.n_ours,
         lambda: kin.fk(Q, parallel=False)),
        (f"fieldplan fk(out=buf), {args.n_ours}", args.n_ours,
         lambda: kin.fk(Q, parallel=False, out=buf)),
    ]
    for _, _, fn in cases:  # first touches outside the timing
        fn()
    run_pin()
    calls = {"pinocchio": run_pin, **{label: fn for label, _, fn in cases}}
    times = interleaved_times(calls, args.rounds)
    rate_pin = args.n_pin / np.median(times["pinocchio"])
    print(f"robot: {robot.name} ({kin.n_links} links, {kin.n_dof} dof), "
          f"one thread, max |T - T_pin| = {worst:.1e}, "
          f"median of {args.rounds} interleaved rounds")
    print(f"{'pinocchio fk+frames loop, ' + str(args.n_pin) + ' configs':42s} {rate_pin:14,.0f} configs/s")
    for label, n, _ in cases:
        rate = n / np.median(times[label])
        # per-round ratio of configurations per second
        ratio = median_ratio(times["pinocchio"] / args.n_pin, times[label] / n)
        print(f"{label:42s} {rate:14,.0f} configs/s   {ratio:5.1f}x pinocchio")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
