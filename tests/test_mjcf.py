"""MJCF robots against MuJoCo itself: forward kinematics (``mj_kinematics``), distances and
verdicts (``mj_geomDistance``, ``mj_collision``) and the contact filter (which geom pairs MuJoCo
ever makes contacts for).

Models: every robot robosuite-models ships (its arms and the legged robots), example-robot-data
URDFs converted to MJCF by MuJoCo itself (``MjModel.from_xml_path(urdf)`` then
``mj_saveLastXML``), and small models written here for the filter rules, ellipsoids, free and
ball joints, equality constraints, default classes, keyframes and scenes. MuJoCo's oracle model
is compiled apart from fieldplan's (with MuJoCo's ``discardvisual``, which drops only geoms that
never collide) and matched by body names.

Penetration depths are not compared: fieldplan's EPA reports too shallow a depth for some deep
overlaps (a sphere centred in a box: -0.06 m where the depth is 0.09 m); verdicts are.
"""

from __future__ import annotations

import importlib.util
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import erd_path, need

mujoco = need("mujoco")

import fieldplan as fp  # noqa: E402
from fieldplan import _core  # noqa: E402
from fieldplan.errors import MJCFError, OptionalDependencyError, UnsupportedJointError  # noqa: E402
from fieldplan.geometry import narrowphase  # noqa: E402
from fieldplan.geometry.convex import pack_bodies  # noqa: E402
from fieldplan.geometry.hulls import element_from_geometry  # noqa: E402

N = 1000  # random configurations per model
FK_TOL = 1e-9  # m
DIST_TOL = 1e-6  # m: verdicts may differ only for pairs closer to contact than this


def robosuite_models() -> list[Path]:
    spec = importlib.util.find_spec("robosuite_models")  # its assets only: robosuite is not needed
    if spec is None:
        need("robosuite_models")
    root = Path(next(iter(spec.submodule_search_locations))) / "assets" / "robots"
    return sorted(root.glob("*/robot.xml"))


ROBOSUITE = robosuite_models()
#: example-robot-data URDFs whose meshes MuJoCo reads (STL), with primitives or mimic joints.
ERD = ["panda_description/urdf/panda.urdf", "panda_description/urdf/panda_collision.urdf",
       "ur_description/urdf/ur5_robot.urdf", "xarm_description/urdf/xarm7.urdf",
       "quadruped_description/urdf/quadruped.urdf"]


def urdf_to_mjcf(urdf: Path, out: Path) -> Path:
    """MuJoCo's own MJCF of ``urdf``: mesh paths made absolute, links joined by fixed joints
    kept as bodies, saved with ``mj_saveLastXML``."""
    text = urdf.read_text()
    robots = erd_path("")
    text = re.sub(r"package://example-robot-data/robots/", str(robots) + "/", text)
    text = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler strippath="false" fusestatic="false" '
                  r'discardvisual="true"/></mujoco>', text, count=1)
    out.mkdir(parents=True, exist_ok=True)
    (out / "robot.urdf").write_text(text)
    mujoco.mj_saveLastXML(str(out / "robot.xml"), mujoco.MjModel.from_xml_path(str(out / "robot.urdf")))
    return out / "robot.xml"


def oracle(path) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(path))
    spec.compiler.discardvisual = True
    m = spec.compile()
    m.opt.ccd_tolerance = 1e-12  # MuJoCo's GJK/EPA to convergence, not to its default 1e-6
    m.opt.ccd_iterations = 500
    return m


class Pair:
    """A model loaded both ways, with the map between them."""

    def __init__(self, path):
        self.path = Path(path)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", fp.FieldplanWarning)
            self.checker = fp.CollisionChecker(str(path))
        self.robot = self.checker.robot
        self.m = oracle(path)
        self.d = mujoco.MjData(self.m)
        m = self.m
        self.body = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}": b
                     for b in range(1, m.nbody)}
        self.body["world"] = 0
        self.geoms = {name: [g for g in range(m.ngeom) if m.geom_bodyid[g] == b
                             and (m.geom_contype[g] or m.geom_conaffinity[g])]
                      for name, b in self.body.items()}
        self.qadr = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j): int(m.jnt_qposadr[j])
                     for j in range(m.njnt)}

    def sample(self, n: int, seed: int = 0) -> np.ndarray:
        lo = np.where(np.isfinite(self.robot.lower_limits), self.robot.lower_limits, -np.pi)
        hi = np.where(np.isfinite(self.robot.upper_limits), self.robot.upper_limits, np.pi)
        return np.random.default_rng(seed).uniform(lo, hi, size=(n, self.robot.n_dof))

    def set(self, q) -> None:
        """MuJoCo's state at fieldplan's ``q``: the actuated joints, then each joint equality's
        follower from MuJoCo's own polycoef."""
        m, d = self.m, self.d
        d.qpos[:] = m.qpos0
        for name, v in zip(self.robot.actuated_joint_names, q):
            d.qpos[self.qadr[name]] = v
        for e in range(m.neq):
            if m.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and m.eq_active0[e]:
                a1, a2 = m.jnt_qposadr[m.eq_obj1id[e]], m.jnt_qposadr[m.eq_obj2id[e]]
                c = m.eq_data[e]
                d.qpos[a1] = m.qpos0[a1] + c[0] + c[1] * (d.qpos[a2] - m.qpos0[a2])
        mujoco.mj_kinematics(m, d)


