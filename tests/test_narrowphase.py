"""The native narrow phase (supports, support tables, GJK/EPA) against closed forms, brute force and coal."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import need
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from fieldplan import _core
from fieldplan.errors import FieldplanError, ParameterError, ShapeError
from fieldplan.geometry import narrowphase as K
from fieldplan.geometry.convex import (
    CUBE_GRID,
    N_DIRECTIONS,
    ElementKind,
    PackedBodies,
    pack_bodies,
)
from fieldplan.geometry.convex import ConvexElement as CE

coal = need("coal")


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def pose(rng, spread=1.0):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-spread, spread, 3)
    return T


def translation(x, y=0.0, z=0.0):
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def coal_tf(T):
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def coal_convex(points):
    v = coal.StdVec_Vec3s()
    for p in np.asarray(points, float):
        v.append(p)
    return coal.Convex.convexHull(v, False, "")


def random_shape(rng, kind):
    """(ConvexElement in its own frame, coal geometry, element-frame offset T_body_elem)."""
    if kind == "box":
        size = rng.uniform(0.05, 0.6, 3)
        return CE.box(size), coal.Box(*size)
    if kind == "sphere":
        r = rng.uniform(0.05, 0.4)
        return CE.sphere(r), coal.Sphere(r)
    if kind == "cylinder":
        r, L = rng.uniform(0.05, 0.3), rng.uniform(0.05, 0.8)
        return CE.cylinder(r, L), coal.Cylinder(r, L)
    if kind == "capsule":
        r, L = rng.uniform(0.05, 0.3), rng.uniform(0.05, 0.8)
        return CE.capsule(r, L), coal.Capsule(r, L)
    n = int(rng.integers(8, 120))
    pts = rng.normal(size=(n, 3)) * rng.uniform(0.05, 0.4, 3)
    hull = ConvexHull(pts)
    return CE.points(pts), coal_convex(pts[hull.vertices])


KINDS = ["box", "sphere", "cylinder", "capsule", "points"]


def with_pose(el, T):
    return CE(el.kind, T, el.params, el.vertices)


def coal_signed(gA, TA, gB, TB, tol=1e-12):
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    req.gjk_tolerance = tol
    req.epa_tolerance = tol
    req.gjk_max_iterations = 1000
    req.epa_max_iterations = 10000
    res = coal.DistanceResult()
    d = coal.distance(gA, coal_tf(TA), gB, coal_tf(TB), req, res)
    return d, res.getNearestPoint1().copy(), res.getNearestPoint2().copy()


def _as_ellipsoid(g):
    if isinstance(g, coal.Sphere):
        return coal.Ellipsoid(g.radius, g.radius, g.radius)
    return g


def coal_penetration(gA, TA, gB, TB):
    """coal's GJK/EPA signed distance for overlapping shapes.

    Oracle notes (coal 3.0.3): its closed-form sphere-cylinder routine
    misreports penetration depth, and its EPA is unreliable below ~1e-7
    tolerance (it returns depths larger than the true one, or -DBL_MAX). So
    spheres are passed as equivalent ellipsoids (forcing GJK/EPA) with EPA
    tolerance 1e-7; agreement is then ~1e-7.
    """
    return coal_signed(_as_ellipsoid(gA), TA, _as_ellipsoid(gB), TB, tol=1e-7)[0]


def coal_collide(gA, TA, gB, TB):
    req = coal.CollisionRequest()
    res = coal.CollisionResult()
    return coal.collide(gA, coal_tf(TA), gB, coal_tf(TB), req, res) > 0


def point_to_shape(p, g, T):
    """Signed distance of point p to coal shape g at pose T."""
    return coal_signed(coal.Ellipsoid(1e-9, 1e-9, 1e-9), translation(*p), _as_ellipsoid(g), T, 1e-8)[0]


def random_pair(rng, ka, kb, regime):
    """Shapes with element offsets and body poses; regime picks the separation."""
    ea, ga = random_shape(rng, ka)
    eb, gb = random_shape(rng, kb)
    Ea, Eb = pose(rng, 0.2), pose(rng, 0.2)  # T_body_elem
    TA = pose(rng, 0.5)
    TB = pose(rng, 0.5)
    scale = {"far": 2.0, "near": 1.0, "deep": 0.3}[regime]
    TB[:3, 3] = TA[:3, 3] + scale * rng.uniform(-0.5, 0.5, 3)
    pb = pack_bodies([[with_pose(ea, Ea)], [with_pose(eb, Eb)]])
    return pb, ga, gb, TA, TB, TA @ Ea, TB @ Eb


# ---------------------------------------------------------------------------
# closed forms
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("dist", [1.3, 0.8, 0.5, 0.2, 0.0, 1e-3])
def test_sphere_sphere_closed_form(dist):
    rng = np.random.default_rng(0)
    pb = pack_bodies([[CE.sphere(0.5)], [CE.sphere(0.3)]])
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        c1 = rng.uniform(-1, 1, 3)
        c2 = c1 + dist * u
        TA, TB = pose(rng), pose(rng)
        TA[:3, 3], TB[:3, 3] = c1, c2
        d, pA, pB = K.signed_distance(pb, 0, TA, 1, TB)
        assert abs(d - (dist - 0.8)) <= 1e-12
        assert abs(np.linalg.norm(pA - c1) - 0.5) <= 1e-12
        assert abs(np.linalg.norm(pB - c2) - 0.3) <= 1e-12
        assert abs(np.linalg.norm(pA - pB) - abs(d)) <= 1e-12
        assert K.intersect(pb, 0, TA, 1, TB) == (dist <= 0.8)


def test_sphere_sphere_concentric_gives_full_depth():
    pb = pack_bodies([[CE.sphere(0.5)], [CE.sphere(0.3)]])
    d, pA, pB = K.signed_distance(pb, 0, np.eye(4), 1, np.eye(4))
    assert abs(d + 0.8) <= 1e-12
    assert abs(np.linalg.norm(pA - pB) - 0.8) <= 1e-12


def test_box_box_axis_aligned_closed_form():
    rng = np.random.default_rng(1)
    for _ in range(200):
        ha, hb = rng.uniform(0.05, 0.5, 3), rng.uniform(0.05, 0.5, 3)
        pb = pack_bodies([[CE.box(2 * ha)], [CE.box(2 * hb)]])
        c = rng.uniform(-1.2, 1.2, 3)
        gap = np.abs(c) - (ha + hb)
        expect = np.linalg.norm(np.maximum(gap, 0.0)) if np.any(gap > 0) else gap.max()
        d, pA, pB = K.signed_distance(pb, 0, np.eye(4), 1, translation(*c))
        tol = 1e-12 if expect > 0 else 1e-9
        assert abs(d - expect) <= tol, (d, expect)
        assert abs(np.linalg.norm(pA - pB) - abs(d)) <= 1e-9


def test_capsule_segment_distance_is_exact():
    pb = pack_bodies([[CE.capsule(0.1, 1.0)], [CE.capsule(0.2, 0.4)]])
    TB = np.eye(4)
    TB[:3, :3] = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    TB[:3, 3] = (0.7, 0.0, 0.1)  # segment B along y at x=0.7
    d, _, _ = K.signed_distance(pb, 0, np.eye(4), 1, TB)
    assert abs(d - (0.7 - 0.3)) <= 1e-12
    TB[:3, 3] = (0.1, 0.0, 0.1)
    d, _pA, _pB = K.signed_distance(pb, 0, np.eye(4), 1, TB)
    assert abs(d - (0.1 - 0.3)) <= 1e-12


# ---------------------------------------------------------------------------
# coal oracle on random pairs
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("ka", KINDS)
@pytest.mark.parametrize("kb", KINDS)
def test_random_pairs_match_coal(ka, kb):
    rng = np.random.default_rng(10 * KINDS.index(ka) + KINDS.index(kb))
    n_sep = n_pen = 0
    for i in range(40):
        regime = ("far", "near", "deep")[i % 3]
        pb, ga, gb, TA, TB, WA, WB = random_pair(rng, ka, kb, regime)
        d, pA, pB = K.signed_distance(pb, 0, TA, 1, TB)
        dc, _, _ = coal_signed(ga, WA, gb, WB)
        assert np.isfinite(d)
        assert abs(np.linalg.norm(pA - pB) - abs(d)) <= 1e-9
        if d > 1e-6 and dc > 1e-6:
            n_sep += 1
            # coal's cylinder witnesses lie up to ~2e-8 outside the cylinder
            # (checked against the exact support function), so it is looser there
            tol = 1e-7 if "cylinder" in (ka, kb) else 1e-8
            assert abs(d - dc) <= tol * max(1.0, abs(dc)), (ka, kb, d, dc)
        else:
            n_pen += 1
            dc = coal_penetration(ga, WA, gb, WB)
            assert abs(d - dc) <= 1e-6, (ka, kb, d, dc)
        # the unsigned distance and the boolean agree
        dg, _, _ = K.gjk_distance(pb, 0, TA, 1, TB)
        assert abs(dg - max(d, 0.0)) <= 1e-9
        if abs(dc) > 1e-6:
            assert K.intersect(pb, 0, TA, 1, TB) == coal_collide(ga, WA, gb, WB)
        # witnesses lie on the surfaces
        assert abs(point_to_shape(pA, ga, WA)) <= 1e-6
        assert abs(point_to_shape(pB, gb, WB)) <= 1e-6
    assert n_sep > 0 and n_pen > 0


@pytest.mark.parametrize("rel", [0.05, 0.3])
def test_loose_gjk_brackets_the_distance_within_rel_of_its_excess(rel):
    # a caller that needs only a lower bound (certified motion radii) may stop GJK early
    rng = np.random.default_rng(7)
    n_early = 0
    for i in range(60):
        ka, kb = KINDS[i % len(KINDS)], KINDS[(i // len(KINDS)) % len(KINDS)]
        pb, _ga, _gb, TA, TB, _WA, _WB = random_pair(rng, ka, kb, ("far", "near")[i % 2])
        d, _, _ = K.gjk_distance(pb, 0, TA, 1, TB)
        if d <= 1e-6:
            continue
        offset = rng.uniform(0.0, 0.9) * d
        lower, upper = K.distance_bounds(pb, 0, TA, 1, TB, rel=rel, offset=offset)
        assert lower <= d + 1e-12 and upper >= d - 1e-12, (ka, kb, lower, d, upper)
        assert lower - offset >= (1.0 - rel) * (d - offset) - 1e-12, (ka, kb, lower, d, offset)
        n_early += lower < d - 1e-9
        exact = K.distance_bounds(pb, 0, TA, 1, TB, rel=0.0)
        assert abs(exact[0] - d) <= 1e-12 and abs(exact[1] - d) <= 1e-12
        # a distance at most the offset is found exactly: contacts are decided on it
        at_most = K.distance_bounds(pb, 0, TA, 1, TB, rel=rel, offset=d * rng.uniform(1.0, 2.0))
        assert abs(at_most[0] - d) <= 1e-12 and abs(at_most[1] - d) <= 1e-12
    assert n_early > 0  # the loose stop does stop early
    for rel_bad, offset_bad, named in ((1.0, 0.0, "rel"), (-0.1, 0.0, "rel"), (np.nan, 0.0, "rel"), (0.1, np.inf, "offset")):
        with pytest.raises(ParameterError, match=named):
            K.distance_bounds(pb, 0, TA, 1, TB, rel=rel_bad, offset=offset_bad)
    with pytest.raises(ShapeError, match="b=2"):
        K.distance_bounds(pb, 0, TA, 2, TB, rel=0.1)


@pytest.mark.parametrize("seed", range(4))
def test_intersect_margin_brackets_distance(seed):
    rng = np.random.default_rng(100 + seed)
    for _ in range(30):
        ka, kb = rng.choice(KINDS, 2)
        pb, _ga, _gb, TA, TB, _WA, _WB = random_pair(rng, ka, kb, "far")
        d, _, _ = K.signed_distance(pb, 0, TA, 1, TB)
        if d <= 1e-6:
            continue
        assert K.intersect(pb, 0, TA, 1, TB, margin=d + 1e-7)
        assert not K.intersect(pb, 0, TA, 1, TB, margin=max(d - 1e-7, 0.0))


def test_touching_boxes_count_as_contact():
    pb = pack_bodies([[CE.box([1, 1, 1])], [CE.box([1, 1, 1])]])
    assert K.intersect(pb, 0, np.eye(4), 1, translation(1.0, 0.3, 0.2))
    assert not K.intersect(pb, 0, np.eye(4), 1, translation(1.0 + 1e-6, 0.3, 0.2))
    d, _, _ = K.signed_distance(pb, 0, np.eye(4), 1, translation(1.0, 0.3, 0.2))
    assert abs(d) <= 1e-12


# ---------------------------------------------------------------------------
# degenerate point sets
# ---------------------------------------------------------------------------


def _square_pts():
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    extra = np.array([[0.5, 0.5, 0], [0.5, 0, 0], [0.2, 0.7, 0]], float)
    return np.concatenate([sq, extra, sq])  # coplanar, interior and duplicate points


def _dist_to_square(c):
    dx = max(0.0, -c[0], c[0] - 1.0)
    dy = max(0.0, -c[1], c[1] - 1.0)
    return float(np.sqrt(dx * dx + dy * dy + c[2] ** 2))


def test_coplanar_and_duplicate_points_distance():
    pb = pack_bodies([[CE.points(_square_pts())], [CE.sphere(0.2)]])
    rep = pb.reports[0]
    assert rep.flat and rep.brute_force and rep.n_hull_vertices == 4
    rng = np.random.default_rng(3)
    for _ in range(200):
        c = rng.uniform(-0.6, 1.6, 3) * np.array([1, 1, 0.5])
        d, _pA, _pB = K.signed_distance(pb, 0, np.eye(4), 1, translation(*c))
        ds = _dist_to_square(c)
        inside = 0.0 <= c[0] <= 1.0 and 0.0 <= c[1] <= 1.0
        if ds > 0.0 or not inside:
            expect = ds - 0.2
        else:
            expect = -0.2
        # overlap with a flat set: depth is r - |z| if the centre is above the square
        if inside and expect < 0:
            expect = abs(c[2]) - 0.2
        assert abs(d - expect) <= 1e-9, (c, d, expect)


def test_square_centre_in_plane_depth():
    pb = pack_bodies([[CE.points(_square_pts())], [CE.sphere(0.2)]])
    d, _pA, pB = K.signed_distance(pb, 0, np.eye(4), 1, translation(0.5, 0.5, 0.0))
    assert abs(d + 0.2) <= 1e-12
    assert abs(abs(pB[2]) - 0.2) <= 1e-12  # deepest point of the sphere along the normal


@pytest.mark.parametrize(
    "pts, closest",
    [
        ([[0.3, -0.2, 0.1]], lambda c: np.array([0.3, -0.2, 0.1])),
        ([[0, 0, 0], [1, 0, 0], [1, 0, 0]], lambda c: np.array([np.clip(c[0], 0, 1), 0, 0])),
        ([[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [0.25, 0, 0]], lambda c: np.array([np.clip(c[0], 0, 1), 0, 0])),
    ],
    ids=["single-point", "segment-dup", "collinear"],
)
def test_point_and_segment_sets(pts, closest):
    pb = pack_bodies([[CE.points(pts)], [CE.box([0.1, 0.1, 0.1])], [CE.sphere(0.1)]])
    assert pb.reports[0].flat
    rng = np.random.default_rng(4)
    for _ in range(100):
        c = rng.uniform(-1, 2, 3)
        d, _, _ = K.signed_distance(pb, 0, np.eye(4), 2, translation(*c))
        expect = np.linalg.norm(c - closest(c)) - 0.1
        assert abs(d - expect) <= 1e-9
        # box vs the point set: the closest set point's coal distance to the box
        d2, _, _ = K.signed_distance(pb, 0, np.eye(4), 1, translation(*c))
        g = coal.Box(0.1, 0.1, 0.1)
        dc = min(
            coal_signed(coal.Sphere(1e-12), translation(*q), g, translation(*c))[0]
            for q in np.linspace(np.min(pts, axis=0), np.max(pts, axis=0), 2001)
        )
        assert d2 == pytest.approx(dc, abs=2e-4)  # the sampled oracle is coarse


def test_three_points_triangle():
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    pb = pack_bodies([[CE.points(tri)], [CE.sphere(0.1)]])
    d, _, _ = K.signed_distance(pb, 0, np.eye(4), 1, translation(0.2, 0.2, 0.5))
    assert abs(d - 0.4) <= 1e-12
    d, _, _ = K.signed_distance(pb, 0, np.eye(4), 1, translation(1.0, 1.0, 0.0))
    assert abs(d - (np.sqrt(0.5) - 0.1)) <= 1e-12


# ---------------------------------------------------------------------------
# support functions
# ---------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(13, 400),
    flat=st.floats(1e-3, 1.0),
)
def test_hill_climbing_equals_brute_force(seed, n, flat):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)) * np.array([1.0, 0.5, flat])
    pb = pack_bodies([[CE.points(pts, pose(rng, 0.3)), CE.points(pts[: n // 2] + 1.0)]])
    T = pose(rng)
    for _ in range(50):
        d = rng.normal(size=3)
        s = K.support(pb, 0, d, T)
        sb = K.support(pb, 0, d, T, brute=True)
        assert abs(d @ s - d @ sb) <= 1e-12 * max(1.0, abs(d @ sb))


def direction_cell(d) -> int:
    """The table cell of direction d, by the layout documented in cpp/support_table.hpp."""
    G = CUBE_GRID
    k = int(np.argmax(np.abs(d)))  # ties: the first axis, as the core
    m = abs(d[k])
    f = 2 * k + (d[k] < 0)
    u, v = (d[a] for a in range(3) if a != k)
    i = min(G - 1, int((u + m) * (0.5 * G / m)))
    j = min(G - 1, int((v + m) * (0.5 * G / m)))
    return (f * G + i) * G + j


def check_table_cell(pb, v, row, cell, rng) -> str:
    """Check a direction sampled inside ``cell`` against table ``row`` of hull ``v`` (body 0 of ``pb``);
    the entry's kind."""
    G = CUBE_GRID
    c = np.linspace(-1.0, 1.0, G + 1)
    f, i, j = cell // (G * G), (cell // G) % G, cell % G
    k, sign = f // 2, -1.0 if f % 2 else 1.0
    o = [a for a in range(3) if a != k]
    w = 0.9 * rng.dirichlet(np.ones(4)) + 0.025  # inside the cell, off its edges
    d = np.zeros(3)
    d[k] = sign
    d[o[0]] = w[0] * c[i] + w[1] * c[i + 1] + w[2] * c[i] + w[3] * c[i + 1]
    d[o[1]] = w[0] * c[j] + w[1] * c[j] + w[2] * c[j + 1] + w[3] * c[j + 1]
    assert direction_cell(d) == cell
    # the support through the table (and, for climb entries, the climb) is exact
    assert d @ K.support(pb, 0, d, np.eye(4)) >= (v @ d).max() - 1e-12 * np.abs(v).max()
    e = int(row[cell])
    code = -1 - e
    candidates = [e] if e >= 0 else [code & 0xFFFF] + ([(code >> 16) - 1] if code >= 1 << 16 else [])
    assert all(0 <= u < len(v) for u in candidates)
    if e < 0 and len(candidates) == 1:
        return "climb"
    assert max(v[u] @ d for u in candidates) >= (v @ d).max() - 1e-12 * np.abs(v).max()
    return "support" if e >= 0 else "pair"


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(4, 300), flat=st.floats(1e-3, 1.0))
def test_support_table_cells_are_exact(seed, n, flat):
    """Sampled directions inside table cells: an entry v >= 0 is their support, a pair entry holds
    it among its two vertices, a climb entry names a valid start."""
    rng = np.random.default_rng(seed)
    pb, v, row = hull_with_table(rng.normal(size=(n, 3)) * np.array([1.0, 0.5, flat]))
    assert row.shape == (N_DIRECTIONS,)
    for cell in rng.choice(N_DIRECTIONS, size=300, replace=False):
        check_table_cell(pb, v, row, cell, rng)


