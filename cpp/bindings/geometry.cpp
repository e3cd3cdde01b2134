// BodySet (convex bodies and their support tables), 3-D hulls, and queries of one pair of bodies.
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <limits>
#include <memory>

#include "bindings/bind.hpp"
#include "bindings/convert.hpp"
#include "geometry/bvh.hpp"
#include "geometry/convex.hpp"
#include "geometry/distance.hpp"
#include "geometry/hull.hpp"

namespace fieldplan::bindings {

using namespace nb::literals;

namespace {

// (status, vertices (k,), triangles (m, 3), tolerance) of the hull of points (n, 3): a solid hull,
// flatter than the tolerance, or no consistent hull up to max_tolerance [m] (see HullStatus).
nb::tuple convex_hull_binding(const InF& points, double tolerance, double max_tolerance) {
  expect(std::isfinite(tolerance) && tolerance > 0.0, "hull tolerance must be finite and > 0");
  const std::vector<Vec3> p = finite_points_of(points, "points", "hull points must be finite");
  Hull3 h;
  {
    nb::gil_scoped_release release;
    h = convex_hull(p, tolerance, max_tolerance);
  }
  Output<int32_t> v({h.vertices.size()}), t({h.triangles.size(), size_t{3}});
  std::copy(h.vertices.begin(), h.vertices.end(), v.data());
  for (size_t f = 0; f < h.triangles.size(); ++f) std::copy(h.triangles[f].begin(), h.triangles[f].end(), t.data() + 3 * f);
  return nb::make_tuple(h.status, v.to_numpy(), t.to_numpy(), h.tolerance);
}

BodySet make_bodies(const InI& body_elem_start, const InI& kind, const InI& flags, const InF& T, const InF& params,
                    const InI& vert_start, const InF& vertices, const InI& adj_start, const InI& adj) {
  BodySetInput in;
  in.body_elem_start = ints_of(body_elem_start);
  in.kind = ints_of(kind);
  in.flags = ints_of(flags);
  in.T = poses_of(T, "T");
  in.params = doubles_of(params);
  in.vert_start = ints_of(vert_start);
  in.vertices = points_of(vertices, "vertices");
  in.adj_start = ints_of(adj_start);
  in.adj = ints_of(adj);
  nb::gil_scoped_release release;
  return build_bodies(in);
}

void check_body(const BodySet& s, int b) {
  if (b < 0 || b >= s.size()) throw nb::index_error(("body " + std::to_string(b) + " out of range").c_str());
}

nb::object body_support(const BodySet& s, int b, const InF& d, const InF& T, bool brute) {
  check_body(s, b);
  expect(d.size() == 3, "direction must have 3 values");
  return vec3(s.support_with_radius(b, pose_of(T, "T"), {d.data()[0], d.data()[1], d.data()[2]}, brute));
}

nb::tuple pair_distance(const BodySet& sa, int a, const InF& Ta, const BodySet& sb, int b, const InF& Tb, bool signed_distance) {
  check_body(sa, a);
  check_body(sb, b);
  const Pose pa = pose_of(Ta, "T_a"), pb = pose_of(Tb, "T_b");
  PairScratch m;
  const DistanceResult r = distance({&sa, a, &pa}, {&sb, b, &pb}, signed_distance, std::numeric_limits<double>::infinity(), m);
  return nb::make_tuple(signed_distance ? r.distance : std::max(r.distance, 0.0), vec3(r.pa), vec3(r.pb));
}

// (lower, upper) bounds [m] of the distance, GJK stopped as LooseStop{rel, offset} allows.
nb::tuple distance_bounds(const BodySet& sa, int a, const InF& Ta, const BodySet& sb, int b, const InF& Tb, double rel,
                          double offset) {
  check_body(sa, a);
  check_body(sb, b);
  expect(rel >= 0.0 && rel < 1.0, "rel must be in [0, 1)");
  const Pose pa = pose_of(Ta, "T_a"), pb = pose_of(Tb, "T_b");
  PairScratch m;
  const DistanceResult r =
      distance({&sa, a, &pa}, {&sb, b, &pb}, false, std::numeric_limits<double>::infinity(), m, {rel, offset});
  return nb::make_tuple(r.lower, r.distance);
}

bool pair_intersect(const BodySet& sa, int a, const InF& Ta, const BodySet& sb, int b, const InF& Tb, double margin) {
  check_body(sa, a);
  check_body(sb, b);
  const Pose pa = pose_of(Ta, "T_a"), pb = pose_of(Tb, "T_b");
  PairScratch m;
  return intersect({&sa, a, &pa}, {&sb, b, &pb}, margin, m);
}

// A body set of one body, the triangle mesh of vertices (V, 3) [m] and faces (F, 3), a solid or a
// surface (see triangle_mesh.hpp): the hierarchy is built here, without the GIL.
BodySet make_mesh(const InF& vertices, const InI& faces, bool solid) {
  expect(faces.ndim() == 2 && faces.shape(1) == 3 && faces.shape(0) > 0, "faces must be (F, 3), F >= 1, got " + shape_of(faces));
  std::vector<Vec3> v = points_of(vertices, "vertices");
  std::vector<std::array<int32_t, 3>> f(faces.shape(0));
  std::copy_n(faces.data(), faces.size(), f.front().data());
  BodySet s;
  s.clear();
  try {
    nb::gil_scoped_release release;
    append_mesh(s, std::make_shared<const TriangleMesh>(std::move(v), std::move(f), solid));
  } catch (const std::invalid_argument& e) {
    throw nb::value_error(e.what());
  }
  return s;
}

// Body b of a copy of `s` checked as the triangle mesh of vertices (V, 3) and faces (F, 3) in its
// frame (see attach_mesh): a non-convex robot link, its hull kept as its bounds.
BodySet with_mesh(const BodySet& s, int b, const InF& vertices, const InI& faces, bool solid) {
  check_body(s, b);
  BodySet mesh = make_mesh(vertices, faces, solid);
  BodySet out = s;
  try {
    attach_mesh(out, b, mesh.meshes.front());
  } catch (const std::invalid_argument& e) {
    throw nb::value_error(e.what());
  }
  return out;
}

// Body b of a copy of `s` checked as the union of the bodies of `pieces` (its frame; see
// attach_pieces): a non-convex robot link as its convex decomposition, its hull kept as its bounds.
BodySet with_pieces(const BodySet& s, int b, const BodySet& pieces) {
  check_body(s, b);
  BodySet out = s;
  try {
    attach_pieces(out, b, std::make_shared<const BodySet>(pieces));
  } catch (const std::invalid_argument& e) {
    throw nb::value_error(e.what());
  }
  return out;
}

// (mesh bytes, hierarchy bytes) of body b's triangle mesh: its own arrays and its tree's nodes.
nb::tuple mesh_memory(const BodySet& s, int b) {
  check_body(s, b);
  const TriangleMesh* mesh = s.mesh_of(b);
  expect(mesh != nullptr, "body " + std::to_string(b) + " is not a triangle mesh");
  return nb::make_tuple(mesh->mesh_bytes(), mesh->hierarchy_bytes());
}

// Per-body arrays for the Python side: centres (B, 3), radii, core radii, boxes (B, 15).
nb::tuple body_bounds(const BodySet& s) {
  const size_t B = s.bodies.size();
  Output<double> centre({B, 3}), radius({B}), core({B}), box({B, 15});
  for (size_t b = 0; b < B; ++b) {
    const Body& body = s.bodies[b];
    centre.data()[3 * b] = body.centre.x, centre.data()[3 * b + 1] = body.centre.y, centre.data()[3 * b + 2] = body.centre.z;
    radius.data()[b] = body.radius;
    core.data()[b] = body.core_radius;
    double* o = box.data() + 15 * b;
    for (int i = 0; i < 9; ++i) o[i] = body.box.R[i];
    o[9] = body.box.centre.x, o[10] = body.box.centre.y, o[11] = body.box.centre.z;
    o[12] = body.box.half.x, o[13] = body.box.half.y, o[14] = body.box.half.z;
  }
  return nb::make_tuple(centre.to_numpy(), radius.to_numpy(), core.to_numpy(), box.to_numpy());
}

// Support-table row of element e in the full rows' codes (kDirections entries; a two-byte row read
// out), or an empty array when it has none.
nb::object element_table(const BodySet& s, int e) {
  expect(e >= 0 && e < static_cast<int>(s.elements.size()), "element out of range");
  const Element& el = s.elements[e];
  Output<int32_t> o({el.tabled() ? size_t{kDirections} : size_t{0}});
  if (el.table >= 0) std::copy_n(s.tables.begin() + static_cast<size_t>(el.table) * kDirections, kDirections, o.data());
  if (el.compact_table >= 0) {
    const uint16_t* row = s.compact_tables.data() + static_cast<size_t>(el.compact_table) * kDirections;
    for (int c = 0; c < kDirections; ++c) o.data()[c] = encode_entry(compact_entry(row[c]));
  }
  return o.to_numpy();
}

// Hull vertices (n, 3) of element e, body frame (empty for primitives).
nb::object element_vertices(const BodySet& s, int e) {
  expect(e >= 0 && e < static_cast<int>(s.elements.size()), "element out of range");
  const Element& el = s.elements[e];
  const size_t n = static_cast<size_t>(el.vert_end - el.vert_begin);
  Output<double> o({n, 3});
  for (size_t i = 0; i < n; ++i) {
    const Vec3 v = s.vertices[el.vert_begin + i];
    o.data()[3 * i] = v.x, o.data()[3 * i + 1] = v.y, o.data()[3 * i + 2] = v.z;
  }
  return o.to_numpy();
}

}  // namespace

void bind_geometry(nb::module_& m) {
  m.attr("CONTACT_TOL") = kContactTol;
  m.attr("CUBE_GRID") = kCubeGrid;
  m.attr("TREE_LEAF") = kTreeLeaf;
  m.attr("GJK_EPS_ABS") = kGjkEpsAbs;
  m.attr("GJK_EPS_REL") = kGjkEpsRel;
  m.attr("EPA_EPS_ABS") = kEpaEpsAbs;
  m.attr("EPA_EPS_REL") = kEpaEpsRel;

  // The codes of the `kind` and `flags` arrays a BodySet is built from.
  nb::enum_<ElementKind>(m, "ElementKind")
      .value("POINTS", kPoints)
      .value("SPHERE", kSphere)
      .value("BOX", kBox)
      .value("CYLINDER", kCylinder)
      .value("CAPSULE", kCapsule);
  nb::enum_<ElementFlag>(m, "ElementFlag", nb::is_flag())
      .value("BRUTE_FORCE", kBruteForce)
      .value("FLAT", kFlat)
      .value("JOGGLED", kJoggled);
  nb::enum_<HullStatus>(m, "HullStatus")
      .value("SOLID", HullStatus::kSolid)
      .value("FLAT", HullStatus::kFlat)
      .value("FAILED", HullStatus::kFailed);

  nb::class_<BodySet>(m, "BodySet")
      .def(nb::new_(&make_bodies), "body_elem_start"_a, "kind"_a, "flags"_a, "T"_a, "params"_a, "vert_start"_a,
           "vertices"_a, "adj_start"_a, "adj"_a)
      .def_static("spheres",
                  [](const InF& c, double r) {
                    BodySet s;
                    s.clear();
                    append_spheres(s, sphere_centres(c, r), r);
                    return s;
                  },
                  "centres"_a, "radius"_a)
      .def_static("concat", [](const std::vector<const BodySet*>& parts) { return concat_bodies(parts); }, "parts"_a)
      .def_static("triangle_mesh", &make_mesh, "vertices"_a, "faces"_a, "solid"_a)
      .def("mesh_memory", &mesh_memory, "body"_a = 0)
      .def("with_mesh", &with_mesh, "body"_a, "vertices"_a, "faces"_a, "solid"_a)
      .def("with_pieces", &with_pieces, "body"_a, "pieces"_a)
      .def("__len__", &BodySet::size)
      .def_prop_ro("n_elements", [](const BodySet& s) { return s.elements.size(); })
      .def("bounds", &body_bounds)
      .def("element_table", &element_table, "element"_a)
      .def("vertices", &element_vertices, "element"_a)
      .def("support", &body_support, "body"_a, "direction"_a, "T"_a, "brute"_a = false);

  m.def("signed_distance", [](const BodySet& sa, int a, const InF& Ta, const BodySet& sb, int b, const InF& Tb) {
    return pair_distance(sa, a, Ta, sb, b, Tb, true);
  });
  m.def("gjk_distance", [](const BodySet& sa, int a, const InF& Ta, const BodySet& sb, int b, const InF& Tb) {
    return pair_distance(sa, a, Ta, sb, b, Tb, false);
  });
  m.def("distance_bounds", &distance_bounds, "set_a"_a, "a"_a, "T_a"_a, "set_b"_a, "b"_a, "T_b"_a, "rel"_a, "offset"_a);
  m.def("intersect", &pair_intersect);
  m.def("convex_hull", &convex_hull_binding, "points"_a, "tolerance"_a, "max_tolerance"_a);
}

}  // namespace fieldplan::bindings
