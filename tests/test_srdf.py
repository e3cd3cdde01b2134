"""SRDF parsing: disabled pairs, groups, group states, name checks, unsafe XML."""

from __future__ import annotations

import io
import warnings

import pytest
from conftest import erd_path

from fieldplan.errors import FieldplanWarning, MissingFileError, URDFParseError, URDFValidationError
from fieldplan.robot.srdf import SRDF, DisabledPair, EndEffector, GroupState, load_srdf
from fieldplan.robot.urdf import load_robot

ROBOT = load_robot(
    '<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
    '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><limit lower="-1" upper="1"/></joint>'
    '<joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint></robot>'
)


def srdf(body: str) -> str:
    return f'<?xml version="1.0"?><robot name="r">{body}</robot>'


def test_load_srdf_reads_pairs_groups_and_states():
    s = load_srdf(
        srdf(
            '<virtual_joint name="world_joint" type="floating" parent_frame="world" child_link="a"/>'
            '<group name="arm"><joint name="j1"/><link name="c"/><chain base_link="a" tip_link="c"/></group>'
            '<group name="all"><group name="arm"/></group>'
            '<group_state name="home" group="arm"><joint name="j1" value="0.5"/>'
            '<joint name="world_joint" value="0 0 1 0 0 0 1"/></group_state>'
            '<disable_collisions link1="a" link2="b" reason="Adjacent"/>'
            '<disable_collisions link1="a" link2="c"/>'
        ),
        ROBOT,
    )
    assert isinstance(s, SRDF) and s.name == "r"
    assert s.disabled_pairs == (DisabledPair("a", "b", "Adjacent"), DisabledPair("a", "c", ""))
    a, b, why = s.disabled_pairs[0]  # unpacks like a tuple (acm.py takes (a, b, reason))
    assert (a, b, why) == ("a", "b", "Adjacent")
    assert (
        s.groups[0].joints == ("j1",)
        and s.groups[0].chains == (("a", "c"),)
        and s.groups[1].subgroups == ("arm",)
    )
    gs = s.group_state("home")
    assert isinstance(gs, GroupState) and gs.group == "arm"
    assert gs.joint_values == {"j1": 0.5}
    assert gs.multi_dof_values == {"world_joint": (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)}
    assert s.virtual_joints == ("world_joint",)


def test_sources_path_and_file_object(tmp_path):
    text = srdf('<disable_collisions link1="a" link2="b" reason="Never"/>')
    f = tmp_path / "r.srdf"
    f.write_text(text)
    assert load_srdf(f).source == f.resolve()
    assert load_srdf(str(f)).disabled_pairs == load_srdf(io.StringIO(text)).disabled_pairs


def test_unknown_disable_collisions_link_is_skipped_with_a_warning():
    text = srdf(
        '<disable_collisions link1="a" link2="b" reason="Adjacent"/>'
        '<disable_collisions link1="a" link2="ghost1" reason="Never"/>'
    )
    assert len(load_srdf(text).disabled_pairs) == 2  # nothing to match without a robot
    with pytest.warns(FieldplanWarning, match=r"line 1: <disable_collisions link1='a' link2='ghost1'> "
                      r"names link\(s\) \['ghost1'\] that robot 'r' lacks; entry skipped"):
        s = load_srdf(text, ROBOT)
    assert s.disabled_pairs == (DisabledPair("a", "b", "Adjacent"),)
    assert len(s.mismatches) == 1 and "ghost1" in s.mismatches[0]


def test_unknown_disable_collisions_links_raise_when_strict_listing_all():
    text = srdf(
        '<disable_collisions link1="a" link2="ghost1" reason="Never"/>'
        '<disable_collisions link1="ghost2" link2="b" reason="Never"/>'
    )
    with pytest.raises(URDFValidationError, match=r"2 <disable_collisions>.*strict.*ghost1.*ghost2"):
        load_srdf(text, ROBOT, strict=True)