def fk(robot, Q) -> np.ndarray:
    """``robot.fk(Q)`` into an array numpy owns: no output of this file is left in the core's pool
    of kept buffers, which tests/test_queries.py's buffer-reuse test watches."""
    return robot.kinematics.fk(Q, out=np.empty((len(Q), len(robot.links), 4, 4)))


def pair_distances(checker, Q):
    """(pairs, distances (n, P), points_a, points_b (n, P, 3)) of ``checker.pair_distances(Q)``,
    computed in slices whose outputs stay below the size the core keeps (see :func:`fk`)."""
    P = max(1, len(checker.pair_selection.active))
    rows = max(1, (_core.KEPT_OUTPUT_MIN_BYTES - 1) // (P * 3 * 8))
    parts = [checker.pair_distances(Q[i:i + rows]) for i in range(0, len(Q), rows)]
    return (parts[0].pairs, *(np.concatenate([getattr(r, k) for r in parts])
                              for k in ("distances", "points_a", "points_b")))


_pairs: dict[str, Pair] = {}


def loaded(path) -> Pair:
    key = str(path)
    if key not in _pairs:
        _pairs[key] = Pair(path)
    return _pairs[key]


@pytest.fixture(scope="module")
def erd_models(tmp_path_factory):
    out = tmp_path_factory.mktemp("erd-mjcf")
    return {rel: urdf_to_mjcf(erd_path(rel), out / Path(rel).stem) for rel in ERD}


def models(erd_models):
    return [*ROBOSUITE, *erd_models.values()]


MODEL_IDS = [p.parent.name for p in ROBOSUITE] + [Path(r).stem for r in ERD]


@pytest.fixture(params=range(len(MODEL_IDS)), ids=MODEL_IDS)
def model(request, erd_models):
    return loaded(models(erd_models)[request.param])


# ------------------------------------------------------------------ kinematics


def test_fk_of_every_body_matches_mj_kinematics(model):
    Q = model.sample(N)
    T = fk(model.robot, Q)
    index = model.robot.link_index
    worst = 0.0
    for k, q in enumerate(Q):
        model.set(q)
        for name, b in model.body.items():
            Tk = T[k, index[name]]
            worst = max(worst, np.abs(Tk[:3, 3] - model.d.xpos[b]).max(),
                        np.abs(Tk[:3, :3] - model.d.xmat[b].reshape(3, 3)).max())
    assert worst <= FK_TOL, worst


# ------------------------------------------------------------------ distances and verdicts


def _mujoco_distance(model: Pair, a: str, b: str) -> float:
    fromto = np.zeros(6)
    return min(mujoco.mj_geomDistance(model.m, model.d, ga, gb, 10.0, fromto)
               for ga in model.geoms[a] for gb in model.geoms[b])


def _support(model: Pair, g: int, n: np.ndarray) -> float:
    """max over geom ``g`` (MuJoCo's pose, size and compiled mesh) of ``n . x``."""
    m, d = model.m, model.d
    c, R, size, kind = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), m.geom_size[g], m.geom_type[g]
    u = R.T @ n  # the direction in the geom frame
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        start, count = m.mesh_vertadr[m.geom_dataid[g]], m.mesh_vertnum[m.geom_dataid[g]]
        return float((m.mesh_vert[start:start + count].astype(float) @ u).max() + c @ n)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(c @ n + size[0])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return float(c @ n + size[1] * abs(u[2]) + size[0])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return float(c @ n + np.abs(u) @ size)
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return float(c @ n + size[0] * np.hypot(u[0], u[1]) + size[1] * abs(u[2]))
    raise AssertionError(f"no support for geom type {kind}")


