"""CollisionChecker: seed API behaviour, allowed-collision rules, queries, errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import erd_path
from scipy.spatial import ConvexHull

from fieldplan.collision import CONTACT_TOL, CollisionChecker
from fieldplan.collision.checker import DistanceResult
from fieldplan.errors import (
    ConfigurationError,
    FieldplanError,
    FieldplanWarning,
    JointLimitError,
    MissingFileError,
    ParameterError,
    URDFValidationError,
)
from fieldplan.geometry.acm import SkipReason
from fieldplan.robot.urdf import load_robot

# Two boxes on a slider: link "b" slides along x towards the fixed link "a".
SLIDER = """<robot name="slider">
  <link name="base"/>
  <link name="a"><collision><origin xyz="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
  <link name="carriage"/>
  <link name="b"><collision><geometry><sphere radius="0.1"/></geometry></collision></link>
  <joint name="fix_a" type="fixed"><parent link="base"/><child link="a"/></joint>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="2" effort="1" velocity="1"/></joint>
  <joint name="mount" type="revolute"><parent link="carriage"/><child link="b"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"""


@pytest.fixture
def slider():
    return CollisionChecker(load_robot(SLIDER))


def panda_checker(**kw):
    return CollisionChecker(
        erd_path("panda_description/urdf/panda.urdf"),
        srdf=erd_path("panda_description/srdf/panda.srdf"),
        **kw,
    )


# ---------------------------------------------------------------- seed API


def test_slider_distance_is_exact(slider):
    # box half-width 0.1 + sphere radius 0.1: contact at x = 0.2
    for x in (0.25, 0.5, 1.7):
        r = slider.distance([x, 0.3])
        assert r.distance == pytest.approx(x - 0.2, abs=1e-9)
        assert r.pair == ("a", "b")
        assert np.allclose(r.point_a, [0.1, 0, 0], atol=1e-6)
        assert np.allclose(r.point_b, [x - 0.1, 0, 0], atol=1e-6)
    assert not slider.check_collision([0.25, 0.0])
    assert slider.check_collision([0.15, 0.0])
    assert slider.distance([0.15, 0.0]).distance == pytest.approx(-0.05, abs=1e-7)


def test_distance_result_is_a_frozen_dataclass_like_one_built_field_by_field(slider):
    r = slider.distance([0.5, 0.3])
    fields = {f.name: getattr(r, f.name) for f in dataclasses.fields(r)}
    assert set(fields) == {"distance", "pair", "point_a", "point_b", "in_collision"}
    twin = DistanceResult(**fields)
    assert repr(r) == repr(twin) and r.pair == twin.pair and r.distance == twin.distance
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.distance = 1.0


def test_touching_counts_as_collision(slider):
    assert slider.check_collision([0.2, 0.0])
    assert not slider.check_collision([0.2 + 10 * CONTACT_TOL, 0.0])


def test_padding_rule_agrees_between_bool_and_distance():
    c = CollisionChecker(load_robot(SLIDER), padding=0.05)
    xs = np.linspace(0.21, 0.3, 37)
    Q = np.stack([xs, np.zeros_like(xs)], axis=1)
    hit = c.check_batch(Q)
    d = c.distance_batch(Q)
    assert np.array_equal(hit, d.in_collision)
    assert np.array_equal(hit, xs - 0.2 <= 0.05 + CONTACT_TOL)


def test_dict_and_array_thetalists_agree(slider):
    assert slider.check_collision({"slide": 0.1, "mount": 0.0})
    assert not slider.check_collision({"slide": 1.0, "mount": 0.0})


def test_convex_hulls_are_in_link_frame(slider):
    hulls = slider.convex_hulls
    assert set(hulls) == {"a", "b"}
    assert isinstance(hulls["a"], ConvexHull)
    assert np.allclose(hulls["a"].min_bound, -0.1) and np.allclose(hulls["a"].max_bound, 0.1)
    assert slider._create_convex_hulls().keys() == hulls.keys()


def test_transform_convex_hull_round_trip(slider):
    hull = slider.convex_hulls["a"]
    T = np.eye(4)
    c, s = np.cos(0.7), np.sin(0.7)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [0.3, -0.2, 1.0]
    moved = slider._transform_convex_hull(hull, T)
    assert moved.volume == pytest.approx(hull.volume)
    back = slider._transform_convex_hull(moved, np.linalg.inv(T))
    assert np.allclose(back.points, hull.points)


def test_transform_convex_hull_raises_configuration_error_on_bad_matrix(slider):
    with pytest.raises(ConfigurationError):
        slider._transform_convex_hull(slider.convex_hulls["a"], np.eye(3))


def test_robot_without_geometry_has_no_hulls_and_never_collides():
    urdf = """<robot name="bare"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    c = CollisionChecker(load_robot(urdf))
    assert c.convex_hulls == {}
    assert not c.check_collision([0.0])
    assert c.distance([0.0]).distance == np.inf
    assert c.report().without_geometry == ("a", "b")