@pytest.mark.parametrize(
    "element, needle",
    [
        ('<group name="arm"><chain base_link="base" tip_link="c"/></group>',
         r"<group name='arm'> names link\(s\) \['base'\]"),
        ('<group name="arm"><link name="zz"/><joint name="jz"/></group>',
         r"<group name='arm'> names link\(s\) \['zz'\] and joint\(s\) \['jz'\]"),
        ('<group_state name="s" group="g"><joint name="j1" value="0"/><joint name="root_joint" value="1"/>'
         "</group_state>", r"<group_state name='s'> names joint\(s\) \['root_joint'\]"),
        ('<end_effector name="hand" parent_link="wrist" group="g"/>',
         r"<end_effector name='hand'> names link\(s\) \['wrist'\]"),
        ('<virtual_joint name="world" type="floating" parent_frame="w" child_link="base"/>',
         r"<virtual_joint name='world'> names link\(s\) \['base'\]"),
    ],
)
def test_unused_parts_naming_unknown_names_warn_even_when_strict(element, needle):
    text = srdf(element + '<disable_collisions link1="a" link2="c" reason="Never"/>')
    for strict in (False, True):
        with pytest.warns(FieldplanWarning, match=needle + ".*not used by collision checking"):
            s = load_srdf(text, ROBOT, strict=strict)
        assert s.disabled_pairs == (DisabledPair("a", "c", "Never"),)


def test_group_state_of_a_declared_virtual_joint_does_not_warn():
    text = srdf(
        '<virtual_joint name="root_joint" type="floating" parent_frame="world" child_link="a"/>'
        '<group_state name="s" group="g"><joint name="root_joint" value="0 0 1 0 0 0 1"/></group_state>'
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_srdf(text, ROBOT).mismatches == ()


def test_end_effectors_are_read():
    s = load_srdf(srdf('<end_effector name="hand" parent_link="c" group="g" parent_group="arm"/>'))
    assert s.end_effectors == (EndEffector("hand", "c", "g", "arm"),)


def test_missing_srdf_file_raises_missing_file_error(tmp_path):
    with pytest.raises(MissingFileError, match="none.srdf"):
        load_srdf(tmp_path / "none.srdf")


def test_non_finite_group_state_value_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="group_state 's'.*'value'.*not finite"):
        load_srdf(
            srdf('<group_state name="s" group="g"><joint name="j1" value="nan"/></group_state>')
        )


def test_malformed_group_state_value_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="'value'.*not a number"):
        load_srdf(
            srdf('<group_state name="s" group="g"><joint name="j1" value="zero"/></group_state>')
        )


def test_disabled_pair_without_link_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="'link2'"):
        load_srdf(srdf('<disable_collisions link1="a"/>'))


def test_missing_group_state_raises_urdf_validation_error_listing_valid():
    s = load_srdf(
        srdf('<group_state name="home" group="arm"><joint name="j1" value="0"/></group_state>')
    )
    with pytest.raises(URDFValidationError, match=r"'ready'.*\['arm/home'\]"):
        s.group_state("ready")


def test_doctype_in_srdf_raises_urdf_parse_error(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("SRDF-SECRET")
    doc = (
        f'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]>'
        '<robot name="r"><disable_collisions link1="&x;" link2="b"/></robot>'
    )
    with pytest.raises(URDFParseError, match="DOCTYPE") as info:
        load_srdf(doc)
    assert "SRDF-SECRET" not in str(info.value)


def test_wrong_root_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="<srdf>"):
        load_srdf("<srdf/>")


def test_not_xml_raises_urdf_parse_error():
    with pytest.raises(URDFParseError):
        load_srdf("<robot>")


def test_panda_srdf_matches_panda_urdf():
    robot = load_robot(erd_path("panda_description/urdf/panda.urdf"))
    s = load_srdf(erd_path("panda_description/srdf/panda.srdf"), robot)
    assert len(s.disabled_pairs) > 20
    assert DisabledPair("panda_link0", "panda_link1", "Adjacent") in s.disabled_pairs
    default = s.group_state("default")
    assert set(default.joint_values) == set(robot.actuated_joint_names)
    assert default.joint_values["panda_joint4"] == pytest.approx(-2.35619)


def test_srdf_of_another_robot_keeps_no_pair_and_raises_when_strict():
    robot = load_robot(erd_path("ur_description/urdf/ur5_robot.urdf"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = load_srdf(erd_path("panda_description/srdf/panda.srdf"), robot)
    assert s.disabled_pairs == ()
    assert [str(w.message) for w in caught] == list(s.mismatches)
    assert sum("panda_link0" in m and m.endswith("entry skipped") for m in s.mismatches) == 4
    with pytest.raises(URDFValidationError, match="panda_hand"):
        load_srdf(erd_path("panda_description/srdf/panda.srdf"), robot, strict=True)