def hull_with_table(points):
    """(packed body, its hull vertices in table order, its support table) of a point set of > 12 hull vertices."""
    points = np.asarray(points, dtype=float)
    if len(ConvexHull(points).vertices) <= 12:  # scanned, no table: take a rounder cloud
        points = np.concatenate([points, np.random.default_rng(0).normal(size=(40, 3)) * np.abs(points).max()])
    pb = pack_bodies([[CE.points(points)]])
    return pb, pb.native.vertices(0), pb.support_table(0)


def test_support_table_pair_cells_are_exact():
    rng = np.random.default_rng(3)
    pb, v, row = hull_with_table(rng.normal(size=(150, 3)) * np.array([1.0, 0.5, 0.2]))
    pairs = np.flatnonzero(row < -(1 << 16))
    assert pairs.size > 0.03 * N_DIRECTIONS
    assert {check_table_cell(pb, v, row, cell, rng) for cell in pairs[::4]} == {"pair"}


def test_support_table_entries_name_strict_maxima_at_their_corners():
    """Entry v >= 0: v beats every other hull vertex at the cell's four corner directions."""
    rng = np.random.default_rng(8)
    _, v, row = hull_with_table(rng.normal(size=(200, 3)) * np.array([1.0, 0.7, 0.3]))
    G = CUBE_GRID
    c = np.linspace(-1.0, 1.0, G + 1)
    certain = np.flatnonzero(row >= 0)
    assert certain.size > 0.6 * N_DIRECTIONS
    for cell in rng.choice(certain, size=400, replace=False):
        f, i, j = cell // (G * G), (cell // G) % G, cell % G
        k, sign = f // 2, -1.0 if f % 2 else 1.0
        o = [a for a in range(3) if a != k]
        for a, b in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)):
            d = np.zeros(3)
            d[k], d[o[0]], d[o[1]] = sign, c[a], c[b]
            vals = v @ d
            best = int(row[cell])
            assert vals[best] > np.delete(vals, best).max()