def test_missing_urdf_raises_a_fieldplan_file_not_found_error():
    with pytest.raises(MissingFileError, match="/nonexistent/robot.urdf") as info:
        CollisionChecker("/nonexistent/robot.urdf")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, FieldplanError)


def test_visual_geometry_is_a_warned_fallback():
    urdf = SLIDER.replace(
        '<link name="b"><collision><geometry><sphere radius="0.1"/></geometry></collision></link>',
        '<link name="b"><visual><geometry><sphere radius="0.1"/></geometry></visual></link>',
    )
    robot = load_robot(urdf)
    with pytest.warns(FieldplanWarning, match="link 'b' has no collision geometry; its visual"):
        c = CollisionChecker(robot)
    assert {g.link: g.source for g in c.report().links}["b"] == "visual"


def test_flat_and_tiny_meshes_are_protected(tmp_path):
    import trimesh

    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]], faces=[[0, 1, 2], [1, 3, 2]])
    flat.export(tmp_path / "flat.stl")
    urdf = SLIDER.replace('<sphere radius="0.1"/>', '<mesh filename="flat.stl"/>')
    (tmp_path / "r.urdf").write_text(urdf)
    c = CollisionChecker(tmp_path / "r.urdf")
    assert "b" in c.convex_hulls
    assert c.report().without_geometry == ("base", "carriage")
    geo = {g.link: g for g in c.report().links}
    assert geo["b"].degenerate is not None
    # the flat square (x in [0, 0.1] from the carriage) touches box a (x <= 0.1) at slide = 0.1
    assert c.check_collision([0.05, 0.0])
    assert c.distance([0.5, 0.0]).distance == pytest.approx(0.4, abs=1e-9)


# ---------------------------------------------------------------- ACM


def test_panda_link8_is_transparent_so_hand_is_adjacent_to_link7():
    c = panda_checker()
    s = c.pair_selection.reason("panda_link7", "panda_hand")
    assert s is not None and s.reason is SkipReason.ADJACENT


def test_acm_reasons_and_grandparent_only_when_asked():
    urdf = SLIDER
    c = CollisionChecker(load_robot(urdf))
    assert c.pairs("self") == (("a", "b"),)
    c2 = CollisionChecker(load_robot(urdf), exclude_grandparent=True)
    # a and b are not grandparent-related (base has no geometry): still active
    assert c2.pairs("self") == (("a", "b"),)
    c3 = CollisionChecker(load_robot(urdf), ignore_pairs=[("b", "a")])
    assert c3.pairs("self") == ()
    assert c3.pair_selection.reason("a", "b").reason is SkipReason.USER


def test_panda_srdf_pairs_are_skipped_with_reason():
    c = panda_checker()
    s = c.pair_selection.reason("panda_hand", "panda_link3")
    assert s.reason is SkipReason.SRDF and s.detail == "Never"
    n_geo = len(c.body_links)
    assert len(c.pairs("self")) + len(c.pair_selection.skipped) == n_geo * (n_geo - 1) // 2


def test_ignore_pairs_raises_on_unknown_link(slider):
    with pytest.raises(URDFValidationError, match="nope"):
        CollisionChecker(slider.robot, ignore_pairs=[("a", "nope")])


def test_srdf_entry_naming_an_unknown_link_is_skipped_or_raises_when_strict(slider):
    srdf = (
        '<robot name="slider"><disable_collisions link1="a" link2="ghost" reason="Never"/>'
        '<disable_collisions link1="a" link2="b" reason="Never"/></robot>'
    )
    with pytest.warns(FieldplanWarning, match="'ghost'.*entry skipped"):
        c = CollisionChecker(slider.robot, srdf=srdf)
    assert c.pairs("self") == () and c.pair_selection.reason("a", "b").reason is SkipReason.SRDF
    with pytest.raises(URDFValidationError, match="strict.*ghost"):
        CollisionChecker(slider.robot, srdf=srdf, strict=True)


def test_strict_checker_refuses_unknown_urdf_markup(tmp_path):
    urdf = tmp_path / "slider.urdf"
    urdf.write_text(SLIDER.replace('<limit lower="-1"', '<limit lowr="-1"'))
    with pytest.warns(FieldplanWarning, match="line 8: unknown attribute 'lowr' in <limit> of <joint name='slide'>"):
        CollisionChecker(urdf)
    with pytest.raises(URDFValidationError, match="'lowr'.*strict"):
        CollisionChecker(urdf, strict=True)


# ---------------------------------------------------------------- queries and errors