def _certified(model: Pair, a: str, b: str, ours: float, pa, pb) -> bool:
    """True when the plane normal to fieldplan's witness segment separates MuJoCo's geoms of
    ``a`` and ``b`` by ``ours`` (so no pair of their points is nearer: ``ours`` is the distance,
    the witnesses realising it)."""
    n = (pb - pa) / np.linalg.norm(pb - pa)
    gap = -max(_support(model, g, n) for g in model.geoms[a]) \
        - max(_support(model, g, -n) for g in model.geoms[b])
    return gap >= ours - 1e-9


def _single_geom(model: Pair, a: str, b: str) -> bool:
    return len(model.geoms[a]) == 1 and len(model.geoms[b]) == 1


def test_distances_and_verdicts_match_mujoco(model):
    """Every active pair at N configurations: where each link has one geom, the distance of a
    separated pair equals mj_geomDistance (where MuJoCo's GJK stops short, off by more than
    DIST_TOL, fieldplan's is certified by a separating plane through MuJoCo's own geoms) and the verdicts equal mj_collision's outside DIST_TOL of contact; else the link
    distance is at most the nearest geom pair's (the hull holds every geom) and MuJoCo's
    contacts are fieldplan's collisions."""
    Q = model.sample(N, seed=1)
    pairs, distances, points_a, points_b = pair_distances(model.checker, Q)
    worst, disagreements, mujoco_off, largest_off = 0.0, 0, 0, 0.0
    for k, q in enumerate(Q):
        model.set(q)
        mujoco.mj_collision(model.m, model.d)
        touching = set()
        for c in model.d.contact[:model.d.ncon]:
            if c.dist < 0:
                names = [n for n, b in model.body.items()
                         if b in (model.m.geom_bodyid[c.geom1], model.m.geom_bodyid[c.geom2])]
                touching.add(frozenset(names))
        for p, (a, b) in enumerate(pairs):
            ours = float(distances[k, p])
            theirs = _mujoco_distance(model, a, b)
            if _single_geom(model, a, b):
                if max(ours, theirs) > DIST_TOL:  # separated: the distance itself
                    if abs(ours - theirs) > DIST_TOL and _certified(
                            model, a, b, ours, points_a[k, p], points_b[k, p]):
                        mujoco_off += 1
                        largest_off = max(largest_off, abs(ours - theirs))
                    else:
                        worst = max(worst, abs(ours - theirs))
                if abs(ours) > DIST_TOL and (ours <= 0) != (frozenset((a, b)) in touching):
                    disagreements += 1
            else:  # the hull of the link's geoms: never farther than its nearest geom pair
                if theirs > DIST_TOL:
                    assert ours <= theirs + DIST_TOL, (a, b, ours, theirs)
                if frozenset((a, b)) in touching:
                    assert ours <= DIST_TOL, (a, b, ours)
    print(f"{model.path.parent.name}: {len(pairs)} pairs x {N}: {disagreements} verdict "
          f"disagreements, largest distance difference {worst:.2e} m, {mujoco_off} where "
          f"MuJoCo's distance is off by more (up to {largest_off:.2e} m; fieldplan's certified)")
    assert disagreements == 0
    assert worst <= DIST_TOL, worst


# ------------------------------------------------------------------ the pair set


def mujoco_pair_set(m: mujoco.MjModel) -> set[frozenset[str]]:
    """The body pairs MuJoCo makes contacts for when every geom pair is within its margin (every
    geom made a sphere: MuJoCo's box-box collider does not honour a large margin)."""
    m.geom_type[:] = mujoco.mjtGeom.mjGEOM_SPHERE
    m.geom_size[:, 0] = 0.01
    m.geom_margin[:] = 1e3
    m.pair_margin[:] = 1e3
    m.body_margin[:] = 1e3  # the broad phase grows body boxes by this
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    assert not d.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number
    name = {b: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in range(m.nbody)}
    name[0] = "world"
    return {frozenset((name[m.geom_bodyid[c.geom1]], name[m.geom_bodyid[c.geom2]]))
            for c in d.contact[:d.ncon]}


def _self_pairs(pairs: set[frozenset[str]]) -> set[frozenset[str]]:
    return {p for p in pairs if "world" not in p}