def test_hull_of_more_than_32767_vertices_climbs_exactly():
    """Pair entries pack two 16-bit vertex indices: a larger hull gets none, and its supports
    (table start, then a climb) still equal brute force."""
    rng = np.random.default_rng(0)
    p = rng.normal(size=(40000, 3))
    pb = pack_bodies([[CE.points(p / np.linalg.norm(p, axis=1)[:, None])]])
    assert pb.reports[0].n_hull_vertices > 1 << 15
    assert not (pb.support_table(0) < -(1 << 16)).any()
    for _ in range(100):
        d = rng.normal(size=3)
        s = K.support(pb, 0, d, np.eye(4))
        sb = K.support(pb, 0, d, np.eye(4), brute=True)
        assert abs(d @ s - d @ sb) <= 1e-12


@pytest.mark.parametrize("n", [200, 254, 255, 320])
def test_supports_equal_brute_force_either_side_of_the_compact_table_limit(n):
    """Hulls of at most 254 vertices read two-byte table rows, larger ones the full rows: both
    give the brute-force support (all n points on a sphere are hull vertices)."""
    rng = np.random.default_rng(n)
    p = rng.normal(size=(n, 3))
    pb = pack_bodies([[CE.points(p / np.linalg.norm(p, axis=1)[:, None])]])
    assert pb.reports[0].n_hull_vertices == n
    for _ in range(2000):
        d = rng.normal(size=3)
        s = K.support(pb, 0, d, np.eye(4))
        sb = K.support(pb, 0, d, np.eye(4), brute=True)
        assert abs(d @ s - d @ sb) <= 1e-12


