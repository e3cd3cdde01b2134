"""The bundled demo robot, scene and request, checked against oracles.

pinocchio (FK, URDF geometry) and coal (GJK distance on per-link convex hulls)
stand in for fieldplan's own checker, so these tests hold independently of it.
"""

from __future__ import annotations

import itertools
import struct
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml
from conftest import need

from fieldplan.data import demo_request_path, demo_scene_path, demo_srdf_path, demo_urdf_path

JOINTS = [f"joint{i}" for i in range(1, 8)]
LINKS = ["base"] + [f"link{i}" for i in range(1, 8)]
ADJACENT = {frozenset(p) for p in itertools.pairwise(LINKS)}


def _request():
    doc = yaml.safe_load(demo_request_path().read_text())
    js = doc["start_state"]["joint_state"]
    start = dict(zip(js["name"], js["position"]))
    goal = {c["joint_name"]: c["position"] for c in doc["goal_constraints"][0]["joint_constraints"]}
    return np.array([start[j] for j in JOINTS]), np.array([goal[j] for j in JOINTS])


def _srdf_pairs():
    root = ET.parse(demo_srdf_path()).getroot()
    return {
        frozenset((d.get("link1"), d.get("link2"))): d.get("reason")
        for d in root.iter("disable_collisions")
    }


def test_files_exist_and_mesh_is_small_binary_stl():
    for p in (demo_urdf_path(), demo_srdf_path(), demo_scene_path(), demo_request_path()):
        assert p.is_file() and p.stat().st_size > 0
    stl = demo_urdf_path().parent / "meshes" / "wrist.stl"
    raw = stl.read_bytes()
    (n_tri,) = struct.unpack("<I", raw[80:84])
    assert len(raw) == 84 + 50 * n_tri  # binary layout, not ASCII
    assert 12 <= n_tri <= 400


def test_mesh_script_is_deterministic(tmp_path):
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "make_demo_mesh.py"
    spec = importlib.util.spec_from_file_location("make_demo_mesh", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "wrist.stl"
    assert mod.main([str(out)]) == 0
    assert out.read_bytes() == (demo_urdf_path().parent / "meshes" / "wrist.stl").read_bytes()


def test_urdf_mesh_reference_is_relative():
    root = ET.parse(demo_urdf_path()).getroot()
    names = {m.get("filename") for m in root.iter("mesh")}
    assert names == {"meshes/wrist.stl"}


def test_yourdfpy_parses_demo():
    yourdfpy = need("yourdfpy")
    robot = yourdfpy.URDF.load(str(demo_urdf_path()), mesh_dir=str(demo_urdf_path().parent))
    assert list(robot.actuated_joint_names) == JOINTS
    assert set(robot.link_map) == set(LINKS) | {"tcp"}
    multi = [n for n, link in robot.link_map.items() if len(link.collisions) >= 2]
    assert len(multi) >= 3
    assert robot.link_map["tcp"].collisions == [] and robot.link_map["tcp"].visuals == []
    for name in JOINTS:
        lim = robot.joint_map[name].limit
        assert robot.joint_map[name].type == "revolute"
        assert lim.lower < 0 < lim.upper and lim.effort > 0 and lim.velocity > 0


def test_fieldplan_load_robot_matches_pinocchio_fk():
    pin = need("pinocchio")
    from fieldplan.robot.urdf import load_robot

    robot = load_robot(demo_urdf_path())
    assert robot.actuated_joint_names == tuple(JOINTS) and robot.root == "base"
    model = pin.buildModelFromUrdf(str(demo_urdf_path()))
    data = model.createData()
    rng = np.random.default_rng(1)
    for q in rng.uniform(robot.lower_limits, robot.upper_limits, (20, 7)):
        pin.framesForwardKinematics(model, data, q)
        T = robot.fk(q)
        for name in ("link4", "tcp"):
            M = data.oMf[model.getFrameId(name)]
            np.testing.assert_allclose(T[robot.link_index[name], :3, 3], M.translation, atol=1e-9)
    # reach: tcp 0.95 m above the shoulder (z = 0.34) when stretched
    assert robot.fk(np.zeros(7))[robot.link_index["tcp"], 2, 3] == pytest.approx(1.29)


def test_srdf_names_and_home():
    root = ET.parse(demo_srdf_path()).getroot()
    assert [g.get("name") for g in root.iter("group")] == ["arm"]
    (home,) = [s for s in root.iter("group_state") if s.get("name") == "home"]
    assert {j.get("name") for j in home.iter("joint")} == set(JOINTS)
    pairs = _srdf_pairs()
    assert {p for p, r in pairs.items() if r == "Adjacent"} == ADJACENT
    assert set(pairs.values()) == {"Adjacent", "Never"}
    assert all(p <= set(LINKS) for p in pairs)


# ---------------------------------------------------------------- oracle geometry


@pytest.fixture(scope="module")
def oracle():
    pin = need("pinocchio")
    coal = need("coal")
    trimesh = need("trimesh")
    urdf, data_dir = str(demo_urdf_path()), str(demo_urdf_path().parent)
    model = pin.buildModelFromUrdf(urdf)
    geom = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, package_dirs=[data_dir])
    data = model.createData()

    def points(go):  # vertices whose hull contains the primitive
        g, n = go.geometry, 48
        if isinstance(g, coal.Cylinder):
            r, h = g.radius / np.cos(np.pi / n), g.halfLength
            a = np.linspace(0, 2 * np.pi, n, endpoint=False)
            ring = np.c_[r * np.cos(a), r * np.sin(a)]
            P = np.r_[np.c_[ring, np.full(n, -h)], np.c_[ring, np.full(n, h)]]
        elif isinstance(g, coal.Box):
            P = (
                np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
                * g.halfSide
            )
        elif isinstance(g, coal.Sphere):
            P = trimesh.creation.icosphere(2, radius=g.radius * 1.02).vertices
        else:
            P = trimesh.load(demo_urdf_path().parent / "meshes" / "wrist.stl").vertices
        return P @ go.placement.rotation.T + go.placement.translation

    by_link: dict[str, list] = {}
    for go in geom.geometryObjects:
        by_link.setdefault(go.name.rsplit("_", 1)[0], []).append(go)
    assert set(by_link) == set(LINKS)
    fid = {name: model.getFrameId(name) for name in LINKS}
    hulls = {}
    for name, gos in by_link.items():
        M = model.frames[fid[name]].placement  # link frame in its joint frame
        P = (np.concatenate([points(go) for go in gos]) - M.translation) @ M.rotation
        v = coal.StdVec_Vec3s()
        for p in P:
            v.append(p)
        hulls[name] = coal.Convex.convexHull(v, False, "")

    def tf(R, t):
        T = coal.Transform3s()
        T.setRotation(np.array(R, float))
        T.setTranslation(np.array(t, float))
        return T

    obstacles = []
    for obj in yaml.safe_load(demo_scene_path().read_text())["world"]["collision_objects"]:
        for i, (pr, po) in enumerate(zip(obj["primitives"], obj["primitive_poses"])):
            assert pr["type"] == "box" and po["orientation"] == [0.0, 0.0, 0.0, 1.0]
            obstacles.append(
                (f"{obj['id']}[{i}]", coal.Box(*pr["dimensions"]), tf(np.eye(3), po["position"]))
            )

    def distances(q, skip=ADJACENT):
        pin.framesForwardKinematics(model, data, np.asarray(q, float))
        T = {n: tf(data.oMf[fid[n]].rotation, data.oMf[fid[n]].translation) for n in LINKS}
        out = {}
        for i, a in enumerate(LINKS):
            for b in LINKS[i + 1 :]:
                if frozenset((a, b)) not in skip:
                    out[(a, b)] = coal.distance(
                        hulls[a],
                        T[a],
                        hulls[b],
                        T[b],
                        coal.DistanceRequest(),
                        coal.DistanceResult(),
                    )
            for name, shape, To in obstacles:
                out[(a, name)] = coal.distance(
                    hulls[a], T[a], shape, To, coal.DistanceRequest(), coal.DistanceResult()
                )
        return out

    distances.lower = model.lowerPositionLimit.copy()
    distances.upper = model.upperPositionLimit.copy()
    return distances