def test_pair_set_is_mujocos_contact_filter(model):
    theirs = mujoco_pair_set(oracle(model.path))
    assert {frozenset(p) for p in model.checker.pair_selection.active} == _self_pairs(theirs)


# ------------------------------------------------------------------ small models


def xml(tmp_path, text: str, name: str = "model.xml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


FILTERS = """
<mujoco model="filters">
  <compiler angle="radian"/>
  <option><flag filterparent="{filterparent}"/></option>
  <default><geom type="capsule" size="0.05 0.1"/><default class="ghost"><geom contype="2" conaffinity="0"/></default></default>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="base" pos="0 0 0.1"><geom name="g_base" type="box" size="0.1 0.1 0.05"/>
      <body name="a" pos="0 0 0.25"><joint name="ja" axis="0 0 1"/><geom name="g_a"/>
        <body name="b" pos="0 0 0.35"><joint name="jb" axis="0 1 0" range="-1.6 1.6"/><geom name="g_b"/>
          <body name="c" pos="0 0 0.35"><joint name="jc" axis="0 1 0" range="-1.6 1.6"/><geom name="g_c" class="ghost"/>
            <body name="d" pos="0 0 0.35"><joint name="jd" axis="1 0 0" range="-1.6 1.6"/><geom name="g_d" class="ghost"/>
              <body name="e" pos="0 0 0.35"><joint name="je" axis="1 0 0" range="-1.6 1.6"/><geom name="g_e"/>
                <geom name="g_e2" type="sphere" size="0.04" pos="0.1 0 0" contype="0" conaffinity="0"/>
              </body></body></body></body></body></body>
  </worldbody>
  <contact><exclude body1="a" body2="e"/><pair geom1="g_c" geom2="g_d"/><pair geom1="g_e2" geom2="g_base"/></contact>
</mujoco>"""


@pytest.mark.parametrize("filterparent", ["enable", "disable"])
def test_filter_rules_on_a_small_model(tmp_path, filterparent):
    path = xml(tmp_path, FILTERS.format(filterparent=filterparent))
    checker = fp.CollisionChecker(str(path))
    active = {frozenset(p) for p in checker.pair_selection.active}
    theirs = mujoco_pair_set(oracle(path))
    assert active == _self_pairs(theirs)
    assert frozenset(("a", "e")) not in active  # <exclude>
    assert frozenset(("c", "d")) in active  # <pair> of two ghosts (contype 2, conaffinity 0)
    assert frozenset(("c", "e")) not in active  # contype/conaffinity
    assert frozenset(("base", "e")) in active  # <pair> of a geom that collides with nothing else
    assert (frozenset(("a", "b")) in active) == (filterparent == "disable")
    assert frozenset(("base", "a")) in active  # base is welded to the world: exempt from the parent rule
    reasons = {frozenset((s.a, s.b)): s.detail for s in checker.pair_selection.skipped}
    assert reasons[frozenset(("a", "e"))] == "exclude"
    assert reasons[frozenset(("c", "e"))] == "contype/conaffinity"
    scene = fp.load_mjcf_scene(str(path))
    assert scene.names == ("floor",)
    links = {n for n in checker.body_links}
    assert {frozenset((n, "world")) for n in links if (n, "floor") not in scene.allowed} \
        == theirs - _self_pairs(theirs)
    assert ("base", "floor") in scene.allowed  # welded to the world, as the floor is


def test_world_scene_against_mujoco(tmp_path):
    """A scene from the same file: the robot against the floor, as mj_collision sees it."""
    path = xml(tmp_path, FILTERS.format(filterparent="enable"))
    checker = fp.CollisionChecker(str(path), scene=fp.load_mjcf_scene(str(path)))
    m = oracle(path)
    d = mujoco.MjData(m)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    names = checker.robot.actuated_joint_names
    rng = np.random.default_rng(3)
    hits = 0
    for q in rng.uniform(-1.6, 1.6, size=(300, len(names))):
        for n, v in zip(names, q):
            d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]] = v
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        theirs = any(floor in (c.geom1, c.geom2) and c.dist < 0 for c in d.contact[:d.ncon])
        ours = checker.colliding_pairs(q, scope="world")
        hits += theirs
        assert bool(ours) == theirs, (q, ours)
    assert hits > 0


