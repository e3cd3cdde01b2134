"""What the demo's viewer marks: which links are red, and the note on links without visual meshes."""

from __future__ import annotations

import numpy as np
import pytest

from fieldplan.app.demo import near_links, unresolved_visuals
from fieldplan.collision import CollisionChecker
from fieldplan.errors import FieldplanWarning
from fieldplan.geometry.scene import Box, Scene
from fieldplan.robot.urdf import load_robot

# Two 0.1 m cubes, 10 mm apart at q = 0; "slide" moves cube b along -x towards a. The empty
# link between them makes them non-adjacent, so their pair is checked.
PAIR = """<robot name="pair">
  <link name="a"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="carriage"/>
  <link name="b"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="carriage"/>
    <origin xyz="0.11 0 0"/><axis xyz="-1 0 0"/><limit lower="-0.5" upper="0.009"/></joint>
  <joint name="turn" type="revolute"><parent link="carriage"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>
</robot>"""


@pytest.fixture
def pair():
    return CollisionChecker(load_robot(PAIR))


def test_links_close_by_design_are_not_red_until_they_come_closer(pair):
    assert pair.pairs("self") == (("a", "b"),)
    Q = np.array([[0.0, 0.0], [0.005, 0.0], [-0.2, 0.0], [-0.005, 0.0]])  # gaps 10, 5, 210, 15 mm
    assert near_links(pair, Q, threshold=0.02) == [set(), {"a", "b"}, set(), set()]
    # measured from another rest pose, the 10 mm gap is closer than at rest: red
    assert near_links(pair, Q[:1], threshold=0.02, rest=[-0.2, 0.0]) == [{"a", "b"}]


def test_a_link_near_an_obstacle_is_red(pair):
    scene = Scene()
    scene.add("post", Box((0.05, 0.05, 0.05)), position=(0.11, 0.0, 0.085))  # 10 mm above b
    pair.set_scene(scene)
    Q = np.array([[-0.2, 0.0], [-0.1, 0.0], [0.0, 0.0]])  # b to the post: 160, 27, 10 mm
    assert near_links(pair, Q, threshold=0.02, rest=[0.0, 0.0]) == [set(), set(), {"b"}]


def test_links_whose_visual_mesh_is_missing_are_listed(tmp_path):
    (tmp_path / "c.stl").write_bytes(b"solid x\nendsolid x\n")
    urdf = tmp_path / "r.urdf"
    urdf.write_text(
        '<robot name="r"><link name="a"><visual><geometry><mesh filename="gone.stl"/></geometry></visual>'
        '<collision><geometry><box size="1 1 1"/></geometry></collision></link>'
        '<link name="b"><visual><geometry><box size="1 1 1"/></geometry></visual>'
        '<collision><geometry><box size="1 1 1"/></geometry></collision></link>'
        '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>'
    )
    with pytest.warns(FieldplanWarning, match="gone.stl"):
        robot = load_robot(urdf)
    assert unresolved_visuals(robot) == ["a"]
