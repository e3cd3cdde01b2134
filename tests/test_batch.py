"""Fused FK + collision drivers (fieldplan.collision.batch) against FK followed by the kernels' all-pairs distances."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cloud_scene, erd_path

from fieldplan.collision import batch, kernels
from fieldplan.collision import CollisionChecker
from fieldplan.robot.kinematics import trig_chunk
from fieldplan.geometry.scene import Box, Cylinder, Scene


def q(rng):
    v = rng.normal(size=4)
    return v / np.linalg.norm(v)


@pytest.fixture(scope="module")
def panda_world():
    ch = CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"),
        srdf=erd_path("panda_description/srdf/panda.srdf"),
    )
    rng = np.random.default_rng(3)
    scene = Scene()
    # boxes and cylinders around the robot plus far-away ones (never near)
    for i in range(12):
        p = rng.uniform(-0.7, 0.7, 3) + np.array([0.0, 0.0, 0.4])
        scene.add(f"box{i}", Box(tuple(rng.uniform(0.05, 0.3, 3))), position=p, quaternion=q(rng))
    for i in range(4):
        p = rng.uniform(-0.6, 0.6, 3) + np.array([0.0, 0.0, 0.4])
        scene.add(f"cyl{i}", Cylinder(rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.5)), position=p, quaternion=q(rng))
    for i in range(30):
        p = rng.uniform(-1, 1, 3) * 5.0 + np.array([8.0, 0.0, 0.0])
        scene.add(f"far{i}", Box((0.2, 0.2, 0.2)), position=p)
    ch.set_scene(scene)
    return ch


def _reference(ch, Q, key):
    """(N, B, 4, 4) poses of every body (links by FK, then the static obstacles) and the pairs of ``key``."""
    T_links = ch.kinematics.fk(Q)[:, ch._body_link_index]
    T_obs = np.broadcast_to(ch._obstacle_T, (len(Q),) + ch._obstacle_T.shape)
    return np.ascontiguousarray(np.concatenate([T_links, T_obs], axis=1)), ch._pair_idx[key]


@pytest.mark.parametrize("key", ["self", "world", "all"])
def test_fused_drivers_match_kernel_drivers(panda_world, key):
    ch = panda_world
    rng = np.random.default_rng(11)
    lo, hi = ch.robot.lower_limits, ch.robot.upper_limits
    Q = np.ascontiguousarray(rng.uniform(lo, hi, (400, ch.robot.n_dof)))
    T, pairs = _reference(ch, Q, key)
    pk, kin, plan = ch._packed.arrays, ch.kinematics.arrays, ch._plans[key]
    D0, A0, B0 = kernels.all_distances_batch(ch._packed, T, pairs)
    for margin in (0.0, 0.02):
        ref = D0 <= margin + kernels.CONTACT_TOL
        clear = np.abs(D0 - margin) > 1e-7  # boolean GJK and distances may differ only at contact
        got = batch.pair_collisions(Q, kin, pk, plan, margin)
        assert np.array_equal(got[clear], ref[clear])
        for par in (False, True):
            anyc = batch.any_collision(Q, kin, pk, plan, margin, parallel=par)
            assert np.array_equal(anyc, got.any(axis=1))
        assert got.any() and not got.all()  # both verdicts exercised
    d0 = D0.min(axis=1) if D0.shape[1] else np.full(len(Q), np.inf)
    for par in (False, True):
        d, i, a, b = batch.min_distance(Q, kin, pk, plan, parallel=par)
        np.testing.assert_allclose(d, d0, atol=1e-9)
        np.testing.assert_allclose(D0[np.arange(len(Q)), i], d, atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(a - b, axis=1), np.abs(d), atol=1e-7)
    for par in (False, True):
        D, A, B = batch.all_distances(Q, kin, pk, plan, parallel=par)
        # poses agree to rounding (FMA contraction differs between the FK loops);
        # distances are stable, witnesses of face contacts need not be
        np.testing.assert_allclose(D, D0, atol=1e-9)
        gap_ref = np.abs(np.linalg.norm(A0 - B0, axis=-1) - np.abs(D0)).max()
        gap = np.abs(np.linalg.norm(A - B, axis=-1) - np.abs(D)).max()
        assert gap <= max(1e-9, 2 * gap_ref), (gap, gap_ref)
        np.testing.assert_allclose(A, A0, atol=1e-4)
        np.testing.assert_allclose(B, B0, atol=1e-4)


def test_obb_bound_is_a_lower_bound(panda_world):
    ch = panda_world
    rng = np.random.default_rng(5)
    lo, hi = ch.robot.lower_limits, ch.robot.upper_limits
    Q = np.ascontiguousarray(rng.uniform(lo, hi, (200, ch.robot.n_dof)))
    T, pairs = _reference(ch, Q, "all")
    plan = ch._plans["all"]
    D, _, _ = kernels.all_distances_batch(ch._packed, T, pairs)
    B = T.shape[1]
    sc = np.zeros(32)
    Bm = plan.body_link.shape[0]
    for n in range(len(Q)):
        ow = np.zeros((B, 16))
        ow[Bm:, :15] = plan.obb[Bm:]
        ow[:Bm, 15] = -1.0
        Tw = np.ascontiguousarray(T[n])
        for p, (a, b) in enumerate(pairs):
            g = batch._obb_pair_gap(ow, Tw, plan.obb, a, b, np.inf, sc)
            assert g <= D[n, p] + 1e-9


def test_fused_fk_matches_kinematics(panda_world):
    ch = panda_world
    rng = np.random.default_rng(2)
    lo, hi = ch.robot.lower_limits, ch.robot.upper_limits
    Q = np.ascontiguousarray(rng.uniform(lo, hi, (100, ch.robot.n_dof)))
    pk, kin, plan = ch._packed.arrays, ch.kinematics.arrays, ch._plans["self"]
    C, S, L, _Tw, _cw, _ow, _ws = batch._slot(batch.buffers(kin, pk, plan), 0)
    n = min(len(Q), batch.TRIG_CHUNK)
    trig_chunk(np.ascontiguousarray(Q.T), 0, n, kin.jtype, kin.qidx, kin.mult, kin.offset, C, S)
    batch._fk_soa(kin, C, S, n, L[1], L[0])
    ref = ch.kinematics.fk(Q[:n])
    got = np.transpose(L[0][:, :, :n].reshape(-1, 3, 4, n), (3, 0, 1, 2))
    np.testing.assert_allclose(got, ref[:, :, :3, :], atol=1e-14)


@pytest.fixture(scope="module")
def panda_cloud():
    ch = CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"),
        srdf=erd_path("panda_description/srdf/panda.srdf"),
    )
    ch.set_scene(cloud_scene(300))
    return ch


def test_point_cloud_drivers_match_all_pairs(panda_cloud):
    ch = panda_cloud
    assert len(ch.pairs("world")) == (150 + 1 + 150 + 50) * len(ch.body_links)
    rng = np.random.default_rng(12)
    lo, hi = ch.robot.lower_limits, ch.robot.upper_limits
    Q = np.ascontiguousarray(rng.uniform(lo, hi, (300, ch.robot.n_dof)))
    for key in ("world", "all"):
        T, pairs = _reference(ch, Q, key)
        pk, kin, plan = ch._packed.arrays, ch.kinematics.arrays, ch._plans[key]
        D0, _, _ = kernels.all_distances_batch(ch._packed, T, pairs)
        for margin in (0.0, 0.03):
            ref = D0 <= margin + kernels.CONTACT_TOL
            clear = (np.abs(D0 - margin) > 1e-7).all(axis=1)
            for par in (False, True):
                got = batch.any_collision(Q, kin, pk, plan, margin, parallel=par)
                assert np.array_equal(got[clear], ref.any(axis=1)[clear]), key
            assert ref.any(axis=1).mean() > 0.05 and not ref.any(axis=1).all()
        for par in (False, True):
            d, i, a, b = batch.min_distance(Q, kin, pk, plan, parallel=par)
            np.testing.assert_allclose(d, D0.min(axis=1), atol=1e-9)
            np.testing.assert_allclose(D0[np.arange(len(Q)), i], d, atol=1e-9)
            np.testing.assert_allclose(np.linalg.norm(a - b, axis=1), np.abs(d), atol=1e-7)


def test_point_cloud_pairs_name_their_points(panda_cloud):
    ch = panda_cloud
    q = np.array([0, 1.6, 0, -0.3, 0, 1.6, 0.785, 0.02])  # reaching down onto the table points
    hits = ch.colliding_pairs(q, scope="world")
    assert any(b.startswith("table_pts[") for _, b in hits)
    assert {b.split("[")[0] for _, b in hits} <= set(ch.scene.names)
    r = ch.distance(q, scope="world")
    assert r.in_collision and r.pair in hits
    scene = ch.scene.copy()
    for link in ch.body_links:
        scene.allow(link, "table_pts")
    ch2 = CollisionChecker(ch.robot, srdf=erd_path("panda_description/srdf/panda.srdf"), scene=scene)
    hits2 = ch2.colliding_pairs(q, scope="world")
    assert hits2 == [h for h in hits if not h[1].startswith("table_pts[")]
    assert not ch2.distance(q, scope="world").pair[1].startswith("table_pts[")


@pytest.mark.parametrize("scope", ["all", "world"])
def test_clearance_radius_is_the_weighted_minimum_with_obstacles(panda_cloud, scope):
    ch = panda_cloud  # a box and point clouds: the tree path of the fused driver
    rng = np.random.default_rng(13)
    Q = rng.uniform(ch.robot.lower_limits, ch.robot.upper_limits, (150, ch.robot.n_dof))
    d = ch.pair_distances(Q, scope=scope).distances
    for pad in (0.0, 0.02):
        ch.padding = pad
        try:
            rates = rng.uniform(0.05, 3.0, d.shape[1])
            radius, dmin = ch.clearance_radius(Q, rates, scope=scope)
        finally:
            ch.padding = 0.0
        expected = ((d - pad - kernels.CONTACT_TOL) / rates).min(axis=1)
        free = expected > 0
        assert free.any() and not free.all()
        np.testing.assert_allclose(radius[free], expected[free], atol=1e-9)
        assert np.all(radius[~free] <= 0)
        assert np.all(dmin >= d.min(axis=1) - 1e-9)


def test_reused_buffers_give_the_same_answers_as_fresh_ones(panda_cloud):
    """The checker keeps one set of serial-driver buffers per scope; nothing of a query may leak into the next."""
    ch = panda_cloud
    rng = np.random.default_rng(21)
    pk, kin = ch._packed.arrays, ch.kinematics.arrays
    for _ in range(3):
        Q = np.ascontiguousarray(rng.uniform(ch.robot.lower_limits, ch.robot.upper_limits, (40, ch.robot.n_dof)))
        plan = ch._plans["all"]
        d = ch.distance_batch(Q)
        d0, i0, _, _ = batch.min_distance(Q, kin, pk, plan)  # fresh buffers
        np.testing.assert_array_equal(d.distances, d0)
        np.testing.assert_array_equal(d.pair_index, i0)
        np.testing.assert_array_equal(ch.check_batch(Q), batch.any_collision(Q, kin, pk, plan, 0.0))
        np.testing.assert_array_equal(ch.pair_distances(Q, cutoff=0.05).distances,
                                      batch.all_distances(Q, kin, pk, plan, cutoff=np.full(len(plan.pairs), 0.05))[0])


def test_scene_change_repacks_obstacles_only():
    """The links' hulls and support tables are packed once; a new scene packs its obstacles and
    gives the same self distances, and the same world distances as a checker built with it."""
    urdf, srdf = erd_path("panda_description/urdf/panda.urdf"), erd_path("panda_description/srdf/panda.srdf")
    ch = CollisionChecker(urdf, srdf=srdf)
    rng = np.random.default_rng(5)
    Q = np.ascontiguousarray(rng.uniform(ch.robot.lower_limits, ch.robot.upper_limits, (30, ch.robot.n_dof)))
    self_d = ch.pair_distances(Q, scope="self").distances
    robot = ch._robot_packed
    ch.set_scene(cloud_scene(50))
    world_d = ch.pair_distances(Q).distances
    assert ch._robot_packed is robot
    np.testing.assert_array_equal(ch.pair_distances(Q, scope="self").distances, self_d)
    fresh = CollisionChecker(urdf, srdf=srdf, scene=cloud_scene(50))
    np.testing.assert_array_equal(fresh.pair_distances(Q).distances, world_d)