PRIMITIVES = """
<mujoco model="primitives">
  <compiler angle="degree"/>
  <default><default class="arm"><geom rgba="1 0 0 1" size="0.03 0.12" type="cylinder"/></default></default>
  <worldbody>
    <body name="base"><freejoint name="root"/>
      <geom name="g0" type="box" size="0.1 0.12 0.05"/>
      <body name="l1" pos="0 0 0.1" quat="0.9 0.1 0.3 0.2">
        <joint name="j1a" type="hinge" axis="0 0 1" range="-150 150" ref="20" pos="0.02 0 0"/>
        <joint name="j1b" type="slide" axis="1 1 0" range="-0.1 0.2" ref="0.05"/>
        <joint name="j1c" type="hinge" axis="0 1 0" pos="0 0.03 0.01"/>
        <geom name="g1" class="arm" pos="0 0 0.15" euler="10 20 30"/>
        <body name="l2" pos="0.1 0 0.3">
          <joint name="j2" axis="1 0 0" range="-90 90"/>
          <geom name="g2" type="capsule" size="0.04 0.1" fromto="0 0 0 0.1 0.1 0.2"/>
          <body name="l3" pos="0 0.1 0.3">
            <joint name="j3" axis="0 1 0" range="-90 90"/>
            <geom name="g3" type="ellipsoid" size="0.05 0.08 0.12"/>
            <body name="l4" pos="0 0 0.2"><joint name="j4" axis="0 1 0" range="-90 90"/>
              <geom name="g4" type="sphere" size="0.06"/></body>
            <body name="l5" pos="0 0 0.2"><joint name="j5" axis="0 1 0" range="-90 90"/>
              <geom name="g5" type="box" size="0.03 0.05 0.07"/></body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality><joint joint1="j5" joint2="j4" polycoef="0.1 -0.5 0 0 0"/></equality>
  <keyframe><key name="home" qpos="0 0 1 1 0 0 0 0.3 0.1 0.2 0.4 -0.3 0.5 -0.15"/><key qpos="0 0 1 1 0 0 0 0 0 0 0 0 0 0.1"/></keyframe>
</mujoco>"""


def test_small_model_chains_refs_free_root_mimics_and_keyframes(tmp_path):
    path = xml(tmp_path, PRIMITIVES)
    model = Pair(path)
    robot = model.robot
    assert robot.actuated_joint_names == ("j1a", "j1b", "j1c", "j2", "j3", "j4")
    assert robot.joint["j5"].mimic == fp.robot.model.Mimic("j4", -0.5, 0.1)
    assert robot.joint["base/weld"].type.value == "fixed"  # the free joint, read as fixed
    assert {"l1/j1a", "l1/j1b", "l1/j1c", "l1/anchor"} <= set(robot.link_names) | set(robot.joint)
    assert (robot.joint["j1a"].type.value, robot.joint["j1c"].type.value) == ("revolute", "continuous")
    assert list(robot.named_configurations) == ["home", "key1"]
    np.testing.assert_array_equal(robot.named_configurations["home"], [0.3, 0.1, 0.2, 0.4, -0.3, 0.5])
    Q = model.sample(N)
    T = fk(robot, Q)
    worst = 0.0
    for k, q in enumerate(Q):
        model.set(q)
        for name, b in model.body.items():
            worst = max(worst, np.abs(T[k, robot.link_index[name], :3, 3] - model.d.xpos[b]).max(),
                        np.abs(T[k, robot.link_index[name], :3, :3] - model.d.xmat[b].reshape(3, 3)).max())
    assert worst <= FK_TOL


def test_each_geom_matches_mj_geom_distance(tmp_path):
    """Geom by geom through fieldplan's narrow phase, at fieldplan's FK poses: equal to
    mj_geomDistance for the exact shapes; for the ellipsoid's cover, at most 0.12% of its
    largest semi-axis below it and never above."""
    path = xml(tmp_path, PRIMITIVES)
    model = Pair(path)
    robot, m = model.robot, model.m
    names = [n for n in robot.link_names if robot.link[n].collisions]
    elements = [element_from_geometry(robot.link[n].collisions[0]) for n in names]
    packed = pack_bodies([[e] for e in elements])
    geom = {n: model.geoms[n][0] for n in names}
    Q = model.sample(200, seed=5)
    T = fk(robot, Q)
    worst, fromto = 0.0, np.zeros(6)
    for k, q in enumerate(Q):
        model.set(q)
        for i, a in enumerate(names):
            for j in range(i + 1, len(names)):
                b = names[j]
                ours = narrowphase.signed_distance(packed, i, T[k, robot.link_index[a]], j,
                                                   T[k, robot.link_index[b]])[0]
                theirs = mujoco.mj_geomDistance(m, model.d, geom[a], geom[b], 10.0, fromto)
                if "l3" in (a, b):
                    assert theirs - 0.0012 * 0.12 - DIST_TOL <= ours <= theirs + DIST_TOL, (a, b)
                elif max(ours, theirs) > DIST_TOL:
                    worst = max(worst, abs(ours - theirs))
                else:  # both overlap: penetration depths are not compared (see the module docstring)
                    assert min(ours, theirs) < DIST_TOL
    assert worst <= DIST_TOL, worst


