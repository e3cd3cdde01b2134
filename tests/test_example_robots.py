"""Every URDF of example-robot-data loads with its SRDF, or raises naming a real defect of the file;
on a dozen of them (quadrupeds, humanoids, two-armed robots, a hand) coal agrees with fieldplan."""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from conftest import need

from fieldplan.collision import CollisionChecker
from fieldplan.collision.checker import CONTACT_TOL
from fieldplan.errors import FieldplanWarning, MeshNotFoundError, URDFValidationError
from fieldplan.geometry.convex import ElementKind
from fieldplan.geometry.hulls import robot_geometry
from fieldplan.robot.example_robots import DISTRIBUTION, robots_dir

ROOT = robots_dir()
URDFS = sorted(str(p.relative_to(ROOT)) for p in ROOT.rglob("*.urdf")) if ROOT else []

#: URDF stem -> stem of the SRDF example-robot-data pairs it with, where the names differ.
SRDF_STEM = {
    "alexander_v1.lowerBodyOnly": "alexander",
    "baxter": "baxter_manipulation",
    "hyq_no_sensors": "hyq",
    "icub_reduced": "icub",
    "panda_collision": "panda",
    "romeo_laas_small": "romeo_small",
    "solo12": "solo",
    "ur5_robot": "ur5",
    **{f"talos_{v}": "talos" for v in (
        "full_v2", "full_v2_box", "left_arm", "reduced", "reduced_box", "reduced_corrected")},
}

#: Files that cannot load, each with the error it raises and the defect of the file behind it.
DEFECTS = {
    "ur_description/urdf/ur3.urdf": (
        URDFValidationError,
        r"robot has no <link>",
        "an xacro stub: an unnamed <robot> holding only a comment, no link or joint",
    ),
}

#: Files that load only with an opt-in, each with the default's error, the option and the defect.
OPT_IN = {
    "romeo_description/urdf/romeo_laas_small.urdf": (
        MeshNotFoundError,
        r"(?s)link 'torso'.*file:///usr/Romeo/naoqi-sdk.*Torso\.mesh.*missing_meshes='fallback'",
        {"missing_meshes": "fallback"},
        "links such as 'torso' have only visual geometry, an Ogre .mesh file at an absolute "
        "path of a NAOqi SDK install (/usr/Romeo/...) that the package does not ship",
    ),
}

#: Files that load with a warning naming what was assumed.
ASSUMED = {
    "alex_description/urdf/alex_psyonic_hands.urdf": (
        r"joint 'Left_index_q2': mimic leader 'index_q1' does not exist; assumed 'Left_index_q1'",
        "the finger joints are named Left_index_q1, Right_index_q1, ... but every <mimic> "
        "names the unprefixed joint (index_q1), which the file does not have",
    ),
}


def srdf_of(urdf: Path) -> Path | None:
    """The SRDF that example-robot-data pairs with ``urdf`` (None when it has none)."""
    path = urdf.parents[1] / "srdf" / f"{SRDF_STEM.get(urdf.stem, urdf.stem)}.srdf"
    return path if path.is_file() else None


def needs_erd():
    if ROOT is None:
        pytest.skip(f"the {DISTRIBUTION!r} package is not installed (pip install 'fieldplan[test]')")


def test_the_package_ships_the_urdfs_this_test_knows():
    needs_erd()
    assert len(URDFS) >= 45
    assert set(DEFECTS) <= set(URDFS), sorted(set(DEFECTS) - set(URDFS))
    srdfs = {srdf_of(ROOT / u) for u in URDFS} - {None}
    assert len(srdfs) >= 30  # every stem in SRDF_STEM names a file that exists
    assert all(srdf_of(ROOT / u) is not None for u in URDFS if Path(u).stem in SRDF_STEM)