def assert_body_pair_matches_coal(pb, ga, gb, TA, TB):
    """Bodies 0 and 1 of ``pb`` at poses TA, TB: signed distance equals coal's on
    geometries ``ga``, ``gb`` (1e-8 m apart, 1e-6 m near contact or overlapping)."""
    d, _, _ = K.signed_distance(pb, 0, TA, 1, TB)
    dc, _, _ = coal_signed(ga, TA, gb, TB)
    tol = 1e-8
    if min(d, dc) <= 1e-6:
        dc, tol = coal_penetration(ga, TA, gb, TB), 1e-6
    assert abs(d - dc) <= tol, (d, dc)


def test_compound_body_is_hull_of_union():
    rng = np.random.default_rng(5)
    for _ in range(20):
        p1 = rng.normal(size=(30, 3)) * 0.2
        p2 = rng.normal(size=(25, 3)) * 0.2
        E2 = pose(rng, 0.4)
        body = [CE.points(p1), CE.points(p2, E2)]
        other, g_other = random_shape(rng, rng.choice(KINDS))
        pb = pack_bodies([body, [other]])
        union = np.concatenate([p1, p2 @ E2[:3, :3].T + E2[:3, 3]])
        g_union = coal_convex(union[ConvexHull(union).vertices])
        assert_body_pair_matches_coal(pb, g_union, g_other, pose(rng, 0.3), pose(rng, 0.3))