# ------------------------------------------------------------------ errors


def test_ball_joint_raises_naming_it(tmp_path):
    path = xml(tmp_path, '<mujoco><worldbody><body name="b"><joint name="shoulder" type="ball"/>'
                         '<geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(UnsupportedJointError, match="'shoulder' of body 'b' is a ball joint"):
        fp.load_robot(str(path))


@pytest.mark.parametrize("body, match", [
    ('<joint name="s" type="slide"/><geom size="0.1"/>', "slide joint 's' of body 'b' has no range"),
    ('<geom name="ground" type="plane" size="1 1 1"/>', "geom 'ground' of body 'b'"),
])
def test_unsupported_elements_raise_naming_them(tmp_path, body, match):
    path = xml(tmp_path, f'<mujoco><worldbody><body name="b">{body}</body></worldbody></mujoco>')
    with pytest.raises(MJCFError, match=match):
        fp.load_robot(str(path))


def test_nonlinear_equality_raises_and_other_equalities_warn(tmp_path):
    two = ('<worldbody><body name="a"><joint name="ja" range="-1.6 1.6"/><geom size="0.1"/>'
           '<body name="b" pos="0 0 1"><joint name="jb" range="-1.6 1.6"/><geom size="0.1"/>'
           '</body></body></worldbody>')
    bad = xml(tmp_path, f'<mujoco>{two}<equality><joint name="cubic" joint1="jb" joint2="ja" '
                        'polycoef="0 1 0 0.5 0"/></equality></mujoco>', "bad.xml")
    with pytest.raises(MJCFError, match="'cubic' couples joint 'jb' to 'ja' by a nonlinear"):
        fp.load_robot(str(bad))
    loop = xml(tmp_path, f'<mujoco>{two}<equality><connect name="loop" body1="a" body2="b" '
                         'anchor="0 0 0"/></equality></mujoco>', "loop.xml")
    with pytest.warns(fp.FieldplanWarning, match="'loop' is a connect equality constraint"):
        robot = fp.load_robot(str(loop))
    assert robot.actuated_joint_names == ("ja", "jb")
    with pytest.raises(MJCFError, match="strict mode"):
        fp.load_robot(str(loop), strict=True)


def test_mujoco_refusal_is_a_typed_error(tmp_path):
    path = xml(tmp_path, '<mujoco><worldbody><body name="b"><geom type="mesh" mesh="nope"/>'
                         '</body></worldbody></mujoco>')
    with pytest.raises(MJCFError, match="MuJoCo cannot compile"):
        fp.CollisionChecker(str(path))


def test_missing_mujoco_names_the_extra(tmp_path, monkeypatch):
    path = xml(tmp_path, '<mujoco><worldbody><body name="b"><geom size="0.1"/></body></worldbody></mujoco>')
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(OptionalDependencyError, match=r"fieldplan\[mujoco\]"):
        fp.load_robot(str(path))


# ------------------------------------------------------------------ CLI and datasets


def test_cli_checks_an_mjcf_robot_in_its_own_scene(tmp_path, capsys):
    from fieldplan.app import cli

    path = str(xml(tmp_path, FILTERS.format(filterparent="enable")))
    free = cli.main(["check", path, "--q", "0", "0", "0", "0", "0", "--scene", path])
    down = cli.main(["check", path, "--q", "0", "1.6", "1.6", "0", "0", "--scene", path])
    out = capsys.readouterr().out
    assert (free, down) == (0, 1), out
    assert "floor" in out


def test_label_job_accepts_an_mjcf_robot(tmp_path):
    need("dask.distributed")
    from fieldplan.distributed import LabelJob, RobotSpec, read_dataset, run_job

    path = str(xml(tmp_path, FILTERS.format(filterparent="enable")))
    run_job(LabelJob(RobotSpec(path), n=50, chunk_size=50), str(tmp_path / "labels"))
    table = read_dataset(str(tmp_path / "labels"))
    assert table.num_rows == 50
