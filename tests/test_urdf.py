"""URDF parsing: model contents, validation errors, mesh resolution, untrusted XML, oracles."""

from __future__ import annotations

import io
import warnings

import numpy as np
import pytest
from conftest import erd_path, need

from fieldplan.errors import (
    FieldplanError,
    FieldplanWarning,
    MeshNotFoundError,
    MissingFileError,
    ParameterError,
    UnsupportedJointError,
    URDFParseError,
    URDFValidationError,
)
from fieldplan.robot import xml as xml_mod
from fieldplan.robot.mesh_uri import resolve_mesh_uri
from fieldplan.robot.model import Box, Cylinder, JointType, Mesh, Sphere
from fieldplan.robot.urdf import load_robot
from fieldplan.robot.xml import MAX_URDF_BYTES


def robot(body: str, name: str = "r") -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n{body}\n</robot>\n'


def joint(name="j", type="revolute", parent="a", child="b", extra='<limit lower="-1" upper="1"/>'):
    return f'<joint name="{name}" type="{type}"><parent link="{parent}"/><child link="{child}"/>{extra}</joint>'


TWO = '<link name="a"/><link name="b"/>'


# --------------------------------------------------------------------------- contents


def test_load_robot_reads_links_joints_and_geometry():
    text = robot(
        """
  <link name="base">
    <visual><origin xyz="0 0 0.1" rpy="0 0 1.5"/><geometry><box size="1 2 3"/></geometry></visual>
    <collision name="c0"><geometry><cylinder radius="0.1" length="0.5"/></geometry></collision>
    <collision><geometry><sphere radius="0.2"/></geometry></collision>
  </link>
  <link name="arm"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="tip"/>
  <joint name="j1" type="continuous">
    <parent link="base"/><child link="arm"/>
    <origin xyz="1 2 3" rpy="0.1 0.2 0.3"/><axis xyz="0 0 2"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="arm"/><child link="tip"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.25" effort="10" velocity="2"/>
  </joint>""",
        name="demo",
    )
    r = load_robot(text)
    assert r.name == "demo" and r.root == "base" and r.source is None
    assert r.link_names == ("base", "arm", "tip")
    base = r.link["base"]
    assert base.visuals[0].geometry == Box((1.0, 2.0, 3.0))
    assert base.visuals[0].origin.xyz == (0.0, 0.0, 0.1) and base.visuals[0].origin.rpy == (
        0.0,
        0.0,
        1.5,
    )
    assert base.collisions[0].geometry == Cylinder(0.1, 0.5) and base.collisions[0].name == "c0"
    assert base.collisions[1].geometry == Sphere(0.2)
    j1, j2 = r.joints
    assert j1.type is JointType.CONTINUOUS and j1.limit is None
    assert j1.axis == (0.0, 0.0, 1.0)  # normalised
    assert j1.origin.xyz == (1.0, 2.0, 3.0) and j1.origin.rpy == (0.1, 0.2, 0.3)
    assert j2.type is JointType.PRISMATIC
    assert (j2.limit.lower, j2.limit.upper, j2.limit.effort, j2.limit.velocity) == (
        -0.5,
        0.25,
        10.0,
        2.0,
    )
    assert r.actuated_joint_names == ("j1", "j2")
    np.testing.assert_array_equal(r.lower_limits, [-np.inf, -0.5])


def test_axis_defaults_to_x_and_is_normalised():
    r = load_robot(robot(TWO + joint()))
    assert r.joints[0].axis == (1.0, 0.0, 0.0)
    r = load_robot(robot(TWO + joint(extra='<axis xyz="3 4 0"/><limit lower="0" upper="1"/>')))
    assert r.joints[0].axis == pytest.approx((0.6, 0.8, 0.0))


def test_mimic_defaults_and_actuated_order():
    body = (
        '<link name="a"/><link name="b"/><link name="c"/>'
        + joint("j1")
        + joint(
            "j2", parent="b", child="c", extra='<limit lower="0" upper="1"/><mimic joint="j1"/>'
        )
    )
    r = load_robot(robot(body))
    m = r.joint["j2"].mimic
    assert (m.joint, m.multiplier, m.offset) == ("j1", 1.0, 0.0)
    assert r.actuated_joint_names == ("j1",)


def test_mimic_of_mimic_is_resolved_to_the_actuated_leader():
    links = "".join(f'<link name="{n}"/>' for n in "abcd")
    body = (
        links
        + joint("j1", parent="a", child="b")
        + joint(
            "j2",
            parent="b",
            child="c",
            extra='<limit lower="0" upper="1"/><mimic joint="j1" multiplier="2" offset="0.5"/>',
        )
        + joint(
            "j3",
            parent="c",
            child="d",
            extra='<limit lower="0" upper="1"/><mimic joint="j2" multiplier="3" offset="1"/>',
        )
    )
    r = load_robot(robot(body))
    m = r.joint["j3"].mimic
    # q3 = 3 * (2 q1 + 0.5) + 1 = 6 q1 + 2.5
    assert (m.joint, m.multiplier, m.offset) == ("j1", 6.0, 2.5)