def test_colliding_pairs_and_pair_distances(slider):
    assert slider.colliding_pairs([0.1, 0.0]) == [("a", "b")]
    assert slider.colliding_pairs([1.0, 0.0]) == []
    pd = slider.pair_distances(np.array([[1.0, 0.0], [0.3, 0.0]]))
    assert pd.distances.shape == (2, 1)
    assert np.allclose(pd.distances[:, 0], [0.8, 0.1], atol=1e-9)


def test_batch_equals_looped_on_panda():
    c = panda_checker()
    rng = np.random.default_rng(3)
    Q = rng.uniform(c.robot.lower_limits, c.robot.upper_limits, (200, c.robot.n_dof))
    hit = c.check_batch(Q)
    d = c.distance_batch(Q)
    assert np.array_equal(hit, [c.check_collision(q) for q in Q])
    assert np.array_equal(hit, d.in_collision)
    assert np.allclose(d.distances, [c.distance(q).distance for q in Q])
    assert np.array_equal(hit, c.check_batch(Q, parallel=True))
    assert np.array_equal(d.distances, c.distance_batch(Q, parallel=True).distances)
    for i in np.flatnonzero(hit)[:10]:
        assert c.colliding_pairs(Q[i])
    pd = c.pair_distances(Q[:20])
    assert np.allclose(pd.distances.min(axis=1), d.distances[:20], atol=1e-9)


def test_check_raises_configuration_error_on_wrong_length(slider):
    with pytest.raises(ConfigurationError, match=r"\(3,\)"):
        slider.check_collision([0.1, 0.2, 0.3])


def test_check_raises_configuration_error_on_nan(slider):
    with pytest.raises(ConfigurationError, match="slide"):
        slider.check_batch([[np.nan, 0.0]])


def test_check_raises_configuration_error_on_unknown_joint(slider):
    with pytest.raises(ConfigurationError, match="elbow"):
        slider.check_collision({"slide": 0.0, "mount": 0.0, "elbow": 1.0})


def test_check_raises_joint_limit_error_outside_limits(slider):
    with pytest.raises(JointLimitError, match="slide"):
        slider.check_collision([2.5, 0.0])
    relaxed = CollisionChecker(slider.robot, joint_limits="ignore")
    assert not relaxed.check_collision([2.5, 0.0])


def _every_batch_query(checker):
    """Each batch query of ``checker`` as a function of Q (N, n_dof), serial and on all threads."""
    P = len(checker.pairs("all"))
    return {
        "check_batch": checker.check_batch,
        "check_batch, threads": lambda Q: checker.check_batch(Q, parallel=True),
        "distance_batch": checker.distance_batch,
        "distance_batch, threads": lambda Q: checker.distance_batch(Q, parallel=True),
        "pair_distances": checker.pair_distances,
        "clearance_radius": lambda Q: checker.clearance_radius(Q, np.ones(P)),
    }


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, "above", "below"])
def test_every_batch_query_names_a_bad_value_in_any_block(slider, bad):
    """The drivers check values block by block as they copy them in; values within LIMIT_TOL pass."""
    from fieldplan._core import BLOCK
    from fieldplan.collision import LIMIT_TOL

    lo, hi = slider.robot.lower_limits, slider.robot.upper_limits
    Q = np.tile((lo + hi) / 2, (3 * BLOCK + 7, 1))
    Q[BLOCK + 3, 1] = hi[1] + 0.5 * LIMIT_TOL
    Q[2 * BLOCK + 1, 0] = lo[0] - 0.5 * LIMIT_TOL
    n = 2 * BLOCK + 5
    Q[n, 0] = {"above": hi[0] + 1e-6, "below": lo[0] - 1e-6}.get(bad, bad)
    limit = isinstance(bad, str)
    relaxed = CollisionChecker(slider.robot, joint_limits="ignore")
    for query in _every_batch_query(slider).values():
        good = Q.copy()
        good[n, 0] = lo[0]
        query(good)  # no error
        with pytest.raises(JointLimitError if limit else ConfigurationError, match=rf"q\[{n}, 0\].*'slide'"):
            query(Q)
    for query in _every_batch_query(relaxed).values():
        if limit:
            query(Q)  # evaluated as given
        else:
            with pytest.raises(ConfigurationError, match=rf"q\[{n}, 0\].*not finite"):
                query(Q)


