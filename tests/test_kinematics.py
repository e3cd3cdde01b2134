"""Forward kinematics and point Jacobians: closed forms, finite differences, pinocchio oracle."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import need
from hypothesis import given, settings
from hypothesis import strategies as st

from fieldplan import _core
from fieldplan.errors import ConfigurationError, ShapeError, URDFValidationError
from fieldplan.robot.kinematics import (
    JOINT_FIXED,
    JOINT_PRISMATIC,
    JOINT_REVOLUTE,
    STREAM_BYTES,
    Kinematics,
    UnknownLinkError,
)
from fieldplan.robot.model import (
    Joint,
    JointLimit,
    JointType,
    Link,
    Mimic,
    Origin,
    RobotModel,
    rpy_matrix,
)

R, C, P, F = JointType.REVOLUTE, JointType.CONTINUOUS, JointType.PRISMATIC, JointType.FIXED


# --------------------------------------------------------------------------- helpers


def make_model(joints: list[Joint], root: str = "base", name: str = "test") -> RobotModel:
    links = [root] + [j.child for j in joints]
    return RobotModel(name=name, links=tuple(Link(n) for n in links), joints=tuple(joints), root=root)


def J(name, type_, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=(0, 0, 1), mimic=None):
    limit = None if type_ in (F, C) else JointLimit(-3.0, 3.0)
    return Joint(name, type_, parent, child, Origin(xyz, rpy), axis, limit, mimic)


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def transform(Rm=None, p=(0, 0, 0)):
    T = np.eye(4)
    T[:3, :3] = np.eye(3) if Rm is None else Rm
    T[:3, 3] = p
    return T


def assert_close(actual, expected, atol):
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert np.isfinite(actual).all(), "result contains NaN/inf"
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    np.testing.assert_allclose(actual, expected, rtol=0, atol=atol)


def planar_arm(l1=0.7, l2=0.4):
    return make_model(
        [
            J("j1", R, "base", "link1"),
            J("j2", R, "link1", "link2", xyz=(l1, 0, 0)),
            J("tip_joint", F, "link2", "tip", xyz=(l2, 0, 0)),
        ]
    )


def branchy_model():
    """A tree with every feature: branching, fixed chains, prismatic, continuous, mimic (chain)."""
    return make_model(
        [
            J("j1", R, "base", "a", xyz=(0.1, 0.0, 0.3), rpy=(0.2, -0.1, 0.4), axis=(0, 0, 1)),
            J("f1", F, "a", "a_fixed", xyz=(0.0, 0.2, 0.0), rpy=(0.5, 0.0, 0.0), axis=(0, 0, 0)),
            J("f2", F, "a_fixed", "a_fixed2", xyz=(0.05, 0.0, 0.1), rpy=(0.0, 0.3, 0.0)),
            J("s1", P, "a_fixed2", "slider", xyz=(0.0, 0.0, 0.2), rpy=(0.1, 0.2, 0.3), axis=(1, 2, 2)),
            J("c1", C, "slider", "wheel", xyz=(0.3, 0.0, 0.0), rpy=(0.0, 0.0, 1.0), axis=(0, 1, 0)),
            J("j2", R, "a", "b", xyz=(0.4, 0.0, 0.0), rpy=(-0.3, 0.0, 0.2), axis=(1, 1, 0)),
            J("m1", R, "b", "mim", xyz=(0.2, 0.1, 0.0), axis=(0, 0, 1), mimic=Mimic("j2", -2.0, 0.3)),
            J("m2", P, "mim", "mim2", xyz=(0.1, 0.0, 0.0), axis=(0, 1, 0), mimic=Mimic("s1", 0.5, 0.05)),
            J("m3", R, "mim2", "mim3", xyz=(0.0, 0.1, 0.0), axis=(1, 0, 0), mimic=Mimic("m1", 1.5, -0.2)),
        ]
    )


def reference_fk(model: RobotModel, values: dict[str, float]) -> dict[str, np.ndarray]:
    """Recursive per-joint FK in plain numpy (values for every moving joint, incl. mimic)."""
    out = {model.root: np.eye(4)}
    pj = model.parent_joint

    def world(link):
        if link not in out:
            j = pj[link]
            a = np.asarray(j.axis, float)
            motion = np.eye(4)
            if j.type in (R, C):
                a = a / np.linalg.norm(a)
                K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
                th = values[j.name]
                motion[:3, :3] = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
            elif j.type is P:
                motion[:3, 3] = a / np.linalg.norm(a) * values[j.name]
            out[link] = world(j.parent) @ j.origin.matrix() @ motion
        return out[link]

    return {n: world(n) for n in model.link_names}


def central_fd_point_jacobian(kin: Kinematics, q, link, point, h=1e-6):
    li = kin.link_index(link)
    cols = []
    for d in range(kin.n_dof):
        dq = np.zeros(kin.n_dof)
        dq[d] = h
        Tp, Tm = kin.fk(q + dq)[li], kin.fk(q - dq)[li]
        pp = Tp[:3, :3] @ point + Tp[:3, 3]
        pm = Tm[:3, :3] @ point + Tm[:3, 3]
        cols.append((pp - pm) / (2 * h))
    return np.stack(cols, axis=-1)


# --------------------------------------------------------------------------- closed forms


def test_planar_arm_matches_closed_form():
    l1, l2 = 0.7, 0.4
    kin = Kinematics(planar_arm(l1, l2))
    rng = np.random.default_rng(1)
    for q1, q2 in rng.uniform(-3, 3, size=(20, 2)):
        T = kin.fk([q1, q2])
        assert T.shape == (4, 4, 4)
        tip = kin.link_index("tip")
        expected_tip = transform(
            rot_z(q1 + q2), (l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2), 0)
        )
        assert_close(T[tip], expected_tip, 1e-12)
        assert_close(T[kin.link_index("link1")], transform(rot_z(q1)), 1e-12)
        assert_close(T[kin.link_index("link2")], transform(rot_z(q1 + q2), (l1 * np.cos(q1), l1 * np.sin(q1), 0)), 1e-12)
        assert_close(T[kin.link_index("base")], np.eye(4), 0)


def test_prismatic_translates_along_normalised_axis_in_joint_frame():
    rpy = (0.3, -0.2, 0.5)
    model = make_model([J("s", P, "base", "slide", xyz=(1, 2, 3), rpy=rpy, axis=(0, 3, 4))])
    kin = Kinematics(model)
    d = 0.37
    expected = transform(rpy_matrix(rpy), (1, 2, 3)) @ transform(np.eye(3), (0, 0.6 * d, 0.8 * d))
    assert_close(kin.fk([d])[1], expected, 1e-14)
    assert kin.jtype[1] == JOINT_PRISMATIC


def test_continuous_joint_has_no_limit_and_wraps():
    model = make_model([J("c", C, "base", "wheel", axis=(0, 0, 1))])
    kin = Kinematics(model)
    assert model.lower_limits[0] == -np.inf
    assert kin.jtype[1] == JOINT_REVOLUTE
    assert_close(kin.fk([7.0])[1], kin.fk([7.0 - 2 * np.pi])[1], 1e-12)
    assert_close(kin.fk([7.0])[1], transform(rot_z(7.0)), 1e-12)


def test_fk_does_not_enforce_joint_limits():
    kin = Kinematics(planar_arm())
    T = kin.fk([10.0, -10.0])  # limits are [-3, 3]
    assert_close(T[1], transform(rot_z(10.0)), 1e-12)


def test_fixed_chain_composes_origins():
    O1 = Origin((0.1, 0.2, 0.3), (0.4, 0.5, 0.6))
    O2 = Origin((-0.3, 0.0, 0.2), (0.0, -0.7, 0.1))
    O3 = Origin((0.0, 0.5, 0.0), (0.2, 0.0, 0.0))
    model = make_model(
        [
            J("f1", F, "base", "a", xyz=O1.xyz, rpy=O1.rpy, axis=(0, 0, 0)),
            J("f2", F, "a", "b", xyz=O2.xyz, rpy=O2.rpy),
            J("r", R, "b", "c", xyz=O3.xyz, rpy=O3.rpy, axis=(0, 0, 1)),
        ]
    )
    kin = Kinematics(model)
    assert kin.n_dof == 1
    q = 0.8
    T = kin.fk([q])
    assert_close(T[kin.link_index("b")], O1.matrix() @ O2.matrix(), 1e-14)
    assert_close(T[kin.link_index("c")], O1.matrix() @ O2.matrix() @ O3.matrix() @ transform(rot_z(q)), 1e-14)
    assert list(kin.jtype) == [JOINT_FIXED, JOINT_FIXED, JOINT_FIXED, JOINT_REVOLUTE]


def test_all_fixed_robot_has_zero_dof():
    model = make_model([J("f1", F, "base", "a", xyz=(1, 0, 0))])
    kin = Kinematics(model)
    assert kin.n_dof == 0
    assert_close(kin.fk(np.zeros(0))[1], transform(p=(1, 0, 0)), 0)
    assert kin.fk(np.zeros((5, 0))).shape == (5, 2, 4, 4)


def test_mimic_follows_leader_with_multiplier_and_offset():
    model = make_model(
        [
            J("lead", R, "base", "a", axis=(0, 0, 1)),
            J("follow", R, "base", "b", xyz=(1, 0, 0), axis=(0, 0, 1), mimic=Mimic("lead", -2.0, 0.3)),
            J("follow2", R, "b", "c", axis=(0, 0, 1), mimic=Mimic("follow", 0.5, 0.1)),
        ]
    )
    kin = Kinematics(model)
    assert kin.n_dof == 1 and kin.joint_names == ("lead",)
    q = 0.4
    T = kin.fk([q])
    v_follow = -2.0 * q + 0.3
    v_follow2 = 0.5 * v_follow + 0.1
    assert_close(T[kin.link_index("b")], transform(rot_z(v_follow), (1, 0, 0)), 1e-14)
    assert_close(T[kin.link_index("c")], transform(rot_z(v_follow + v_follow2), (1, 0, 0)), 1e-14)
    assert kin.qidx[kin.link_index("c")] == 0
    assert kin.mult[kin.link_index("c")] == pytest.approx(-1.0)
    assert kin.offset[kin.link_index("c")] == pytest.approx(0.25)


def test_branchy_model_matches_reference_recursion():
    model = branchy_model()
    kin = Kinematics(model)
    assert kin.joint_names == ("j1", "s1", "c1", "j2")
    rng = np.random.default_rng(3)
    for q in rng.uniform(-2, 2, size=(25, kin.n_dof)):
        values = dict(zip(kin.joint_names, q))
        values["m1"] = -2.0 * values["j2"] + 0.3
        values["m2"] = 0.5 * values["s1"] + 0.05
        values["m3"] = 1.5 * values["m1"] - 0.2
        ref = reference_fk(model, values)
        T = kin.fk(q)
        for i, name in enumerate(kin.link_names):
            assert_close(T[i], ref[name], 1e-13)


def test_topological_order_lists_parents_first():
    kin = Kinematics(branchy_model())
    position = {int(i): k for k, i in enumerate(kin.order)}
    assert sorted(position) == list(range(kin.n_links))
    for i in range(kin.n_links):
        if kin.parent[i] >= 0:
            assert position[int(kin.parent[i])] < position[i]


def test_links_out_of_document_order_are_handled():
    # children listed before their parents in the document
    joints = (J("j2", R, "a", "b", xyz=(1, 0, 0)), J("j1", R, "base", "a"))
    model = RobotModel("x", tuple(Link(n) for n in ("b", "a", "base")), joints, "base")
    kin = Kinematics(model)
    assert kin.joint_names == ("j2", "j1")
    T = kin.fk([0.5, 0.25])
    assert_close(T[0], transform(rot_z(0.75), (np.cos(0.25), np.sin(0.25), 0)), 1e-14)


def test_ancestors_mask_marks_upstream_actuated_joints():
    kin = Kinematics(branchy_model())
    m = {name: set(np.flatnonzero(kin.ancestors_mask[i])) for i, name in enumerate(kin.link_names)}
    j1, s1, c1, j2 = range(4)
    assert m["base"] == set()
    assert m["a"] == m["a_fixed"] == m["a_fixed2"] == {j1}
    assert m["slider"] == {j1, s1}
    assert m["wheel"] == {j1, s1, c1}
    assert m["b"] == {j1, j2}
    assert m["mim"] == {j1, j2}
    assert m["mim2"] == m["mim3"] == {j1, j2, s1}
    assert kin.ancestors_mask.shape == (kin.n_links, kin.n_dof)
    assert kin.ancestors_mask.dtype == bool


# --------------------------------------------------------------------------- batching

BRANCHY_KIN = Kinematics(branchy_model())



@pytest.mark.parametrize("lead", [(), (1,), (3, 1, 2), (4,), (0,)])
def test_fk_batch_shapes_match_looped(lead):
    kin = Kinematics(branchy_model())
    rng = np.random.default_rng(5)
    Q = rng.uniform(-2, 2, size=lead + (kin.n_dof,))
    T = kin.fk(Q)
    assert T.shape == lead + (kin.n_links, 4, 4)
    assert T.dtype == np.float64
    for idx in np.ndindex(*lead):
        assert_close(T[idx], kin.fk(Q[idx]), 0)


@settings(max_examples=30, deadline=None)
@given(
    lead=st.lists(st.integers(1, 3), min_size=0, max_size=3).map(tuple),
    seed=st.integers(0, 2**32 - 1),
)
def test_fk_batched_equals_looped_property(lead, seed):
    kin = BRANCHY_KIN
    Q = np.random.default_rng(seed).uniform(-4, 4, size=lead + (kin.n_dof,))
    T = kin.fk(Q)
    flat = T.reshape(-1, kin.n_links, 4, 4)
    for n, q in enumerate(Q.reshape(-1, kin.n_dof)):
        assert_close(flat[n], kin.fk(q), 0)
    # rotations stay orthonormal
    Rs = flat[..., :3, :3]
    assert_close(Rs @ np.swapaxes(Rs, -1, -2), np.broadcast_to(np.eye(3), Rs.shape), 1e-12)



def test_fk_accepts_lists_tuples_and_ints():
    kin = Kinematics(planar_arm())
    expected = kin.fk(np.array([1.0, 0.0]))
    assert_close(kin.fk([1, 0]), expected, 0)
    assert_close(kin.fk((1.0, 0.0)), expected, 0)
    assert kin.fk([[1, 0], [1, 0]]).shape == (2, 4, 4, 4)


def test_fk_dict_input_matches_array_and_broadcasts():
    kin = Kinematics(branchy_model())
    q = np.array([0.1, 0.2, 0.3, 0.4])
    d = dict(zip(reversed(kin.joint_names), reversed(q)))  # order of keys is irrelevant
    assert_close(kin.fk(d), kin.fk(q), 0)
    batched = {"j1": np.array([0.1, 0.5]), "s1": 0.2, "c1": 0.3, "j2": 0.4}
    T = kin.fk(batched)
    assert T.shape == (2, kin.n_links, 4, 4)
    assert_close(T[1], kin.fk([0.5, 0.2, 0.3, 0.4]), 0)


def test_model_fk_delegates_to_kinematics():
    model = planar_arm()
    assert model.kinematics is model.kinematics
    assert_close(model.fk([0.3, 0.2]), Kinematics(model).fk([0.3, 0.2]), 0)


def test_parallel_kernel_matches_serial():
    kin = Kinematics(branchy_model())
    Q = np.random.default_rng(7).uniform(-3, 3, size=(500, kin.n_dof))
    assert_close(kin.fk(Q, parallel=True), kin.fk(Q, parallel=False), 0)
    pts = np.random.default_rng(8).normal(size=(3, 3))
    links = ["wheel", "mim3", "b"]
    a = kin.points_and_jacobians(Q, links, pts, parallel=True)
    b = kin.points_and_jacobians(Q, links, pts, parallel=False)
    assert_close(a[0], b[0], 0)
    assert_close(a[1], b[1], 0)


@pytest.mark.parametrize("parallel", [False, True])
def test_batch_across_block_boundaries_matches_looped(parallel):
    kin = BRANCHY_KIN
    B = _core.BLOCK
    Q = np.random.default_rng(15).uniform(-5, 5, size=(2 * B + 3, kin.n_dof))
    T = kin.fk(Q, parallel=parallel)
    for n in (0, B - 1, B, B + 1, 2 * B, 2 * B + 2):
        assert_close(T[n], kin.fk(Q[n]), 0)
        assert_close(T[n], reference_fk_array(kin, Q[n]), 1e-13)


def reference_fk_array(kin, q):
    values = dict(zip(kin.joint_names, q))
    values["m1"] = -2.0 * values["j2"] + 0.3
    values["m2"] = 0.5 * values["s1"] + 0.05
    values["m3"] = 1.5 * values["m1"] - 0.2
    ref = reference_fk(kin.model, values)
    return np.stack([ref[n] for n in kin.link_names])


def test_joint_sin_and_cos_match_libm_to_one_ulp():
    """A z joint at the origin: its pose holds cos and sin of the angle exactly as the core computes them."""
    kin = Kinematics(make_model([J("c", C, "base", "wheel")]))
    x = np.concatenate(
        [
            np.random.default_rng(16).uniform(-100, 100, 20_000),
            np.linspace(-8, 8, 20_001),
            np.arange(-40, 41) * (np.pi / 4),  # quadrant boundaries
            [0.0, -0.0, 1e-300, 5e5, -9.9e5, 1e6, -3.3e9, 1e300],  # the last three: libm
        ]
    )
    T = kin.fk(x[:, None])[:, 1]
    assert np.all(np.abs(T[:, 0, 0] - np.cos(x)) <= 4.5e-16)
    assert np.all(np.abs(T[:, 1, 0] - np.sin(x)) <= 4.5e-16)
    big = np.abs(x) >= 1e6
    assert np.array_equal(T[big, 1, 0], np.sin(x[big])) and np.array_equal(T[big, 0, 0], np.cos(x[big]))


def test_fk_handles_huge_angles():
    kin = Kinematics(make_model([J("c", C, "base", "wheel")]))
    for v in (1e7, -2.5e12):
        for T in (kin.fk([v])[1], kin.fk(np.full((_core.BLOCK + 1, 1), v))[-1, 1]):
            assert_close(T, transform(rot_z(v)), 1e-15)


@pytest.mark.parametrize("axis", [(0, 0, 1), (0, 0, -2), (1e-9, 0, 1), (0, 1e-13, -1), (0, 1, 0)])
def test_z_axis_fast_path_matches_rodrigues(axis):
    """Revolute +-z axes take a shortcut in the kernels; nearly-z axes must not."""
    model = make_model(
        [
            J("j1", R, "base", "a", xyz=(0.1, 0.2, 0.3), rpy=(0.4, -0.5, 0.6), axis=axis),
            J("j2", R, "a", "b", xyz=(0.3, 0.0, 0.1), rpy=(-0.2, 0.1, 0.7), axis=axis),
        ]
    )
    kin = Kinematics(model)
    Q = np.random.default_rng(18).uniform(-4, 4, size=(_core.BLOCK + 5, 2))
    T = kin.fk(Q, parallel=False)
    for n in (0, 7, _core.BLOCK + 4):
        ref = reference_fk(model, {"j1": Q[n, 0], "j2": Q[n, 1]})
        assert_close(T[n], np.stack([ref[x] for x in kin.link_names]), 1e-14)
        assert_close(kin.fk(Q[n]), T[n], 0)


@pytest.mark.parametrize("parallel", [False, True])
def test_large_batches_stream_the_same_poses(parallel):
    """Outputs past STREAM_BYTES are written with non-temporal stores: same bits, every entry."""
    kin = BRANCHY_KIN
    N = STREAM_BYTES // (kin.n_links * 16 * 8) + 3
    Q = np.random.default_rng(19).uniform(-3, 3, size=(N, kin.n_dof))
    h = N // 2  # each half is below STREAM_BYTES: ordinary stores
    ref = np.concatenate([kin.fk(Q[:h], parallel=parallel), kin.fk(Q[h:], parallel=parallel)])
    assert_close(kin.fk(Q, parallel=parallel), ref, 0)  # a new result past STREAM_BYTES: streamed too
    out = np.full((N, kin.n_links, 4, 4), np.nan)
    assert kin.fk(Q, parallel=parallel, out=out) is out
    assert_close(out, ref, 0)
    raw = np.full(out.size + 1, np.nan)  # rows 8 bytes off 16-byte alignment: ordinary stores
    out8 = raw[1:].reshape(out.shape)
    assert kin.fk(Q, parallel=parallel, out=out8) is out8
    assert_close(out8, ref, 0)


def test_fk_writes_into_out_buffer():
    kin = BRANCHY_KIN
    Q = np.random.default_rng(17).uniform(-1, 1, size=(2, 3, kin.n_dof))
    buf = np.full((2, 3, kin.n_links, 4, 4), np.nan)
    T = kin.fk(Q, out=buf)
    assert T is buf
    assert_close(buf, kin.fk(Q), 0)


@pytest.mark.parametrize(
    "make_out",
    [
        lambda L: np.empty((3, L, 4, 4)),
        lambda L: np.empty((2, L, 4, 4), dtype=np.float32),
        lambda L: np.empty((2, L, 4, 8))[..., :4],
        lambda L: [[0.0]],
    ],
)
def test_fk_raises_shape_error_on_bad_out(make_out):
    kin = BRANCHY_KIN
    with pytest.raises(ShapeError, match="out must be"):
        kin.fk(np.zeros((2, kin.n_dof)), out=make_out(kin.n_links))


def test_large_batch_single_call():
    kin = Kinematics(branchy_model())
    Q = np.random.default_rng(10).uniform(-1, 1, size=(100_000, kin.n_dof))
    T = kin.fk(Q)
    assert T.shape == (100_000, kin.n_links, 4, 4)
    assert_close(T[-1], kin.fk(Q[-1]), 0)


# --------------------------------------------------------------------------- errors


def test_fk_raises_configuration_error_on_wrong_length():
    kin = Kinematics(planar_arm())
    with pytest.raises(ConfigurationError, match=r"shape \(3,\).*\(\.\.\., 2\).*'j1', 'j2'"):
        kin.fk([0.0, 0.0, 0.0])
    with pytest.raises(ConfigurationError, match=r"shape \(4, 1\)"):
        kin.fk(np.zeros((4, 1)))
    with pytest.raises(ConfigurationError, match=r"shape \(\)"):
        kin.fk(0.5)


def test_fk_raises_configuration_error_on_nan():
    kin = Kinematics(planar_arm())
    with pytest.raises(ConfigurationError, match=r"q\[1\] = nan for joint 'j2'"):
        kin.fk([0.0, np.nan])
    Q = np.zeros((3, 2))
    Q[2, 0] = np.inf
    with pytest.raises(ConfigurationError, match=r"q\[2, 0\] = inf for joint 'j1'"):
        kin.fk(Q)


def test_fk_raises_configuration_error_on_unknown_joint_name():
    kin = Kinematics(planar_arm())
    with pytest.raises(ConfigurationError, match=r"unknown joint names \['j3'\].*'j1', 'j2'"):
        kin.fk({"j1": 0.0, "j2": 0.0, "j3": 1.0})
    # a mimic follower is not an input
    kin = Kinematics(branchy_model())
    with pytest.raises(ConfigurationError, match=r"unknown joint names \['m1'\]"):
        kin.fk({"j1": 0, "s1": 0, "c1": 0, "j2": 0, "m1": 0})


def test_fk_raises_configuration_error_on_missing_joint_names():
    kin = Kinematics(branchy_model())
    with pytest.raises(ConfigurationError, match=r"missing joints \['s1', 'j2'\]"):
        kin.fk({"j1": 0.0, "c1": 0.0})


def test_fk_raises_configuration_error_on_non_numeric():
    kin = Kinematics(planar_arm())
    with pytest.raises(ConfigurationError, match="not a numeric"):
        kin.fk(["a", "b"])
    with pytest.raises(ConfigurationError, match="not numeric"):
        kin.fk({"j1": "a", "j2": 0.0})


def test_fk_raises_configuration_error_on_unbroadcastable_dict():
    kin = Kinematics(planar_arm())
    with pytest.raises(ConfigurationError, match="do not broadcast"):
        kin.fk({"j1": np.zeros(2), "j2": np.zeros(3)})


def test_link_index_raises_unknown_link_error_naming_valid_links():
    kin = Kinematics(planar_arm())
    assert kin.link_index("link2") == 2
    assert kin.link_index(np.int64(3)) == 3
    with pytest.raises(UnknownLinkError, match=r"unknown link 'nope'.*'base', 'link1', 'link2', 'tip'"):
        kin.link_index("nope")
    with pytest.raises(KeyError):
        kin.link_index("nope")
    with pytest.raises(ConfigurationError, match="out of range"):
        kin.link_index(4)
    with pytest.raises(UnknownLinkError):
        kin.point_jacobian([0, 0], "nope")


def test_point_jacobian_raises_shape_error_on_bad_points():
    kin = Kinematics(planar_arm())
    with pytest.raises(ShapeError, match=r"shape \(2,\)"):
        kin.point_jacobian([0, 0], "tip", [0.0, 0.0])
    with pytest.raises(ShapeError, match=r"expected \(\.\.\., 2, 3\)"):
        kin.point_jacobians([0, 0], ["tip", "link1"], np.zeros((3, 3)))
    with pytest.raises(ShapeError, match="do not broadcast"):
        kin.point_jacobians(np.zeros((4, 2)), ["tip"], np.zeros((3, 1, 3)))


@pytest.mark.parametrize(
    "joints, match",
    [
        ([J("j", R, "base", "a", axis=(0, 0, 0))], "zero or non-finite axis"),
        ([J("j", R, "base", "ghost")], "unknown link 'ghost'"),
        ([J("j", R, "base", "a"), J("k", R, "base", "a")], "child of more than one joint"),
        ([J("j", R, "base", "a", mimic=Mimic("nobody"))], "mimics unknown joint 'nobody'"),
        ([J("f", F, "base", "a"), J("j", R, "a", "b", mimic=Mimic("f"))], "mimics fixed joint 'f'"),
        (
            [J("j", R, "base", "a", mimic=Mimic("k")), J("k", R, "a", "b", mimic=Mimic("j"))],
            "cycle",
        ),
    ],
)
def test_kinematics_raises_urdf_validation_error_on_bad_tree(joints, match):
    links = {"base", "a", "b"} & ({"base"} | {j.child for j in joints} | {j.parent for j in joints})
    model = RobotModel("bad", tuple(Link(n) for n in sorted(links)), tuple(joints), "base")
    with pytest.raises(URDFValidationError, match=match):
        Kinematics(model)


def test_kinematics_raises_urdf_validation_error_on_disconnected_link():
    model = RobotModel(
        "bad",
        (Link("base"), Link("a"), Link("island"), Link("island2")),
        (J("j", R, "base", "a"), J("k", R, "island", "island2")),
        "base",
    )
    with pytest.raises(URDFValidationError, match=r"not connected to root 'base': \['island', 'island2'\]"):
        Kinematics(model)


# --------------------------------------------------------------------------- jacobians


def test_planar_jacobian_matches_closed_form():
    l1, l2 = 0.7, 0.4
    kin = Kinematics(planar_arm(l1, l2))
    q1, q2 = 0.3, -1.1
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q1 + q2), np.cos(q1 + q2)
    expected = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12], [0, 0]])
    assert_close(kin.point_jacobian([q1, q2], "tip"), expected, 1e-14)


@pytest.mark.parametrize("link", ["a", "a_fixed2", "slider", "wheel", "b", "mim", "mim2", "mim3"])
def test_point_jacobian_matches_central_differences(link):
    kin = BRANCHY_KIN
    rng = np.random.default_rng(abs(hash(link)) % 2**32)
    for _ in range(10):
        q = rng.uniform(-2, 2, size=kin.n_dof)
        point = rng.normal(size=3) * 0.3
        assert_close(kin.point_jacobian(q, link, point), central_fd_point_jacobian(kin, q, link, point), 1e-6)


def test_point_jacobian_of_root_is_zero():
    kin = BRANCHY_KIN
    assert_close(kin.point_jacobian(np.ones(kin.n_dof), "base", [1, 2, 3]), np.zeros((3, kin.n_dof)), 0)


def test_point_jacobians_batched_over_points_and_configs():
    kin = BRANCHY_KIN
    rng = np.random.default_rng(11)
    links = ["wheel", "mim3", "a", "wheel"]
    pts = rng.normal(size=(4, 3))
    Q = rng.uniform(-2, 2, size=(3, 1, kin.n_dof))
    pos, jac = kin.points_and_jacobians(Q, links, pts)
    assert pos.shape == (3, 1, 4, 3) and jac.shape == (3, 1, 4, 3, kin.n_dof)
    for i in range(3):
        T = kin.fk(Q[i, 0])
        for k, (link, p) in enumerate(zip(links, pts)):
            li = kin.link_index(link)
            assert_close(pos[i, 0, k], T[li, :3, :3] @ p + T[li, :3, 3], 1e-14)
            assert_close(jac[i, 0, k], kin.point_jacobian(Q[i, 0], link, p), 0)
    # per-configuration points broadcast against q
    P2 = rng.normal(size=(2, 4, 3))
    jac2 = kin.point_jacobians(Q, links, P2)
    assert jac2.shape == (3, 2, 4, 3, kin.n_dof)
    assert_close(jac2[2, 1, 3], kin.point_jacobian(Q[2, 0], links[3], P2[1, 3]), 0)


def test_point_jacobian_batch_shapes():
    kin = BRANCHY_KIN
    rng = np.random.default_rng(12)
    assert kin.point_jacobian(np.zeros(kin.n_dof), "wheel").shape == (3, kin.n_dof)
    Q = rng.uniform(-1, 1, size=(3, 1, 2, kin.n_dof))
    assert kin.point_jacobian(Q, "wheel", [0.1, 0, 0]).shape == (3, 1, 2, 3, kin.n_dof)
    pts = rng.normal(size=(5, 3))
    J1 = kin.point_jacobian(Q[0, 0, 0], "mim3", pts)
    assert J1.shape == (5, 3, kin.n_dof)
    assert_close(J1[4], kin.point_jacobian(Q[0, 0, 0], "mim3", pts[4]), 0)


def test_mimic_jacobian_sums_into_leader_column():
    # both joints rotate about z at the same point: d/dq of a point = (1 + mult) * single column
    model = make_model(
        [
            J("lead", R, "base", "a", axis=(0, 0, 1)),
            J("follow", R, "a", "b", axis=(0, 0, 1), mimic=Mimic("lead", 2.0, 0.0)),
        ]
    )
    kin = Kinematics(model)
    q = np.array([0.3])
    p = np.array([1.0, 0.0, 0.0])
    th = 3 * q[0]
    assert_close(kin.point_jacobian(q, "b", p), np.array([[-3 * np.sin(th)], [3 * np.cos(th)], [0.0]]), 1e-14)
    assert_close(kin.point_jacobian(q, "b", p), central_fd_point_jacobian(kin, q, "b", p), 1e-6)


# --------------------------------------------------------------------------- pinocchio oracle

ERD_ROBOTS = [
    "panda_description/urdf/panda.urdf",
    "ur_description/urdf/ur5_robot.urdf",
    "ur_description/urdf/ur10_robot.urdf",
    "kinova_description/robots/kinova.urdf",
    "so_arm_description/urdf/so100.urdf",
    "xarm_description/urdf/xarm7.urdf",
]


def _load(path: Path) -> RobotModel:
    from fieldplan.robot.urdf import load_robot

    return load_robot(path, resolve_meshes=False)


def _random_configurations(model: RobotModel, n: int, seed: int) -> np.ndarray:
    lo = np.where(np.isfinite(model.lower_limits), model.lower_limits, -np.pi)
    hi = np.where(np.isfinite(model.upper_limits), model.upper_limits, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, model.n_dof))


class PinocchioOracle:
    """pinocchio model of the same URDF, with our q -> pinocchio q (by joint name)."""

    def __init__(self, path: Path, kin: Kinematics):
        import pinocchio as pin

        self.pin = pin
        self.kin = kin
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        child = {j.name: kin.link_index(j.child) for j in kin.model.joints}
        # each pinocchio joint: (idx_q, nq, idx_v, link index of its child in our model)
        self.joints = []
        for i in range(1, self.model.njoints):
            jm = self.model.joints[i]
            name = self.model.names[i]
            if name not in child:
                raise AssertionError(f"pinocchio joint {name!r} unknown to fieldplan")
            self.joints.append((jm.idx_q, jm.nq, jm.idx_v, child[name]))
        self.frame_ids = []
        for link in kin.link_names:
            if not self.model.existFrame(link, pin.BODY):
                raise AssertionError(f"link {link!r} has no pinocchio BODY frame")
            self.frame_ids.append(self.model.getFrameId(link, pin.BODY))

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nq)
        k = self.kin
        for idx_q, nq, _, c in self.joints:
            v = k.mult[c] * q[k.qidx[c]] + k.offset[c]
            if nq == 2:  # continuous joint: (cos, sin)
                out[idx_q : idx_q + 2] = (np.cos(v), np.sin(v))
            elif nq == 1:
                out[idx_q] = v
            else:
                raise AssertionError(f"unexpected pinocchio joint with nq={nq}")
        return out

    def fk(self, q: np.ndarray) -> np.ndarray:
        pin = self.pin
        pin.forwardKinematics(self.model, self.data, self.q_pin(q))
        pin.updateFramePlacements(self.model, self.data)
        return np.stack([self.data.oMf[f].homogeneous for f in self.frame_ids])

    def origin_jacobian(self, q: np.ndarray, link: int) -> np.ndarray:
        """(3, n_dof) world-frame Jacobian of the link frame origin, mapped to our q."""
        pin = self.pin
        pin.computeJointJacobians(self.model, self.data, self.q_pin(q))
        pin.updateFramePlacements(self.model, self.data)
        Jp = pin.getFrameJacobian(self.model, self.data, self.frame_ids[link], pin.LOCAL_WORLD_ALIGNED)[:3]
        out = np.zeros((3, self.kin.n_dof))
        for _, _, idx_v, c in self.joints:
            out[:, self.kin.qidx[c]] += self.kin.mult[c] * Jp[:, idx_v]
        return out


@pytest.mark.slow
@pytest.mark.parametrize("rel", ERD_ROBOTS)
def test_fk_matches_pinocchio_on_example_robots(rel, erd_path):
    need("pinocchio")
    path = erd_path(rel)
    model = _load(path)
    kin = model.kinematics
    oracle = PinocchioOracle(path, kin)
    Q = _random_configurations(model, 1000, seed=len(rel))
    T = kin.fk(Q)
    assert T.shape == (1000, kin.n_links, 4, 4)
    worst = 0.0
    for n in range(len(Q)):
        worst = max(worst, float(np.abs(T[n] - oracle.fk(Q[n])).max()))
    assert worst <= 1e-9, f"{rel}: max |T - T_pinocchio| = {worst:.3e}"


@pytest.mark.slow
@pytest.mark.parametrize("rel", ERD_ROBOTS)
def test_point_jacobian_matches_pinocchio_on_example_robots(rel, erd_path):
    need("pinocchio")
    path = erd_path(rel)
    model = _load(path)
    kin = model.kinematics
    oracle = PinocchioOracle(path, kin)
    Q = _random_configurations(model, 50, seed=1 + len(rel))
    links = np.arange(kin.n_links)
    jac = kin.point_jacobians(Q, links, np.zeros((kin.n_links, 3)))
    for n in range(len(Q)):
        for li in links:
            assert_close(jac[n, li], oracle.origin_jacobian(Q[n], li), 1e-9)


@pytest.mark.parametrize("rel", ["panda_description/urdf/panda.urdf", "kinova_description/robots/kinova.urdf"])
def test_point_jacobian_matches_central_differences_on_real_robot(rel, erd_path):
    model = _load(erd_path(rel))
    kin = model.kinematics
    rng = np.random.default_rng(13)
    for q in _random_configurations(model, 5, seed=14):
        for link in kin.link_names[1:]:
            p = rng.normal(size=3) * 0.1
            assert_close(kin.point_jacobian(q, link, p), central_fd_point_jacobian(kin, q, link, p), 1e-6)