def test_string_path_and_file_object_sources(tmp_path):
    text = robot(TWO + joint())
    f = tmp_path / "r.urdf"
    f.write_text(text)
    for src in (f, str(f)):
        r = load_robot(src)
        assert r.source == f.resolve()
    assert load_robot(io.StringIO(text)).link_names == ("a", "b")
    assert load_robot(io.BytesIO(text.encode())).link_names == ("a", "b")
    assert load_robot("   \n" + text).link_names == ("a", "b")
    with open(f, "rb") as fh:  # a real file object keeps its folder
        assert load_robot(fh).source == f.resolve()


def test_unknown_top_level_tags_are_ignored():
    body = (
        TWO
        + joint()
        + '<transmission name="t"><joint name="j"/></transmission><gazebo/><material name="m"/>'
    )
    r = load_robot(robot(body))
    assert [j.name for j in r.joints] == ["j"] and r.link_names == ("a", "b")


# --------------------------------------------------------------------------- joint errors


def test_floating_joint_raises_unsupported_joint_error():
    with pytest.raises(UnsupportedJointError, match="'jf'.*floating"):
        load_robot(robot(TWO + joint("jf", "floating", extra="")))


def test_planar_joint_raises_unsupported_joint_error():
    with pytest.raises(UnsupportedJointError, match="'jp'.*planar"):
        load_robot(robot(TWO + joint("jp", "planar", extra="")))


def test_unknown_joint_type_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="'jx'.*'screw'.*valid"):
        load_robot(robot(TWO + joint("jx", "screw")))


def test_zero_axis_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="joint 'jz'.*zero length"):
        load_robot(
            robot(TWO + joint("jz", extra='<axis xyz="0 0 0"/><limit lower="0" upper="1"/>'))
        )


@pytest.mark.parametrize("jtype", ["revolute", "prismatic"])
def test_missing_limit_raises_urdf_validation_error(jtype):
    with pytest.raises(URDFValidationError, match=f"joint 'jl'.*{jtype}.*limit"):
        load_robot(robot(TWO + joint("jl", jtype, extra="")))


def test_continuous_without_limit_is_fine():
    assert load_robot(robot(TWO + joint(type="continuous", extra=""))).joints[0].limit is None


def test_lower_above_upper_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="joint 'jl'.*lower limit 2.0 > upper limit 1.0"):
        load_robot(robot(TWO + joint("jl", extra='<limit lower="2" upper="1"/>')))


def test_mimic_missing_leader_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="'j'.*leader 'ghost' does not exist"):
        load_robot(robot(TWO + joint(extra='<limit lower="0" upper="1"/><mimic joint="ghost"/>')))


def _prefixed_hands(leader: str) -> str:
    """Two prefixed copies of a finger whose second joint mimics ``leader``."""
    links = "".join(f'<link name="{n}"/>' for n in ("base", "L1", "L2", "R1", "R2"))
    mimic = f'<limit lower="0" upper="1"/><mimic joint="{leader}" multiplier="2"/>'
    return robot(
        links
        + joint("Left_q1", parent="base", child="L1")
        + joint("Left_q2", parent="L1", child="L2", extra=mimic)
        + joint("Right_q1", parent="base", child="R1")
        + joint("Right_q2", parent="R1", child="R2", extra=mimic)
    )


def test_mimic_leader_without_its_prefix_is_read_as_the_prefixed_copy_with_a_warning():
    with pytest.warns(FieldplanWarning) as caught:
        r = load_robot(_prefixed_hands("q1"))
    assert r.joint["Left_q2"].mimic.joint == "Left_q1"
    assert r.joint["Right_q2"].mimic.joint == "Right_q1"
    assert r.joint["Right_q2"].mimic.multiplier == 2.0
    assert r.actuated_joint_names == ("Left_q1", "Right_q1")
    messages = [str(w.message) for w in caught]
    assert any("'Left_q2': mimic leader 'q1' does not exist" in m and "assumed 'Left_q1'" in m
               for m in messages), messages
    with pytest.raises(URDFValidationError, match="'Left_q2'.*'q1' does not exist.*strict"):
        load_robot(_prefixed_hands("q1"), strict=True)


def test_mimic_leader_matching_no_single_prefixed_joint_names_the_fix():
    with pytest.raises(URDFValidationError, match="'ghost' does not exist.*<mimic joint=...>"):
        load_robot(_prefixed_hands("ghost"))
    body = (
        '<link name="a"/><link name="b"/><link name="c"/><link name="d"/>'
        + joint("xq1", parent="a", child="b") + joint("xyq1", parent="a", child="c")
        + joint("xyzq2", parent="a", child="d", extra='<limit lower="0" upper="1"/><mimic joint="q1"/>')
    )
    with pytest.raises(URDFValidationError, match=r"'q1' does not exist; joints with that ending"):
        load_robot(robot(body))  # two readings (xq1, xyq1): none is safe


def test_mimic_self_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="'j'.*mimics itself"):
        load_robot(robot(TWO + joint(extra='<limit lower="0" upper="1"/><mimic joint="j"/>')))


def test_mimic_cycle_raises_urdf_validation_error():
    body = (
        '<link name="a"/><link name="b"/><link name="c"/>'
        + joint("j1", extra='<limit lower="0" upper="1"/><mimic joint="j2"/>')
        + joint(
            "j2", parent="b", child="c", extra='<limit lower="0" upper="1"/><mimic joint="j1"/>'
        )
    )
    with pytest.raises(URDFValidationError, match="cycle"):
        load_robot(robot(body))