def test_compound_of_boxes_and_posed_hull_match_coal():
    """A body of posed boxes (packed as one hull of their corners) and one posed hull."""
    rng = np.random.default_rng(11)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    for _ in range(20):
        boxes, pts = [], []
        for _ in range(3):
            half, E = rng.uniform(0.02, 0.1, size=3), pose(rng, 0.1)
            boxes.append(CE.box(2 * half, E))
            pts.append((corners * half) @ E[:3, :3].T + E[:3, 3])
        raw, E = rng.normal(size=(40, 3)) * 0.1, pose(rng, 0.2)
        pb = pack_bodies([boxes, [CE.points(raw, E)]])
        assert pb.n_elements == 2
        union = np.concatenate(pts)
        hull = raw @ E[:3, :3].T + E[:3, 3]
        ga = coal_convex(union[ConvexHull(union).vertices])
        gb = coal_convex(hull[ConvexHull(hull).vertices])
        assert_body_pair_matches_coal(pb, ga, gb, pose(rng, 0.3), pose(rng, 0.3))


def test_compound_primitives_support_and_bounding_sphere():
    rng = np.random.default_rng(6)
    body = [
        CE.box([0.2, 0.3, 0.1], pose(rng, 0.3)),
        CE.sphere(0.15, pose(rng, 0.3)),
        CE.cylinder(0.1, 0.5, pose(rng, 0.3)),
        CE.capsule(0.05, 0.4, pose(rng, 0.3)),
    ]
    pb = pack_bodies([body, [CE.capsule(0.1, 0.2), CE.sphere(0.1, translation(0, 0, 0.3))]])
    assert pb.body_core_radius[1] == pytest.approx(0.1)
    for b in range(2):
        c, r = pb.body_center[b], pb.body_radius[b]
        for _ in range(300):
            d = rng.normal(size=3)
            s = K.support(pb, b, d, np.eye(4))
            assert np.linalg.norm(s - c) <= r + 1e-12
            # the support of the union is the best support of its elements
            best = max(d @ K.support(pack_bodies([[el]]), 0, d, np.eye(4)) for el in
                       ([body[k] for k in range(4)] if b == 0 else
                        [CE.capsule(0.1, 0.2), CE.sphere(0.1, translation(0, 0, 0.3))]))
            assert abs(d @ s - best) <= 1e-12
        # the bound is tight for a box corner / sphere extreme in some direction
        dirs = rng.normal(size=(2000, 3))
        far = max(np.linalg.norm(K.support(pb, b, u, np.eye(4)) - c) for u in dirs)
        assert far >= 0.9 * r