def test_request_start_and_goal_have_2cm_clearance(oracle):
    start, goal = _request()
    for q in (start, goal):
        assert np.all(q >= oracle.lower) and np.all(q <= oracle.upper)
        d = oracle(q)
        worst = min(d, key=d.get)
        assert d[worst] >= 0.02, (q, worst, d[worst])


def test_request_straight_line_collides_with_bin(oracle):
    start, goal = _request()
    hits = set()
    for t in np.linspace(0.0, 1.0, 41):
        d = oracle((1 - t) * start + t * goal)
        hits |= {k for k, v in d.items() if v <= 0.0}
    assert hits and all(k[1].startswith("bin") for k in hits), hits


def test_home_state_is_collision_free(oracle):
    root = ET.parse(demo_srdf_path()).getroot()
    (home,) = [s for s in root.iter("group_state") if s.get("name") == "home"]
    values = {j.get("name"): float(j.get("value")) for j in home.iter("joint")}
    d = oracle([values[j] for j in JOINTS])
    assert min(d.values()) >= 0.02


def test_srdf_never_pairs_never_come_close(oracle):
    """Sampled check (the SRDF comment documents the dense grid used to choose the pairs)."""
    never = [tuple(sorted(p)) for p, r in _srdf_pairs().items() if r == "Never"]
    rng = np.random.default_rng(7)
    Q = rng.uniform(oracle.lower, oracle.upper, (1500, 7))
    corners = np.array(
        np.meshgrid(*[[lo, 0.0, hi] for lo, hi in zip(oracle.lower[1::2], oracle.upper[1::2])])
    )
    Qc = np.zeros((27, 7))
    Qc[:, 1::2] = corners.reshape(3, -1).T
    worst = {p: np.inf for p in never}
    for q in np.r_[Q, Qc]:
        d = oracle(q)
        for p in never:
            worst[p] = min(worst[p], d[p])
    assert min(worst.values()) >= 0.05, worst


def test_fieldplan_moveit_loaders_read_demo_scene_and_request():
    from fieldplan.io.moveit import load_motion_request, load_planning_scene
    from fieldplan.robot.urdf import load_robot

    robot = load_robot(demo_urdf_path())
    scene = load_planning_scene(demo_scene_path())
    assert len(scene.names) == 6  # table + bin floor + 4 walls
    req = load_motion_request(demo_request_path(), robot)
    start, goal = _request()
    np.testing.assert_array_equal(req.start, start)
    np.testing.assert_array_equal(req.goal, goal)
    assert req.start_out_of_limits == () and req.goal_out_of_limits == ()