def test_mimic_on_fixed_joint_is_ignored_or_strict_error():
    body = (
        '<link name="a"/><link name="b"/><link name="c"/>'
        + joint("j1")
        + joint("j2", "fixed", parent="b", child="c", extra='<mimic joint="j1"/>')
    )
    with pytest.warns(FieldplanWarning, match="'j2'.*fixed joint cannot move"):
        assert load_robot(robot(body)).joint["j2"].mimic is None
    with pytest.raises(URDFValidationError, match="'j2'.*fixed.*strict"):
        load_robot(robot(body), strict=True)


def test_missing_joint_link_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="joint 'j'.*child link 'zz' does not exist"):
        load_robot(robot(TWO + joint(child="zz")))


def test_missing_parent_element_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="joint 'j'.*<parent"):
        load_robot(robot(TWO + '<joint name="j" type="fixed"><child link="b"/></joint>'))


# --------------------------------------------------------------------------- tree errors


def test_no_links_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="no <link>"):
        load_robot(robot(""))


def test_two_roots_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="2 root links.*'a'.*'b'"):
        load_robot(robot(TWO))


def test_cycle_raises_urdf_validation_error():
    body = TWO + joint("j1", parent="a", child="b") + joint("j2", parent="b", child="a")
    with pytest.raises(URDFValidationError, match="cycle"):
        load_robot(robot(body))


def test_cycle_beside_a_root_raises_urdf_validation_error():
    body = (
        '<link name="r"/><link name="a"/><link name="b"/><link name="c"/>'
        + joint("j0", parent="r", child="c")
        + joint("j1", parent="a", child="b")
        + joint("j2", parent="b", child="a")
    )
    with pytest.raises(URDFValidationError, match="not reachable.*cycle"):
        load_robot(robot(body))


def test_self_loop_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="'j'.*own parent"):
        load_robot(robot(TWO + joint(parent="b", child="b")))


def test_child_with_two_parents_raises_urdf_validation_error():
    body = (
        '<link name="a"/><link name="b"/><link name="c"/>'
        + joint("j1", parent="a", child="c")
        + joint("j2", parent="b", child="c")
    )
    with pytest.raises(URDFValidationError, match="link 'c' has two parents.*'j1'.*'j2'"):
        load_robot(robot(body))


def test_duplicate_link_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="duplicate link name 'a'"):
        load_robot(robot('<link name="a"/><link name="a"/>'))


def test_duplicate_joint_raises_urdf_validation_error():
    body = (
        '<link name="a"/><link name="b"/><link name="c"/>'
        + joint("j", child="b")
        + joint("j", child="c")
    )
    with pytest.raises(URDFValidationError, match="duplicate joint name 'j'"):
        load_robot(robot(body))


def test_link_without_name_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="name"):
        load_robot(robot("<link/>"))


def test_wrong_root_element_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="<sdf>"):
        load_robot("<sdf/>")


def test_robot_without_name_warns_or_strict_error():
    text = "<robot><link name='a'/></robot>"
    with pytest.warns(FieldplanWarning, match="no 'name'"):
        assert load_robot(text).name == "robot"
    with pytest.raises(URDFValidationError, match="strict"):
        load_robot(text, strict=True)


# --------------------------------------------------------------------------- numbers


def geom_robot(geometry: str) -> str:
    return robot(f'<link name="a"><collision><geometry>{geometry}</geometry></collision></link>')


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN", "1e999"])
@pytest.mark.parametrize(
    "template",
    [
        '<link name="a"/><link name="b"/>'
        + joint(extra='<origin xyz="0 {v} 0"/><limit lower="0" upper="1"/>'),
        '<link name="a"/><link name="b"/>'
        + joint(extra='<origin rpy="{v} 0 0"/><limit lower="0" upper="1"/>'),
        '<link name="a"/><link name="b"/>'
        + joint(extra='<axis xyz="1 0 {v}"/><limit lower="0" upper="1"/>'),
        '<link name="a"/><link name="b"/>' + joint(extra='<limit lower="{v}" upper="1"/>'),
        '<link name="a"/><link name="b"/>' + joint(extra='<limit lower="0" upper="{v}"/>'),
        '<link name="a"/><link name="b"/>'
        + joint(extra='<limit lower="0" upper="1" effort="{v}"/>'),
        '<link name="a"><collision><geometry><box size="1 {v} 1"/></geometry></collision></link>',
        '<link name="a"><collision><geometry><sphere radius="{v}"/></geometry></collision></link>',
        '<link name="a"><collision><geometry><cylinder radius="1" length="{v}"/></geometry></collision></link>',
        '<link name="a"><visual><origin xyz="{v} 0 0"/><geometry><sphere radius="1"/></geometry></visual></link>',
        '<link name="a"><collision><geometry><mesh filename="m.stl" scale="1 1 {v}"/></geometry></collision></link>',
        '<link name="a"/><link name="b"/><link name="c"/>'
        + joint(child="b")
        + joint(
            "k",
            parent="b",
            child="c",
            extra='<limit lower="0" upper="1"/><mimic joint="j" multiplier="{v}"/>',
        ),
        '<link name="a"/><link name="b"/><link name="c"/>'
        + joint(child="b")
        + joint(
            "k",
            parent="b",
            child="c",
            extra='<limit lower="0" upper="1"/><mimic joint="j" offset="{v}"/>',
        ),
    ],
)
def test_non_finite_number_raises_urdf_validation_error(template, bad):
    with pytest.raises(URDFValidationError, match="not finite"):
        load_robot(robot(template.replace("{v}", bad)), resolve_meshes=False)


