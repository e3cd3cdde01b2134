"""Backends agree: builtin vs urchin vs pybullet on the example-robot-data Panda (and more)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import erd_path, need

from fieldplan import errors
from fieldplan.errors import OptionalDependencyError, ParameterError, URDFParseError
from fieldplan.robot.backends import BACKENDS, load_robot_with, origin_from_matrix
from fieldplan.robot.model import JointType, Mesh, Origin, RobotModel
from fieldplan.robot.urdf import load_robot

PANDA = "panda_description/urdf/panda.urdf"
ARMS = [
    PANDA,
    "ur_description/urdf/ur5_robot.urdf",
    "kinova_description/robots/kinova.urdf",
    "xarm_description/urdf/xarm7.urdf",
]


def joint_values(model: RobotModel, reference: RobotModel, q: np.ndarray) -> dict[str, float]:
    """q (reference's actuated order) as a dict over ``model``'s actuated joints, applying the reference's mimics."""
    values = dict(zip(reference.actuated_joint_names, q))
    for j in reference.joints:
        if j.mimic is not None:
            values[j.name] = j.mimic.multiplier * values[j.mimic.joint] + j.mimic.offset
    return {name: values[name] for name in model.actuated_joint_names}


def assert_same_robot(
    ref: RobotModel, other: RobotModel, *, same_order: bool, mimic: bool, pybullet: bool = False
) -> None:
    assert set(other.link_names) == set(ref.link_names)
    assert other.root == ref.root
    if same_order:
        assert other.link_names == ref.link_names
        assert [j.name for j in other.joints] == [j.name for j in ref.joints]
        assert other.actuated_joint_names == ref.actuated_joint_names
    assert {j.name for j in other.joints} == {j.name for j in ref.joints}
    for j in other.joints:
        r = ref.joint[j.name]
        if pybullet and r.type is JointType.CONTINUOUS and r.limit is not None:
            # pybullet cannot tell a continuous joint with <limit> from a revolute one
            assert j.type is JointType.REVOLUTE
            assert (j.limit.lower, j.limit.upper) == pytest.approx(
                (r.limit.lower, r.limit.upper), abs=1e-12
            )
        else:
            assert j.type is r.type, j.name
        assert (j.parent, j.child) == (r.parent, r.child), j.name
        np.testing.assert_allclose(j.origin.matrix(), r.origin.matrix(), atol=1e-9, err_msg=j.name)
        np.testing.assert_allclose(j.axis, r.axis, atol=1e-9, err_msg=j.name)
        if r.type in (JointType.REVOLUTE, JointType.PRISMATIC):
            assert (j.limit.lower, j.limit.upper) == pytest.approx(
                (r.limit.lower, r.limit.upper), abs=1e-12
            )
        if mimic:
            assert j.mimic == r.mimic
    for link in other.links:
        r = ref.link[link.name]
        assert len(link.collisions) == len(r.collisions), link.name
        for a, b in zip(link.collisions, r.collisions):
            assert type(a.geometry) is type(b.geometry)
            np.testing.assert_allclose(a.origin.matrix(), b.origin.matrix(), atol=1e-9)
            if isinstance(a.geometry, Mesh):
                assert (
                    a.geometry.path == b.geometry.path
                    and a.geometry.filename == b.geometry.filename
                )
                assert a.geometry.scale == pytest.approx(b.geometry.scale)
            else:
                assert np.allclose(
                    np.ravel(list(vars(a.geometry).values())),
                    np.ravel(list(vars(b.geometry).values())),
                )


def test_unknown_backend_raises_parameter_error_listing_valid():
    with pytest.raises(ParameterError, match=r"'mujoco'.*\['builtin', 'urchin', 'pybullet'\]"):
        load_robot_with("mujoco", "x.urdf")


def test_builtin_backend_is_load_robot():
    path = erd_path(PANDA)
    assert load_robot_with("builtin", path) == load_robot(path)


@pytest.mark.parametrize("module, extra", [("urchin", "urchin"), ("pybullet", "pybullet")])
def test_missing_backend_package_raises_optional_dependency_error(monkeypatch, module, extra):
    import sys

    monkeypatch.setitem(sys.modules, module, None)  # makes "import module" raise ImportError
    with pytest.raises(OptionalDependencyError, match=rf"pip install 'fieldplan\[{extra}\]'"):
        load_robot_with(module, erd_path(PANDA))
    assert issubclass(OptionalDependencyError, errors.FieldplanError)


@pytest.mark.parametrize("backend", ["urchin", "pybullet"])
def test_backends_vet_the_xml_first(tmp_path, backend):
    secret = tmp_path / "secret.txt"
    secret.write_text("BACKEND-SECRET")
    f = tmp_path / "x.urdf"
    f.write_text(
        f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]><robot name="&x;"><link name="a"/></robot>'
    )
    with pytest.raises(URDFParseError) as info:
        load_robot_with(backend, f)
    assert "BACKEND-SECRET" not in str(info.value)