def test_small_hulls_use_brute_force():
    tiny, big = np.eye(3).tolist() + [[0, 0, 0]], np.random.default_rng(1).normal(size=(50, 3))
    pb = pack_bodies([[CE.points(tiny)], [CE.points(big)]])
    assert pb.reports[0].brute_force and not pb.reports[1].brute_force
    assert not pb.reports[0].flat
    # scanned hulls get no support table; climbed ones do
    assert pb.support_table(0).shape == (0,) and pb.support_table(1).shape == (N_DIRECTIONS,)
    T = np.eye(4)
    for d in np.random.default_rng(2).normal(size=(20, 3)):
        assert np.allclose(K.support(pb, 0, d, T), K.support(pb, 0, d, T, brute=True))


# ---------------------------------------------------------------------------
# many bodies
# ---------------------------------------------------------------------------


def _scene(rng, n_bodies=6):
    bodies = []
    coal_geoms = []
    for i in range(n_bodies):
        el, g = random_shape(rng, KINDS[i % len(KINDS)])
        bodies.append([el])
        coal_geoms.append(g)
    return pack_bodies(bodies), coal_geoms


def _poses(rng, N, B, spread=0.6):
    T = np.empty((N, B, 4, 4))
    for n in range(N):
        for b in range(B):
            T[n, b] = pose(rng, spread)
    return T