@pytest.mark.parametrize(
    "geometry, attr",
    [
        ('<box size="1 0 1"/>', "size"),
        ('<box size="1 -2 1"/>', "size"),
        ('<sphere radius="0"/>', "radius"),
        ('<sphere radius="-1"/>', "radius"),
        ('<cylinder radius="-0.1" length="1"/>', "radius"),
        ('<cylinder radius="0.1" length="0"/>', "length"),
    ],
)
def test_non_positive_size_raises_urdf_validation_error(geometry, attr):
    with pytest.raises(URDFValidationError, match=f"link 'a'.*'{attr}' must be > 0"):
        load_robot(geom_robot(geometry), resolve_meshes=False)


@pytest.mark.parametrize("scale", ["1 0 1", "0"])
def test_zero_mesh_scale_raises_urdf_validation_error(scale):
    with pytest.raises(URDFValidationError, match="link 'a'.*'scale' must be non-zero"):
        load_robot(geom_robot(f'<mesh filename="m.stl" scale="{scale}"/>'), resolve_meshes=False)


def test_negative_mesh_scale_mirrors():
    r = load_robot(geom_robot('<mesh filename="m.stl" scale="1 -1 0.5"/>'), resolve_meshes=False)
    assert r.links[0].collisions[0].geometry.scale == (1.0, -1.0, 0.5)


def test_malformed_xyz_raises_urdf_validation_error_naming_attribute_and_element():
    with pytest.raises(
        URDFValidationError,
        match=r"joint 'j' <origin> \(line \d+\): attribute 'xyz'='1 2'.*3 number",
    ):
        load_robot(robot(TWO + joint(extra='<origin xyz="1 2"/><limit lower="0" upper="1"/>')))


@pytest.mark.parametrize("text", ["1,2,3", "a b c", "1 2 3x", "0x1 0 0", "1_0 0 0"])
def test_non_numeric_xyz_raises_urdf_validation_error(text):
    with pytest.raises(URDFValidationError, match="'xyz'.*not a number|'xyz'.*number"):
        load_robot(robot(TWO + joint(extra=f'<origin xyz="{text}"/><limit lower="0" upper="1"/>')))


def test_box_without_size_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="<box>.*missing attribute 'size'"):
        load_robot(geom_robot("<box/>"))


def test_mesh_without_filename_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="<mesh>.*'filename'"):
        load_robot(geom_robot("<mesh/>"))


def test_single_value_mesh_scale_is_broadcast():
    r = load_robot(geom_robot('<mesh filename="m.stl" scale="0.001"/>'), resolve_meshes=False)
    assert r.links[0].collisions[0].geometry == Mesh("m.stl", (0.001, 0.001, 0.001), None)


def test_two_shapes_in_one_geometry_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="2 shapes"):
        load_robot(geom_robot('<box size="1 1 1"/><sphere radius="1"/>'))


# --------------------------------------------------------------------------- strict mode


def test_unknown_geometry_warns_and_is_dropped():
    with pytest.warns(FieldplanWarning, match="capsule"):
        r = load_robot(geom_robot('<capsule radius="1" length="2"/>'))
    assert r.links[0].collisions == ()


def test_unknown_geometry_in_strict_mode_raises_urdf_validation_error():
    with pytest.raises(URDFValidationError, match="link 'a'.*capsule.*strict"):
        load_robot(geom_robot('<capsule radius="1" length="2"/>'), strict=True)


def test_link_with_visual_but_no_collision_in_strict_mode_raises_urdf_validation_error():
    text = robot('<link name="a"><visual><geometry><box size="1 1 1"/></geometry></visual></link>')
    with pytest.warns(FieldplanWarning, match="link 'a' has visual but no collision"):
        load_robot(text)
    with pytest.raises(URDFValidationError, match="link 'a' has visual but no collision"):
        load_robot(text, strict=True)


def test_element_without_geometry_in_strict_mode_raises_urdf_validation_error():
    text = robot('<link name="a"><collision><origin xyz="0 0 0"/></collision></link>')
    with pytest.warns(FieldplanWarning, match="no <geometry>"):
        assert load_robot(text).links[0].collisions == ()
    with pytest.raises(URDFValidationError, match="no <geometry>"):
        load_robot(text, strict=True)


def test_frame_only_links_are_fine_in_strict_mode():
    r = load_robot(robot(TWO + joint()), strict=True)
    assert r.link_names == ("a", "b")


# --------------------------------------------------------------------------- mesh resolution


def mesh_robot(uri: str) -> str:
    return robot(
        f'<link name="body"><collision><geometry><mesh filename="{uri}"/></geometry></collision></link>'
    )