@pytest.mark.parametrize("rel", URDFS or ["(example-robot-data not installed)"])
def test_example_robot_loads_with_its_srdf_or_names_its_defect(rel):
    needs_erd()
    urdf = ROOT / rel
    srdf = srdf_of(urdf)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if rel in DEFECTS:
            error, message, _why = DEFECTS[rel]
            with pytest.raises(error, match=message):
                CollisionChecker(urdf, srdf=srdf)
            return
        options = {}
        if rel in OPT_IN:
            error, message, options, _why = OPT_IN[rel]
            with pytest.raises(error, match=message):
                CollisionChecker(urdf, srdf=srdf)
        # Mesh contents are read below; packing their support tables is left to the coal test.
        checker = CollisionChecker(urdf, srdf=srdf, load_meshes=False, **options)
        geometry = robot_geometry(checker.robot)  # reads every collision (or fallback visual) mesh
    assert all(issubclass(w.category, FieldplanWarning) for w in caught), [str(w.message) for w in caught]
    robot = checker.robot
    if rel in ASSUMED:
        messages = [str(w.message) for w in caught]
        assert any(re.search(ASSUMED[rel][0], m) for m in messages), messages[:5]
        assert robot.joint[ASSUMED[rel][0].split("'")[1]].mimic is not None
    assert checker.pair_selection.active == checker.pairs("self")
    assert {g.link for g in geometry.values() if g.has_geometry} >= set(checker.body_links)
    if srdf is None:
        return
    # Every <disable_collisions> entry is either kept (both links exist) or reported as skipped.
    entries = len(ElementTree.parse(srdf).getroot().findall("disable_collisions"))  # stdlib parser
    skipped = [m for m in checker.srdf.mismatches if m.endswith("entry skipped")]
    assert len(checker.srdf.disabled_pairs) + len(skipped) == entries
    links = set(robot.link_names)
    assert all({p.link1, p.link2} <= links for p in checker.srdf.disabled_pairs)
    reported = {str(w.message) for w in caught}
    assert set(checker.srdf.mismatches) <= reported


# --------------------------------------------------------------------------- against coal

#: Robots checked against coal with their meshes and SRDF: name (kind) -> URDF.
COAL_ROBOTS = {
    "a1 (quadruped)": "a1_description/urdf/a1.urdf",
    "go1 (quadruped)": "go1_description/urdf/go1.urdf",
    "anymal (quadruped)": "anymal_b_simple_description/robots/anymal.urdf",
    "hyq (quadruped)": "hyq_description/robots/hyq_no_sensors.urdf",
    "solo12 (quadruped)": "solo_description/robots/solo12.urdf",
    "icub (humanoid)": "icub_description/robots/icub.urdf",
    "romeo (humanoid)": "romeo_description/urdf/romeo_small.urdf",
    "talos (humanoid, two arms)": "talos_data/robots/talos_reduced_box.urdf",
    "baxter (two arms)": "baxter_description/urdf/baxter.urdf",
    "pr2 (two arms, mobile base)": "pr2_description/urdf/pr2.urdf",
    "allegro (hand)": "allegro_hand_description/urdf/allegro_right_hand.urdf",
    "kinova (arm)": "kinova_description/robots/kinova.urdf",
    "finger_edu (finger)": "finger_edu_description/robots/finger_edu.urdf",
}
N_CONFIGS = 300
NEAR_CONTACT = 1e-6  # [m] verdicts may differ only this close to contact
DIST_TOL = 1e-6  # [m]


def sphere_distance(centre, radius, el, T_world_el):
    """Closed-form signed distance [m] from a sphere to a sphere, box or cylinder element (None otherwise)."""
    c = np.linalg.inv(T_world_el) @ np.r_[centre, 1.0]
    p = el.params
    if el.kind is ElementKind.SPHERE:
        return float(np.linalg.norm(c[:3]) - p[0] - radius)
    if el.kind is ElementKind.BOX:
        outside = np.maximum(np.abs(c[:3]) - p, 0.0)
        inside = np.min(p - np.abs(c[:3]))
        return float(np.linalg.norm(outside) if outside.any() else -inside) - radius
    if el.kind is ElementKind.CYLINDER:
        rho, z = np.hypot(c[0], c[1]), abs(c[2])
        if rho <= p[0] and z <= p[1]:
            return float(-min(p[0] - rho, p[1] - z)) - radius
        return float(np.hypot(max(rho - p[0], 0.0), max(z - p[1], 0.0))) - radius
    return None