@pytest.mark.parametrize("rel", ARMS)
def test_urchin_agrees_with_builtin(rel):
    need("urchin")
    path = erd_path(rel)
    ref = load_robot(path)
    other = load_robot_with("urchin", path)
    assert other.source == ref.source and other.name == ref.name
    assert_same_robot(ref, other, same_order=True, mimic=True)
    rng = np.random.default_rng(0)
    lo, hi = (
        np.nan_to_num(ref.lower_limits, neginf=-np.pi),
        np.nan_to_num(ref.upper_limits, posinf=np.pi),
    )
    Q = rng.uniform(lo, hi, size=(20, ref.n_dof))
    np.testing.assert_allclose(other.fk(Q), ref.fk(Q), atol=1e-9)


@pytest.mark.parametrize("rel", ARMS)
def test_pybullet_agrees_with_builtin(rel):
    need("pybullet")
    path = erd_path(rel)
    ref = load_robot(path)
    other = load_robot_with("pybullet", path)
    # pybullet ignores <mimic> and orders links by its own traversal: compare by name.
    assert_same_robot(ref, other, same_order=False, mimic=False, pybullet=True)
    assert all(j.mimic is None for j in other.joints)
    followers = {j.name for j in ref.joints if j.mimic is not None}
    assert set(other.actuated_joint_names) == set(ref.actuated_joint_names) | followers
    rng = np.random.default_rng(1)
    lo, hi = (
        np.nan_to_num(ref.lower_limits, neginf=-np.pi),
        np.nan_to_num(ref.upper_limits, posinf=np.pi),
    )
    for q in rng.uniform(lo, hi, size=(10, ref.n_dof)):
        T_ref = ref.fk(q)
        T_other = other.fk(joint_values(other, ref, q))
        for name in ref.link_names:
            np.testing.assert_allclose(
                T_other[other.link_index[name]], T_ref[ref.link_index[name]], atol=1e-9
            )


def test_panda_fk_matches_pybullet_link_states():
    """Independent oracle: pybullet's own forward kinematics (URDF link frames) vs our parse + fk."""
    p = need("pybullet")
    path = erd_path(PANDA)
    ref = load_robot(path)
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
        index = {
            p.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i
            for i in range(p.getNumJoints(body, physicsClientId=cid))
        }
        rng = np.random.default_rng(2)
        for q in rng.uniform(ref.lower_limits, ref.upper_limits, size=(10, ref.n_dof)):
            values = joint_values(ref, ref, q)
            values["panda_finger_joint2"] = values[
                "panda_finger_joint1"
            ]  # mimic, set by hand in pybullet
            for name, v in values.items():
                p.resetJointState(body, index[name], v, physicsClientId=cid)
            T = ref.fk(q)
            for j in ref.joints:
                state = p.getLinkState(
                    body, index[j.name], computeForwardKinematics=True, physicsClientId=cid
                )
                M = np.eye(4)
                M[:3, :3] = np.reshape(p.getMatrixFromQuaternion(state[5]), (3, 3))
                M[:3, 3] = state[4]
                # pybullet's link states carry ~1e-7 round-off (single-precision quaternion
                # path); our parse is checked to 1e-9 against urchin/yourdfpy elsewhere.
                np.testing.assert_allclose(
                    T[ref.link_index[j.child]], M, atol=1e-6, err_msg=j.child
                )
    finally:
        p.disconnect(physicsClientId=cid)


@pytest.mark.parametrize("backend", ["urchin", "pybullet"])
def test_backend_uses_package_dirs(tmp_path, backend):
    need(backend)
    import trimesh

    (tmp_path / "pkg" / "m").mkdir(parents=True)
    trimesh.creation.box(extents=(1, 1, 1)).export(tmp_path / "pkg" / "m" / "b.stl")
    f = tmp_path / "elsewhere" / "r.urdf"
    f.parent.mkdir()
    f.write_text(
        '<robot name="r"><link name="a"><inertial><mass value="1"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'
        '<collision><origin xyz="0.1 0.2 0.3" rpy="0.3 0.2 0.1"/>'
        '<geometry><mesh filename="package://pkg/m/b.stl" scale="2 2 2"/></geometry></collision></link></robot>'
    )
    r = load_robot_with(backend, f, package_dirs=[tmp_path])
    g = r.links[0].collisions[0]
    assert g.geometry.path == (tmp_path / "pkg" / "m" / "b.stl").resolve()
    assert g.geometry.filename == "package://pkg/m/b.stl" and g.geometry.scale == pytest.approx(
        (2, 2, 2)
    )
    np.testing.assert_allclose(
        g.origin.matrix(), Origin((0.1, 0.2, 0.3), (0.3, 0.2, 0.1)).matrix(), atol=1e-9
    )


@pytest.mark.parametrize(
    "rpy",
    [
        (0.0, 0.0, 0.0),
        (0.3, -1.2, 2.9),
        (np.pi, 0.1, -0.2),
        (0.4, np.pi / 2, 0.0),
        (0.4, -np.pi / 2, 0.7),
    ],
)
def test_origin_from_matrix_round_trips(rpy):
    T = Origin((1.0, -2.0, 3.0), tuple(rpy)).matrix()
    np.testing.assert_allclose(origin_from_matrix(T).matrix(), T, atol=1e-12)


def test_backends_constant_lists_the_three():
    assert BACKENDS == ("builtin", "urchin", "pybullet")
