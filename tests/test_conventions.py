"""docs/conventions.md: the quaternion order beside MuJoCo's and mink's, and mimic joints folded
(fieldplan's q) and expanded (pinocchio's q), with the conversions both ways."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import need

import fieldplan as fp
from fieldplan.data import demo_urdf_path

PANDA = "panda_description/urdf/panda.urdf"


def test_quaternion_reorderings_are_inverse_and_keep_batches():
    q = np.random.default_rng(0).normal(size=(3, 2, 4))
    wxyz = fp.quat_xyzw_to_wxyz(q)
    assert wxyz.shape == (3, 2, 4)
    assert np.array_equal(wxyz[..., 0], q[..., 3]) and np.array_equal(wxyz[..., 1:], q[..., :3])
    assert np.array_equal(fp.quat_wxyz_to_xyzw(wxyz), q)
    assert fp.quat_wxyz_to_xyzw([1.0, 0.0, 0.0, 0.0]).tolist() == [0.0, 0.0, 0.0, 1.0]


def test_quaternion_helpers_raise_on_a_wrong_shape_and_an_unknown_order():
    with pytest.raises(fp.ShapeError, match=r"\(\.\.\., 4\)"):
        fp.quat_wxyz_to_xyzw([1.0, 0.0, 0.0])
    with pytest.raises(fp.ParameterError, match="'wxyz'"):
        fp.Pose("tcp", (0, 0, 0), (1, 0, 0, 0), quat_order="zyxw")


def test_pose_reads_a_mujoco_quaternion_with_quat_order_wxyz():
    half = np.sqrt(0.5)
    ros = fp.Pose("tcp", (0.5, 0.0, 0.2), (0.0, 0.0, half, half))      # 90 deg about z, (x, y, z, w)
    mujoco = fp.Pose("tcp", (0.5, 0.0, 0.2), (half, 0.0, 0.0, half), quat_order="wxyz")
    assert np.allclose(ros.matrix, mujoco.matrix)
    assert np.allclose(mujoco.quaternion, (0.0, 0.0, half, half))     # the record holds (x, y, z, w)
    assert np.allclose(mujoco.matrix[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    # the same numbers read in the default order are another rotation: 90 deg about x
    assert not np.allclose(fp.Pose("tcp", (0.5, 0.0, 0.2), (half, 0.0, 0.0, half)).matrix, ros.matrix)


def test_a_robot_without_mimic_joints_expands_to_itself():
    robot = fp.load_robot(demo_urdf_path())
    q = np.random.default_rng(1).uniform(robot.lower_limits, robot.upper_limits, (5, robot.n_dof))
    assert robot.moving_joint_names == robot.actuated_joint_names
    assert np.array_equal(robot.expand_mimic(q), q) and np.array_equal(robot.fold_mimic(q), q)


def test_panda_mimic_conversions_match_pinocchio(erd_path):
    pin = need("pinocchio")
    path = erd_path(PANDA)
    robot = fp.load_robot(path)
    model = pin.buildModelFromUrdf(str(path))
    assert (robot.n_dof, model.nq) == (8, 9)
    assert robot.moving_joint_names == tuple(model.names[1:])       # pinocchio's q order
    rng = np.random.default_rng(2)
    Q = rng.uniform(robot.lower_limits, robot.upper_limits, (20, robot.n_dof))
    full = robot.expand_mimic(Q)
    assert full.shape == (20, 9)
    assert np.array_equal(full[:, 8], full[:, 7])                     # finger 2 mimics finger 1
    data = model.createData()
    T = robot.fk(Q)
    for q, q_pin, T_q in zip(Q, full, T):
        pin.framesForwardKinematics(model, data, q_pin)
        for link in ("panda_leftfinger", "panda_rightfinger", "panda_hand"):
            M = data.oMf[model.getFrameId(link)]
            assert np.allclose(T_q[robot.link_index[link]][:3, :3], M.rotation, atol=1e-9)
            assert np.allclose(T_q[robot.link_index[link]][:3, 3], M.translation, atol=1e-9)
    assert np.array_equal(robot.fold_mimic(full), Q)
    assert np.array_equal(robot.fold_mimic(full[3]), Q[3])


def test_fold_mimic_raises_naming_a_follower_that_does_not_follow(erd_path):
    robot = fp.load_robot(erd_path(PANDA))
    full = robot.expand_mimic(np.zeros(robot.n_dof))
    full[8] = 0.03
    with pytest.raises(fp.ConfigurationError, match="'panda_finger_joint2' = 0.03 does not follow its leader "
                                                    "'panda_finger_joint1'"):
        robot.fold_mimic(full)
    with pytest.raises(fp.ShapeError, match=r"\(\.\.\., 9\)"):
        robot.fold_mimic(np.zeros(8))
    with pytest.raises(fp.ShapeError, match=r"\(\.\.\., 8\)"):
        robot.expand_mimic(np.zeros(9))
    full[8] = np.nan
    with pytest.raises(fp.ConfigurationError, match="'panda_finger_joint2' has the value nan"):
        robot.fold_mimic(full)


def test_a_clearance_is_the_signed_distance_with_the_padding_not_subtracted():
    """docs/conventions.md#clearance: PlanResult.min_clearance (printed as `minimum clearance`) is a
    certified lower bound of the path's signed distance, clearance_upper a distance met on it."""
    from fieldplan.app.demo import densify, min_clearance
    from fieldplan.data import demo_request_path, demo_scene_path, demo_srdf_path

    checker = fp.CollisionChecker(demo_urdf_path(), srdf=demo_srdf_path(), padding=0.01,
                                  scene=fp.load_planning_scene(demo_scene_path()))
    req = fp.load_motion_request(demo_request_path(), checker.robot)
    res = fp.plan(checker, req.start, req.goal, seed=0)
    assert res.success
    sampled = float(min_clearance(checker, densify(res.path, 0.002)).min())   # distances along the path
    assert res.min_clearance > checker.padding
    assert res.min_clearance <= sampled + 1e-9
    assert abs(res.clearance_upper - sampled) < 2e-3       # a distance, not distance minus padding