def closed_form(checker, q, a: str, b: str):
    """Signed distance of links ``a``, ``b`` at ``q`` when one is a single sphere (else None)."""
    ga, gb = checker._geometry[a].elements, checker._geometry[b].elements
    if len(ga) != 1 or len(gb) != 1:
        return None
    T = checker.robot.fk(q)
    Ta = T[checker.robot.link_index[a]] @ ga[0].T_body_elem
    Tb = T[checker.robot.link_index[b]] @ gb[0].T_body_elem
    if ga[0].kind is not ElementKind.SPHERE:
        (ga, Ta), (gb, Tb) = (gb, Tb), (ga, Ta)
    if ga[0].kind is not ElementKind.SPHERE:
        return None
    return sphere_distance(Ta[:3, 3], ga[0].params[0], gb[0], Tb)


@pytest.mark.parametrize("name", sorted(COAL_ROBOTS))
def test_self_collision_matches_coal(name):
    """Per pair and configuration: the same distance as coal where coal is exact.

    Where coal is not, fieldplan is held to what is known: coal's EPA depth between
    round primitives is not exact (fieldplan is compared with the closed form for
    sphere pairs there), and coal's hull of a sampled compound body lies inside
    the true body, so its distance is an upper bound.
    """
    needs_erd()
    need("coal")
    need("pinocchio")
    from fieldplan.app.peers import CoalPeer

    urdf = ROOT / COAL_ROBOTS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FieldplanWarning)  # the load test above looks at them
        checker = CollisionChecker(urdf, srdf=srdf_of(urdf))
    peer = CoalPeer(checker, gjk_tolerance=1e-10, epa_tolerance=1e-7)
    assert peer.pairs == checker.pairs() and len(peer.pairs) >= 1
    lo = np.maximum(checker.robot.lower_limits, -np.pi)
    hi = np.minimum(checker.robot.upper_limits, np.pi)
    Q = np.random.default_rng(3).uniform(lo, hi, (N_CONFIGS, checker.robot.n_dof))
    ours = checker.pair_distances(Q).distances  # (N, P)
    coal = np.array([peer.pair_distances(peer.configuration(q)) for q in Q])

    def polytope(body: str) -> bool:
        return all(e.kind in (ElementKind.POINTS, ElementKind.BOX) for e in checker._geometry[body].elements)

    sampled = np.array([a in peer.sampled_bodies or b in peer.sampled_bodies for a, b in peer.pairs])
    depth_exact = np.array([polytope(a) and polytope(b) for a, b in peer.pairs])
    exact = ~sampled & ((coal >= 0) | depth_exact)
    assert np.max(np.abs(ours - coal)[exact], initial=0.0) < DIST_TOL
    assert np.all(ours[:, sampled] <= coal[:, sampled] + DIST_TOL)
    rest = ~sampled & ~exact
    for i, j in np.argwhere(rest):
        known = closed_form(checker, Q[i], *peer.pairs[j])
        if known is not None:
            assert abs(ours[i, j] - known) < DIST_TOL, (peer.pairs[j], ours[i, j], known, coal[i, j])
    # Verdicts: a configuration collides iff some pair does, as coal says away from contact.
    hit = checker.check_batch(Q)
    assert np.array_equal(hit, (ours <= checker.padding + CONTACT_TOL).any(axis=1))
    coal_hit = np.array([peer.in_collision(peer.configuration(q)) for q in Q])
    near = (np.abs(coal) < NEAR_CONTACT).any(axis=1)
    if not sampled.any():
        assert not np.any((hit != coal_hit) & ~near)
    assert not np.any(coal_hit & ~hit)  # coal's bodies are never larger than ours
    assert exact[:, ~sampled].mean() > 0.9  # the pairs coal holds exactly are nearly all compared


def test_cli_loads_a_robot_with_missing_meshes_only_when_asked(capsys):
    from fieldplan.app import cli

    needs_erd()
    urdf = str(ROOT / "romeo_description/urdf/romeo_laas_small.urdf")
    assert cli.main(["info", urdf]) == 2
    assert "missing_meshes='fallback'" in capsys.readouterr().err
    assert cli.main(["info", urdf, "--missing-meshes", "fallback"]) == 0
    out, err = capsys.readouterr()
    assert "romeo" in out
    assert "fieldplan: warning: link 'torso' <visual> #0: cannot resolve mesh" in err
    assert "element dropped (missing_meshes='fallback')" in err