def test_intersect_agrees_with_signed_distance():
    rng = np.random.default_rng(7)
    pb, _ = _scene(rng)
    B = pb.n_bodies
    T = _poses(rng, 50, B)
    margin = 0.02
    hits = total = 0
    for n in range(T.shape[0]):
        for a in range(B):
            for b in range(a + 1, B):
                d, pA, pB = K.signed_distance(pb, a, T[n, a], b, T[n, b])
                assert np.linalg.norm(pA - pB) == pytest.approx(abs(d), abs=1e-7)
                hit = K.intersect(pb, a, T[n, a], b, T[n, b], margin)
                hits += hit
                total += 1
                if abs(d - margin) > 1e-7:
                    assert hit == (d <= margin)
    assert 0 < hits < total


def test_many_pairs_against_coal():
    rng = np.random.default_rng(9)
    pb, geoms = _scene(rng, 5)
    B = pb.n_bodies
    pairs = [(i, j) for i in range(B) for j in range(i + 1, B)]
    T = _poses(rng, 30, B)
    for n in range(T.shape[0]):
        d = [K.signed_distance(pb, a, T[n, a], b, T[n, b])[0] for a, b in pairs]
        dc = [coal_signed(geoms[a], T[n, a], geoms[b], T[n, b])[0] for a, b in pairs]
        dc = [x if x > 1e-6 else coal_penetration(geoms[a], T[n, a], geoms[b], T[n, b])
              for x, (a, b) in zip(dc, pairs)]
        assert min(d) == pytest.approx(min(dc), abs=1e-6)
        for p, (a, b) in enumerate(pairs):
            if abs(dc[p]) > 1e-6:
                assert K.intersect(pb, a, T[n, a], b, T[n, b]) == (dc[p] < 0)


# ---------------------------------------------------------------------------
# error paths
# ---------------------------------------------------------------------------


def test_pack_raises_on_empty_body_naming_index():
    with pytest.raises(ShapeError, match="body 1"):
        pack_bodies([[CE.sphere(0.1)], []])
    with pytest.raises(FieldplanError):
        pack_bodies([])