@pytest.fixture
def pkg_tree(tmp_path, monkeypatch):
    """tmp/ws/my_pkg/meshes/m.stl, tmp/ws/other_dir (package.xml says my_pkg2)/x.stl, tmp/ws/my_pkg/urdf/."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    ws = tmp_path / "ws"
    (ws / "my_pkg" / "meshes").mkdir(parents=True)
    (ws / "my_pkg" / "urdf").mkdir()
    (ws / "my_pkg" / "meshes" / "m.stl").write_bytes(b"solid x\nendsolid x\n")
    other = ws / "other_dir"
    other.mkdir()
    (other / "package.xml").write_text("<package><name>my_pkg2</name></package>")
    (other / "x.stl").write_bytes(b"solid x\nendsolid x\n")
    return ws


def test_package_uri_resolves_through_package_dirs_list(pkg_tree):
    r = load_robot(mesh_robot("package://my_pkg/meshes/m.stl"), package_dirs=[pkg_tree])
    g = r.links[0].collisions[0].geometry
    assert g.path == (pkg_tree / "my_pkg" / "meshes" / "m.stl").resolve()
    assert g.filename == "package://my_pkg/meshes/m.stl"


def test_package_uri_resolves_through_the_package_folder_itself(pkg_tree):
    r = load_robot(mesh_robot("package://my_pkg/meshes/m.stl"), package_dirs=[pkg_tree / "my_pkg"])
    assert r.links[0].collisions[0].geometry.path.name == "m.stl"
    # package.xml names the package even though the folder name differs
    r = load_robot(mesh_robot("package://my_pkg2/x.stl"), package_dirs=[pkg_tree / "other_dir"])
    assert r.links[0].collisions[0].geometry.path == (pkg_tree / "other_dir" / "x.stl").resolve()


def test_package_uri_resolves_through_dict(pkg_tree):
    r = load_robot(
        mesh_robot("package://anything/x.stl"), package_dirs={"anything": pkg_tree / "other_dir"}
    )
    assert r.links[0].collisions[0].geometry.path.name == "x.stl"


def test_package_uri_resolves_through_ros_package_path(pkg_tree, monkeypatch, tmp_path):
    import os

    monkeypatch.setenv(
        "ROS_PACKAGE_PATH", os.pathsep.join([str(tmp_path / "nowhere"), str(pkg_tree)])
    )
    r = load_robot(mesh_robot("package://my_pkg/meshes/m.stl"))
    assert r.links[0].collisions[0].geometry.path.name == "m.stl"


def test_package_uri_resolves_through_ament_prefix_path(pkg_tree, monkeypatch, tmp_path):
    prefix = tmp_path / "install"
    (prefix / "share" / "amt" / "meshes").mkdir(parents=True)
    (prefix / "share" / "amt" / "meshes" / "a.stl").write_bytes(b"solid\nendsolid\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    r = load_robot(mesh_robot("package://amt/meshes/a.stl"))
    assert (
        r.links[0].collisions[0].geometry.path
        == (prefix / "share" / "amt" / "meshes" / "a.stl").resolve()
    )


def test_package_uri_resolves_through_urdf_ancestors(pkg_tree):
    f = pkg_tree / "my_pkg" / "urdf" / "r.urdf"
    f.write_text(mesh_robot("package://my_pkg/meshes/m.stl"))
    r = load_robot(f)
    assert (
        r.links[0].collisions[0].geometry.path
        == (pkg_tree / "my_pkg" / "meshes" / "m.stl").resolve()
    )


def test_package_dirs_win_over_ancestors(pkg_tree, tmp_path):
    alt = tmp_path / "alt" / "my_pkg" / "meshes"
    alt.mkdir(parents=True)
    (alt / "m.stl").write_bytes(b"solid\nendsolid\n")
    f = pkg_tree / "my_pkg" / "urdf" / "r.urdf"
    f.write_text(mesh_robot("package://my_pkg/meshes/m.stl"))
    r = load_robot(f, package_dirs=[tmp_path / "alt"])
    assert r.links[0].collisions[0].geometry.path == (alt / "m.stl").resolve()


def test_relative_and_file_uris_resolve_against_urdf_folder(pkg_tree, monkeypatch, tmp_path):
    f = pkg_tree / "my_pkg" / "urdf" / "r.urdf"
    mesh = (pkg_tree / "my_pkg" / "meshes" / "m.stl").resolve()
    monkeypatch.chdir(tmp_path)  # the cwd must not matter
    for uri in ("../meshes/m.stl", f"file://{mesh}", "file://../meshes/m.stl", str(mesh)):
        f.write_text(mesh_robot(uri))
        assert load_robot(f).links[0].collisions[0].geometry.path == mesh, uri


def test_relative_path_is_not_resolved_against_cwd(tmp_path, monkeypatch):
    (tmp_path / "m.stl").write_bytes(b"solid\nendsolid\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(MeshNotFoundError, match="no base folder"):
        load_robot(mesh_robot("m.stl"))


def test_relative_path_from_string_uses_package_dirs(tmp_path):
    (tmp_path / "m.stl").write_bytes(b"solid\nendsolid\n")
    r = load_robot(mesh_robot("m.stl"), package_dirs=[tmp_path])
    assert r.links[0].collisions[0].geometry.path == (tmp_path / "m.stl").resolve()


def test_missing_package_mesh_raises_mesh_not_found_error_listing_paths(pkg_tree, tmp_path):
    f = pkg_tree / "my_pkg" / "urdf" / "r.urdf"
    f.write_text(mesh_robot("package://my_pkg/meshes/gone.stl"))
    with pytest.raises(MeshNotFoundError) as info:
        load_robot(f, package_dirs=[tmp_path / "elsewhere"])
    msg = str(info.value)
    assert "link 'body'" in msg and "package://my_pkg/meshes/gone.stl" in msg
    assert str(tmp_path / "elsewhere" / "my_pkg" / "meshes" / "gone.stl") in msg
    assert str(pkg_tree / "my_pkg" / "meshes" / "gone.stl") in msg


def test_unknown_package_raises_mesh_not_found_error():
    with pytest.raises(
        MeshNotFoundError, match="link 'body'.*package://nope/x.stl.*'nope' not found"
    ):
        load_robot(mesh_robot("package://nope/x.stl"))


@pytest.mark.parametrize(
    "uri", ["http://example.com/m.stl", "https://example.com/m.stl", "ftp://h/m.stl"]
)
def test_network_uri_raises_mesh_not_found_error(uri, monkeypatch):
    import socket

    def no_network(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("network used")

    monkeypatch.setattr(socket, "create_connection", no_network)
    monkeypatch.setattr(socket.socket, "connect", no_network)
    with pytest.raises(MeshNotFoundError, match="never downloads"):
        load_robot(mesh_robot(uri))


def test_missing_absolute_mesh_raises_mesh_not_found_error(tmp_path):
    with pytest.raises(MeshNotFoundError, match="link 'body'.*does not exist"):
        load_robot(mesh_robot(str(tmp_path / "none.stl")))


def test_mesh_errors_are_raised_in_non_strict_mode_too():
    with pytest.raises(MeshNotFoundError):
        load_robot(mesh_robot("package://nope/x.stl"), strict=False)


def test_resolve_meshes_false_keeps_path_none():
    r = load_robot(mesh_robot("package://nope/x.stl"), resolve_meshes=False)
    assert r.links[0].collisions[0].geometry == Mesh("package://nope/x.stl", (1.0, 1.0, 1.0), None)


def test_resolve_mesh_uri_function_directly(pkg_tree):
    p = resolve_mesh_uri("package://my_pkg/meshes/m.stl", package_dirs=[pkg_tree])
    assert p.is_absolute() and p.name == "m.stl"
    with pytest.raises(MeshNotFoundError, match="package name"):
        resolve_mesh_uri("package://onlyname")


# --------------------------------------------------------------------------- untrusted XML


def test_not_xml_raises_urdf_parse_error():
    with pytest.raises(URDFParseError, match="not well-formed"):
        load_robot("<robot name='x'><link name='a'></robot>")


def test_missing_file_raises_missing_file_error(tmp_path):
    with pytest.raises(MissingFileError, match="none.urdf") as info:
        load_robot(tmp_path / "none.urdf")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, FieldplanError)


def test_unreadable_path_raises_urdf_parse_error(tmp_path):
    with pytest.raises(URDFParseError, match="cannot read"):
        load_robot(tmp_path)  # a folder


def test_billion_laughs_raises_urdf_parse_error():
    lol = (
        '<?xml version="1.0"?>\n<!DOCTYPE lolz [\n <!ENTITY lol "lol">\n'
        + "".join(
            f' <!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">\n'
            for i in range(1, 10)
        )
        + ']>\n<robot name="&lol9;"><link name="a"/></robot>'
    )
    with pytest.raises(URDFParseError, match="DOCTYPE"):
        load_robot(lol)


def test_external_entity_raises_urdf_parse_error_and_reads_nothing(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET-CONTENT")
    doc = (
        f'<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY xxe SYSTEM "file://{secret}">]>\n'
        '<robot name="r"><link name="&xxe;"/></robot>'
    )
    for src in (doc, doc.encode()):
        with pytest.raises(URDFParseError) as info:
            load_robot(src)
        assert "TOP-SECRET" not in str(info.value) and "TOP-SECRET" not in repr(
            info.value.__cause__
        )
    # also as a file, and behind a parameter entity
    f = tmp_path / "x.urdf"
    f.write_text(
        doc.replace(
            "<!ENTITY xxe", '<!ENTITY % p SYSTEM "file://' + str(secret) + '"> %p; <!ENTITY xxe'
        )
    )
    with pytest.raises(URDFParseError) as info:
        load_robot(f)
    assert "TOP-SECRET" not in str(info.value)


def test_entity_without_doctype_is_not_expanded():
    # an undeclared entity reference is a well-formedness error, never expanded
    with pytest.raises(URDFParseError):
        load_robot('<robot name="&xxe;"><link name="a"/></robot>')


@pytest.mark.parametrize(
    "decl", ["<!doctype robot>", "<!DOCTYPE robot SYSTEM 'http://x/r.dtd'>", "<!ELEMENT a ANY>"]
)
def test_any_markup_declaration_raises_urdf_parse_error(decl):
    with pytest.raises(URDFParseError, match="declaration"):
        load_robot(f'<?xml version="1.0"?>{decl}<robot name="r"><link name="a"/></robot>')


def test_doctype_hidden_in_utf16_raises_urdf_parse_error():
    doc = '<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE r [<!ENTITY a "b">]><robot name="&a;"><link name="a"/></robot>'
    with pytest.raises(URDFParseError, match="DOCTYPE"):
        load_robot(doc.encode("utf-16"))


def test_utf16_document_without_doctype_loads():
    doc = '<?xml version="1.0" encoding="UTF-16"?><robot name="r"><link name="a"/></robot>'
    assert load_robot(doc.encode("utf-16")).name == "r"


def test_comments_and_cdata_are_allowed():
    text = robot("<!-- a comment --><link name='a'><![CDATA[ text ]]></link>")
    assert load_robot(text).link_names == ("a",)


def test_oversized_document_raises_urdf_parse_error(tmp_path, monkeypatch):
    assert MAX_URDF_BYTES == 16 * 1024 * 1024
    monkeypatch.setattr(xml_mod, "MAX_URDF_BYTES", 1000)
    big = robot('<link name="a"/>' + "<!--" + "x" * 2000 + "-->")
    with pytest.raises(URDFParseError, match="MAX_URDF_BYTES"):
        load_robot(big)
    f = tmp_path / "big.urdf"
    f.write_text(big)
    with pytest.raises(URDFParseError, match="MAX_URDF_BYTES"):
        load_robot(f)
    with pytest.raises(URDFParseError, match="MAX_URDF_BYTES"):
        load_robot(io.StringIO(big))


def test_deeply_nested_document_raises_urdf_error():
    text = '<robot name="r"><link name="a"/>' + "<x>" * 100000 + "</x>" * 100000 + "</robot>"
    with pytest.raises(URDFParseError):
        load_robot(text)


def test_bad_source_type_raises_urdf_parse_error():
    with pytest.raises(URDFParseError, match="int"):
        load_robot(42)


# --------------------------------------------------------------------------- real robots vs yourdfpy


ERD_ROBOTS = [
    ("panda_description/urdf/panda.urdf", 8),
    ("ur_description/urdf/ur5_robot.urdf", 6),
    ("ur_description/urdf/ur10_robot.urdf", 6),
    ("kinova_description/robots/kinova.urdf", 6),
    ("so_arm_description/urdf/so100.urdf", 6),
    ("xarm_description/urdf/xarm7.urdf", 7),
]


@pytest.mark.parametrize("rel, n_dof", ERD_ROBOTS)
def test_example_robots_match_yourdfpy(rel, n_dof):
    yourdfpy = need("yourdfpy")
    path = erd_path(rel)
    ours = load_robot(path)
    ref = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    assert ours.n_dof == n_dof
    assert ours.source == path.resolve()
    assert ours.name == ref.robot.name
    assert ours.link_names == tuple(link.name for link in ref.robot.links)
    assert tuple(j.name for j in ours.joints) == tuple(j.name for j in ref.robot.joints)
    assert ours.actuated_joint_names == tuple(ref.actuated_joint_names)
    for j, rj in zip(ours.joints, ref.robot.joints):
        assert j.type.value == rj.type, j.name
        assert (j.parent, j.child) == (rj.parent, rj.child)
        T_ref = rj.origin if rj.origin is not None else np.eye(4)
        np.testing.assert_allclose(j.origin.matrix(), T_ref, atol=1e-12, err_msg=j.name)
        if j.type is not JointType.FIXED:
            ref_axis = np.asarray(rj.axis if rj.axis is not None else (1, 0, 0), float)
            np.testing.assert_allclose(j.axis, ref_axis / np.linalg.norm(ref_axis), atol=1e-12)
        if j.limit is not None and rj.limit is not None and j.type is not JointType.CONTINUOUS:
            assert (j.limit.lower, j.limit.upper) == (rj.limit.lower, rj.limit.upper), j.name
        assert (j.mimic is None) == (rj.mimic is None)
    # every mesh resolved to an existing file
    for link in ours.links:
        for g in (*link.visuals, *link.collisions):
            if isinstance(g.geometry, Mesh):
                assert g.geometry.path is not None and g.geometry.path.is_file()


def test_panda_mesh_found_by_ancestor_search(monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    path = erd_path("panda_description/urdf/panda.urdf")
    r = load_robot(path)
    g = r.link["panda_link0"].collisions[0].geometry
    assert (
        g.filename
        == "package://example-robot-data/robots/panda_description/meshes/collision/link0.stl"
    )
    assert g.path == (path.parents[1] / "meshes" / "collision" / "link0.stl").resolve()
    assert r.joint["panda_finger_joint2"].mimic.joint == "panda_finger_joint1"
    assert r.n_dof == 8 and r.root == "panda_link0"


def test_all_errors_are_fieldplan_errors():
    for exc in (
        URDFParseError, URDFValidationError, UnsupportedJointError, MeshNotFoundError, MissingFileError
    ):
        assert issubclass(exc, FieldplanError)


# --------------------------------------------------------------------------- unknown markup


@pytest.mark.parametrize(
    "body, needle",
    [
        (TWO + joint(extra='<orgin xyz="0 0 1"/><limit lower="-1" upper="1"/>'),
         r"line 3: unknown element <orgin> in <joint name='j'> \(valid: \['axis'"),
        (TWO + joint(extra='<limit lowr="-1" upper="1"/>'),
         r"line 3: unknown attribute 'lowr' in <limit> of <joint name='j'> "
         r"\(valid: \['effort', 'lower', 'upper', 'velocity'\]\)"),
        ('<link name="a"/><link name="b">\n<colision><geometry><box size="1 1 1"/></geometry></colision></link>'
         + joint(), r"line 4: unknown element <colision> in <link name='b'>"),
        ('<link name="a"/><link name="b"><visual><geometry><sphere radius="1" radus="2"/></geometry>'
         "</visual></link>" + joint(), r"unknown attribute 'radus' in <sphere> of <link name='b'>"),
        (TWO + joint(extra='<limit lower="-1" upper="1"><lower>2</lower></limit>'),
         r"unknown element <lower> in <limit> of <joint name='j'> \(valid: \[\]\)"),
    ],
)
def test_unknown_markup_inside_links_and_joints_warns_or_raises_when_strict(body, needle):
    with pytest.warns(FieldplanWarning, match=needle):
        load_robot(robot(body))
    with pytest.raises(URDFValidationError, match=needle + ".*strict mode"):
        load_robot(robot(body), strict=True)


def test_misspelt_limit_attribute_leaves_its_default_and_says_so():
    with pytest.warns(FieldplanWarning, match="lowr"):
        r = load_robot(robot(TWO + joint(extra='<limit lowr="-1" upper="1"/>')))
    assert r.joint["j"].limit.lower == 0.0  # what the warning is about


def test_extensions_namespaces_and_top_level_tags_pass_silently():
    body = (
        '<link name="a" xmlns:x="urn:x"><contact><lateral_friction value="1"/></contact>'
        '<collision><geometry><box size="1 1 1"/></geometry><material name="m"/></collision>'
        '<x:extra/></link><link name="b"/>'
        + joint(extra='<limit lower="-1" upper="1" current="3"/><dynamics damping="1" mu_coulomb="0"/>')
        + '<gazebo reference="a"><mu1>0.2</mu1></gazebo><transmission name="t"/>'
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_robot(robot(body), strict=True)


def test_missing_visual_mesh_beside_collision_geometry_warns_and_keeps_no_path(tmp_path):
    (tmp_path / "c.stl").write_bytes(b"solid x\nendsolid x\n")
    text = robot(
        '<link name="a"><visual><geometry><mesh filename="missing.stl"/></geometry></visual>'
        '<collision><geometry><mesh filename="c.stl"/></geometry></collision></link>'
    )
    urdf = tmp_path / "r.urdf"
    urdf.write_text(text)
    with pytest.warns(FieldplanWarning, match=r"link 'a' <visual> #0.*missing.stl.*collision geometry stands in"):
        r = load_robot(urdf)
    assert r.link["a"].visuals[0].geometry.path is None
    assert r.link["a"].collisions[0].geometry.path == (tmp_path / "c.stl").resolve()
    with pytest.raises(URDFValidationError, match="missing.stl.*strict"):
        load_robot(urdf, strict=True)


def test_missing_visual_mesh_of_a_link_without_collision_geometry_raises(tmp_path):
    urdf = tmp_path / "r.urdf"
    urdf.write_text(robot('<link name="a"><visual><geometry><mesh filename="missing.stl"/></geometry></visual></link>'))
    with pytest.raises(MeshNotFoundError, match="link 'a'.*missing.stl"):
        load_robot(urdf)


def _missing_mesh_robot() -> str:
    missing = '<geometry><mesh filename="/nonexistent/part.stl"/></geometry>'
    box = '<geometry><box size="0.1 0.1 0.1"/></geometry>'
    return robot(
        f'<link name="a"><collision>{box}</collision><collision>{missing}</collision></link>'
        f'<link name="b"><collision>{missing}</collision><visual>{box}</visual></link>'
        + joint()
    )


def test_missing_collision_mesh_raises_naming_the_fallback_option():
    with pytest.raises(MeshNotFoundError, match="(?s)link 'a'.*part.stl.*missing_meshes='fallback'"):
        load_robot(_missing_mesh_robot())
    with pytest.raises(ParameterError, match="missing_meshes must be one of"):
        load_robot(_missing_mesh_robot(), missing_meshes="skip")


def test_missing_meshes_fallback_keeps_the_other_elements_or_the_visual_with_warnings():
    with pytest.warns(FieldplanWarning) as caught:
        r = load_robot(_missing_mesh_robot(), missing_meshes="fallback")
    a, b = r.link["a"], r.link["b"]
    assert [type(e.geometry) for e in a.collisions] == [Box]
    assert b.collisions == () and [type(e.geometry) for e in b.visuals] == [Box]
    messages = [str(w.message) for w in caught]
    assert sum("part.stl" in m and "element dropped" in m for m in messages) == 2, messages
    assert any("link 'b': no collision element is left; the link is checked with its visual"
               in m for m in messages), messages


def test_the_format_dispatch_reads_and_parses_a_urdf_once(monkeypatch):
    import fieldplan
    from fieldplan.data import demo_urdf_path
    from fieldplan.robot import loader
    from fieldplan.robot import urdf as urdf_reader

    calls = []

    def counted(real):
        def parse(*args, **kwargs):
            calls.append(args[1] if len(args) > 1 else "")
            return real(*args, **kwargs)
        return parse

    monkeypatch.setattr(loader, "parse_xml", counted(loader.parse_xml))
    monkeypatch.setattr(urdf_reader, "parse_xml", counted(urdf_reader.parse_xml))
    robot = fieldplan.load_robot(demo_urdf_path())
    assert robot.source == demo_urdf_path().resolve()
    assert len(calls) == 1, calls