def test_queries_without_pairs_still_check_their_configurations(tmp_path):
    """No pair means no driver runs: the values are checked all the same."""
    (tmp_path / "one.urdf").write_text(
        '<robot name="one"><link name="base"/><link name="arm"/>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="arm"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    c = CollisionChecker(tmp_path / "one.urdf")
    assert c.pairs("all") == ()
    for query in _every_batch_query(c).values():
        query(np.zeros((2, 1)))  # no error
        with pytest.raises(ConfigurationError, match="not finite"):
            query(np.array([[0.0], [np.nan]]))
        with pytest.raises(JointLimitError, match="'j'"):
            query(np.array([[0.0], [1.5]]))
    with pytest.raises(JointLimitError, match="'j'"):
        c.colliding_pairs([1.5])


def test_robot_without_joints_answers_every_query(tmp_path):
    """n_dof = 0: configurations are empty rows (the limit check and the row reshape once failed)."""
    (tmp_path / "z.urdf").write_text(
        '<robot name="z"><link name="base"><collision><geometry><box size="0.1 0.1 0.1"/>'
        "</geometry></collision></link></robot>"
    )
    c = CollisionChecker(tmp_path / "z.urdf")
    assert c.robot.n_dof == 0
    assert c.check_collision([]) is False
    assert c.check_batch(np.zeros((3, 0))).tolist() == [False] * 3
    assert c.distance_batch(np.zeros((2, 0))).distances.shape == (2,)
    assert c.pair_distances(np.zeros((2, 0))).distances.shape == (2, 0)


def test_checker_raises_parameter_error_on_bad_options(slider):
    with pytest.raises(ParameterError):
        CollisionChecker(slider.robot, padding=-0.1)
    with pytest.raises(ParameterError):
        CollisionChecker(slider.robot, joint_limits="clip")
    with pytest.raises(ParameterError):
        slider.check_batch([[0.0, 0.0]], scope="elsewhere")


def test_load_meshes_false_reports_mesh_links():
    c = panda_checker(load_meshes=False)
    report = c.report()
    assert "panda_link0" in report.without_geometry
    assert set(c.body_links) == {"panda_leftfinger", "panda_rightfinger"}


def test_pair_distances_cutoff_skips_only_far_pairs():
    c = panda_checker()
    rng = np.random.default_rng(8)
    Q = rng.uniform(c.robot.lower_limits, c.robot.upper_limits, (30, c.robot.n_dof))
    full = c.pair_distances(Q)
    cut = c.pair_distances(Q, cutoff=0.05)
    evaluated = np.isfinite(cut.distances)
    assert evaluated.any() and not evaluated.all()
    assert np.allclose(cut.distances[evaluated], full.distances[evaluated])
    assert np.all(full.distances[~evaluated] > 0.05)
    assert np.all(np.isnan(cut.points_a[~evaluated]))


def test_clearance_radius_is_the_weighted_minimum():
    c = panda_checker(padding=0.01)
    rng = np.random.default_rng(9)
    Q = rng.uniform(c.robot.lower_limits, c.robot.upper_limits, (25, c.robot.n_dof))
    rates = rng.uniform(0.1, 2.0, len(c.pairs()))
    radius, dmin = c.clearance_radius(Q, rates)
    d = c.pair_distances(Q).distances
    expected = ((d - 0.01 - CONTACT_TOL) / rates).min(axis=1)
    free = expected > 0
    assert np.allclose(radius[free], expected[free], atol=1e-9)
    assert np.all(radius[~free] <= 0)
    assert np.all(dmin >= d.min(axis=1) - 1e-12)


def test_clearance_radius_raises_shape_error_on_bad_rates():
    from fieldplan.errors import ShapeError

    c = panda_checker()
    q = (0.5 * (c.robot.lower_limits + c.robot.upper_limits))[None]
    with pytest.raises(ShapeError):
        c.clearance_radius(q, np.ones(3))
    with pytest.raises(ShapeError):
        c.clearance_radius(q, -np.ones(len(c.pairs())))
    with pytest.raises(ShapeError, match="finite"):
        c.clearance_radius(q, np.full(len(c.pairs()), np.inf))


def test_pair_distances_rejects_a_nan_cutoff():
    from fieldplan.errors import ParameterError

    c = panda_checker()
    q = 0.5 * (c.robot.lower_limits + c.robot.upper_limits)
    with pytest.raises(ParameterError, match="cutoff"):
        c.pair_distances(q, cutoff=np.nan)


def test_body_spheres_enclose_hulls():
    c = panda_checker()
    for name, (centre, radius) in c.body_spheres().items():
        pts = c.convex_hulls[name].points
        assert np.all(np.linalg.norm(pts - centre, axis=1) <= radius + 1e-9)


def test_indexing_a_batch_by_less_than_one_configuration_raises_batch_index_error(slider):
    from fieldplan.errors import BatchIndexError

    batch = slider.distance_batch(np.zeros((2, 3, 2)))
    assert batch[1, 2].distance == batch.distances[1, 2]
    with pytest.raises(BatchIndexError, match=r"does not select one configuration.*\(2, 3\)") as info:
        batch[0]
    assert isinstance(info.value, IndexError)