def test_pack_raises_on_bad_elements():
    with pytest.raises(ShapeError, match="body 0 element 0"):
        pack_bodies([[CE.points(np.zeros((0, 3)))]])
    with pytest.raises(ShapeError, match="non-finite"):
        pack_bodies([[CE.points([[0, 0, np.nan]])]])
    with pytest.raises(ShapeError, match="orthonormal"):
        pack_bodies([[CE.sphere(0.1, np.diag([2.0, 1, 1, 1]))]])
    with pytest.raises(ShapeError, match="params"):
        pack_bodies([[CE.sphere(-1.0)]])
    with pytest.raises(ShapeError, match="ConvexElement"):
        pack_bodies([["not an element"]])
    with pytest.raises(ShapeError, match="body 0 element 1: POINTS element without vertices"):
        pack_bodies([[CE.sphere(0.1), CE(ElementKind.POINTS, np.eye(4), np.zeros(3), None)]])
    # bodies of several polytopes are merged into one hull: the error still names the element
    with pytest.raises(ShapeError, match="body 1 element 2: .*non-finite"):
        pack_bodies([[CE.sphere(0.1)], [CE.box([1, 1, 1]), CE.points(np.eye(3)), CE.points([[0, 0, np.inf]])]])


def test_wrappers_raise_on_bad_arguments():
    pb = pack_bodies([[CE.sphere(0.1)], [CE.box([1, 1, 1])]])
    with pytest.raises(ShapeError, match="body index"):
        K.signed_distance(pb, 0, np.eye(4), 2, np.eye(4))
    with pytest.raises(ShapeError, match="shape"):
        K.intersect(pb, 0, np.eye(3), 1, np.eye(4))
    with pytest.raises(ParameterError, match="margin"):
        K.intersect(pb, 0, np.eye(4), 1, np.eye(4), margin=-1.0)
    with pytest.raises(ShapeError, match="non-finite"):
        K.gjk_distance(pb, 0, np.full((4, 4), np.nan), 1, np.eye(4))
    with pytest.raises(ShapeError, match="direction"):
        K.support(pb, 0, [np.nan, 0, 0], np.eye(4))


def test_element_kind_values_are_the_core_codes():
    assert [int(k) for k in ElementKind] == [0, 1, 2, 3, 4]


def _same_bodies(a, b):
    """Same bounds, and the same supports in random directions, body by body."""
    for name in ("body_center", "body_radius", "body_core_radius", "body_box"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-15, err_msg=name)  # centres: (lo + hi) / 2
    for d in np.random.default_rng(1).normal(size=(30, 3)):
        for body in range(a.n_bodies):
            assert np.array_equal(K.support(a, body, d, np.eye(4)), K.support(b, body, d, np.eye(4)))


def test_native_spheres_equal_packing_sphere_elements():
    """BodySet.spheres (a point cloud's bodies) builds what pack_bodies builds for n single spheres."""
    rng = np.random.default_rng(4)
    c = rng.normal(size=(7, 3))
    bodies = []
    for p in c:
        T = np.eye(4)
        T[:3, 3] = p
        bodies.append([CE.sphere(0.03, T)])
    ref = pack_bodies(bodies)
    _same_bodies(PackedBodies.of(_core.BodySet.spheres(c, 0.03), ()), ref)


def test_native_concat_equals_packing_everything_at_once():
    rng = np.random.default_rng(5)
    mesh = [CE.points(rng.normal(size=(40, 3)))]
    compound = [CE.box((0.1, 0.2, 0.3)), CE.points(rng.normal(size=(30, 3)) * 0.1 + 1.0)]
    flat = [CE.points(np.c_[rng.normal(size=(20, 2)), np.zeros(20)])]
    ball = [CE.sphere(0.2)]
    parts = [[mesh, ball], [compound], [flat, mesh]]
    ref = pack_bodies([b for part in parts for b in part])
    got = PackedBodies.of(_core.BodySet.concat([pack_bodies(part).native for part in parts]), ())
    _same_bodies(got, ref)
    # and the distances read the concatenation the same way
    T = np.broadcast_to(np.eye(4), (5, 4, 4)).copy()
    T[:, :3, 3] = rng.normal(size=(5, 3)) * 2
    for a, b in [[0, 1], [0, 2], [2, 3], [3, 4], [1, 4]]:
        assert K.signed_distance(got, a, T[a], b, T[b])[0] == K.signed_distance(ref, a, T[a], b, T[b])[0]


