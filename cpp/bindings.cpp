// The Python module fieldplan._core: the only file that knows Python.
//
// Arrays come in as C-contiguous float64 / int32 (nanobind converts other
// dtypes and layouts); the Python layer checks shapes and values and words the
// errors. Batch calls release the GIL while they compute.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "collision/batch.hpp"
#include "util/buffer_pool.hpp"
#include "geometry/convex.hpp"
#include "geometry/distance.hpp"
#include "planning/field.hpp"
#include "geometry/hull.hpp"
#include "planning/inverse_kinematics.hpp"
#include "planning/joint_path.hpp"
#include "robot/kinematics.hpp"
#include "collision/motion.hpp"
#include "planning/planner.hpp"
#include "collision/queries.hpp"
#include "reactive/reactive.hpp"
#include "planning/shortcut.hpp"
#include "util/threads.hpp"
#include "collision/world.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace fieldplan;

namespace {

using InF = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using InI = nb::ndarray<const int32_t, nb::c_contig, nb::device::cpu>;
using OutF = nb::ndarray<double, nb::c_contig, nb::device::cpu>;

// numpy's dtype number of T.
template <class T>
constexpr int numpy_type();
template <>
constexpr int numpy_type<double>() { return NPY_FLOAT64; }
template <>
constexpr int numpy_type<int64_t>() { return NPY_INT64; }
template <>
constexpr int numpy_type<int32_t>() { return NPY_INT32; }
template <>
constexpr int numpy_type<bool>() { return NPY_BOOL; }

// An output array: made as a numpy array (with the GIL held), filled in C++ (the GIL may be
// released meanwhile), then handed over. numpy's array type is used because an array exported by
// nanobind passes through numpy.asarray, a cost comparable to a whole single-pair query. Large
// outputs live in a BufferPool buffer, returned to the pool when the array dies.
template <class T>
class Output {
 public:
  explicit Output(std::initializer_list<size_t> shape) {
    npy_intp dims[NPY_MAXDIMS];
    int nd = 0;
    size_t bytes = sizeof(T);
    for (const size_t n : shape) dims[nd++] = static_cast<npy_intp>(n), bytes *= n;
    if (bytes < BufferPool::kMinBytes) {
      array_ = nb::steal(PyArray_SimpleNew(nd, dims, numpy_type<T>()));
      if (!array_.is_valid()) throw nb::python_error();
      return;
    }
    auto buffer = std::make_unique<Buffer>(BufferPool::instance().take(bytes));
    void* data = buffer->bytes.get();
    nb::capsule owner(buffer.get(), [](void* p) noexcept {
      const std::unique_ptr<Buffer> b(static_cast<Buffer*>(p));
      BufferPool::instance().give(std::move(*b));
    });
    buffer.release();  // the capsule owns it now
    array_ = nb::steal(PyArray_SimpleNewFromData(nd, dims, numpy_type<T>(), data));
    if (!array_.is_valid()) throw nb::python_error();
    if (PyArray_SetBaseObject(numpy_array(), owner.release().ptr()) < 0) throw nb::python_error();
  }
  T* data() { return static_cast<T*>(PyArray_DATA(numpy_array())); }
  nb::object to_numpy() { return std::move(array_); }
  // Read-only, for frozen results.
  nb::object to_frozen() {
    PyArray_CLEARFLAGS(numpy_array(), NPY_ARRAY_WRITEABLE);
    return std::move(array_);
  }

 private:
  PyArrayObject* numpy_array() { return reinterpret_cast<PyArrayObject*>(array_.ptr()); }

  nb::object array_;
};

void expect(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}
// A literal is made a string only when the check fails (some checks run per value).
void expect(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}

template <class A>
std::string shape_of(const A& a) {
  std::string s = "(";
  for (size_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

template <class A>
void expect_shape(const A& a, std::initializer_list<int64_t> shape, const char* name) {
  bool ok = a.ndim() == shape.size();
  size_t i = 0;
  for (int64_t s : shape) ok = ok && (s < 0 || static_cast<int64_t>(a.shape(i++)) == s);
  expect(ok, std::string(name) + " has shape " + shape_of(a));
}

std::vector<Pose> poses_of(const InF& a, const char* name) {
  expect(a.ndim() == 3 && a.shape(1) >= 3 && a.shape(2) == 4, std::string(name) + " must be (n, 4, 4)");
  std::vector<Pose> out(a.shape(0));
  const size_t stride = a.shape(1) * 4;
  for (size_t i = 0; i < out.size(); ++i) out[i] = pose_from_rows(a.data() + i * stride);
  return out;
}

Pose pose_of(const InF& a, const char* name) {
  expect(a.ndim() == 2 && (a.shape(0) == 4 || a.shape(0) == 3) && a.shape(1) == 4, std::string(name) + " must be (4, 4)");
  return pose_from_rows(a.data());
}

std::vector<Vec3> points_of(const InF& a, const char* name) {
  expect(a.ndim() == 2 && a.shape(1) == 3, std::string(name) + " must be (n, 3)");
  std::vector<Vec3> out(a.shape(0));
  for (size_t i = 0; i < out.size(); ++i) out[i] = {a.data()[3 * i], a.data()[3 * i + 1], a.data()[3 * i + 2]};
  return out;
}

// points_of, every coordinate checked finite (`what` names them in the error).
std::vector<Vec3> finite_points_of(const InF& a, const char* name, const char* what) {
  for (size_t i = 0; i < a.size(); ++i) expect(std::isfinite(a.data()[i]), what);
  return points_of(a, name);
}

// Centres (n, 3) of spheres of radius r, checked: finite, r finite and >= 0.
void expect_spheres(const InF& c, double r) {
  expect(std::isfinite(r) && r >= 0.0, "sphere radius must be finite and >= 0");
  expect(c.ndim() == 2 && c.shape(1) == 3, "centres must be (n, 3)");
  expect(std::all_of(c.data(), c.data() + c.size(), [](double v) { return std::isfinite(v); }),
         "sphere centres must be finite");
}

std::vector<Vec3> sphere_centres(const InF& c, double r) {
  expect_spheres(c, r);
  return points_of(c, "centres");
}

std::vector<int32_t> ints_of(const InI& a) { return std::vector<int32_t>(a.data(), a.data() + a.size()); }
std::vector<double> doubles_of(const InF& a) { return std::vector<double>(a.data(), a.data() + a.size()); }

// (status, vertices (k,), triangles (m, 3), tolerance) of the hull of points (n, 3): status 0 a
// solid hull, 1 flatter than the tolerance, 2 no consistent hull up to max_tolerance [m].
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
  return nb::make_tuple(static_cast<int>(h.status), v.to_numpy(), t.to_numpy(), h.tolerance);
}

std::vector<BodyPair> pairs_of(const InI& a, const char* name) {
  expect(a.size() == 0 || (a.ndim() == 2 && a.shape(1) == 2), std::string(name) + " must be (n, 2)");
  std::vector<BodyPair> out(a.size() / 2);
  for (size_t i = 0; i < out.size(); ++i) out[i] = {a.data()[2 * i], a.data()[2 * i + 1]};
  return out;
}

nb::object vec3(Vec3 v) {
  Output<double> o({3});
  o.data()[0] = v.x, o.data()[1] = v.y, o.data()[2] = v.z;
  return o.to_numpy();
}

// A read-only (3,) array, for frozen results.
nb::object frozen_vec3(Vec3 v) {
  Output<double> o({3});
  o.data()[0] = v.x, o.data()[1] = v.y, o.data()[2] = v.z;
  return o.to_frozen();
}

// ---------------------------------------------------------------- kinematics

KinematicTree make_tree(const InI& order, const InI& parent, const InI& kind, const InI& qidx, const InF& origin,
                        const InF& axis, const InF& mult, const InF& offset, int n_dof) {
  KinematicTree k;
  k.n_links = static_cast<int>(order.size());
  k.n_dof = n_dof;
  k.order = ints_of(order);
  k.parent = ints_of(parent);
  k.kind = ints_of(kind);
  k.qidx = ints_of(qidx);
  k.origin = poses_of(origin, "origin");
  k.axis = points_of(axis, "axis");
  k.mult = doubles_of(mult);
  k.offset = doubles_of(offset);
  k.validate();
  return k;
}

// Link poses of Q into `out`, or (None) into a new array, which is returned.
nb::object fk(const KinematicTree& k, const InF& Q, std::optional<OutF> out, int threads, bool stream) {
  const int64_t N = Q.ndim() == 2 ? static_cast<int64_t>(Q.shape(0)) : -1;
  expect_shape(Q, {N, k.n_dof}, "Q");
  std::optional<Output<double>> poses;
  if (out)
    expect_shape(*out, {N, k.n_links, 4, 4}, "out");
  else
    poses.emplace(std::initializer_list<size_t>{static_cast<size_t>(N), static_cast<size_t>(k.n_links), 4, 4});
  double* data = out ? out->data() : poses->data();
  const bool aligned = reinterpret_cast<uintptr_t>(data) % 16 == 0;
  {
    nb::gil_scoped_release release;
    fk_batch(k, Q.data(), N, threads, stream && aligned, data);
  }
  return poses ? poses->to_numpy() : nb::none();
}

nb::tuple points_and_jacobians(const KinematicTree& k, const InF& Q, const InI& links, const InF& points, int threads) {
  const int64_t N = Q.ndim() == 2 ? static_cast<int64_t>(Q.shape(0)) : -1;
  expect_shape(Q, {N, k.n_dof}, "Q");
  const int K = static_cast<int>(links.size());
  expect(points.ndim() == 3 && (points.shape(0) == 1 || static_cast<int64_t>(points.shape(0)) == N) &&
             points.shape(1) == static_cast<size_t>(K) && points.shape(2) == 3,
         "points must be (1 | N, K, 3)");
  for (int i = 0; i < K; ++i) expect(links.data()[i] >= 0 && links.data()[i] < k.n_links, "link index out of range");
  Output<double> pos({static_cast<size_t>(N), static_cast<size_t>(K), 3});
  Output<double> jac({static_cast<size_t>(N), static_cast<size_t>(K), 3, static_cast<size_t>(k.n_dof)});
  {
    nb::gil_scoped_release release;
    point_jacobian_batch(k, Q.data(), N, links.data(), K, points.data(), points.shape(0) == 1, threads, pos.data(),
                         jac.data());
  }
  return nb::make_tuple(pos.to_numpy(), jac.to_numpy());
}

// ---------------------------------------------------------------- bodies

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

// ---------------------------------------------------------------- world

struct WorldHandle {
  std::shared_ptr<CollisionWorld> world;
  std::vector<double> lo, hi;  // per-joint bounds every configuration must lie within

  JointBounds bounds() const { return {lo.data(), hi.data()}; }
  int n_dof() const { return world->kin.n_dof; }

  int64_t rows(const InF& Q) const {
    expect(Q.ndim() == 2 && static_cast<int>(Q.shape(1)) == n_dof(), "Q must be (N, n_dof), got " + shape_of(Q));
    return static_cast<int64_t>(Q.shape(0));
  }
  void check_shape(const InF& q) const {
    expect(q.ndim() == 1 && static_cast<int>(q.shape(0)) == n_dof(), "q must be (n_dof,), got " + shape_of(q));
  }
};

Scope scope_of(int s) {
  expect(s >= 0 && s <= 2, "scope must be 0 (all), 1 (self) or 2 (world)");
  return static_cast<Scope>(s);
}

WorldHandle make_world(const KinematicTree& k, const BodySet& robot, const InI& body_link, const InI& self_pairs,
                       const InF& lo, const InF& hi) {
  expect(lo.size() == static_cast<size_t>(k.n_dof) && hi.size() == lo.size(), "bounds must have n_dof values");
  return {std::make_shared<CollisionWorld>(k, robot, ints_of(body_link), pairs_of(self_pairs, "self_pairs")), doubles_of(lo),
          doubles_of(hi)};
}

void set_obstacles(WorldHandle& h, const std::vector<const BodySet*>& bodies, const InF& poses, const InF& speeds,
                   const std::vector<InI>& checked) {
  const size_t K = bodies.size();
  expect(speeds.size() == K && checked.size() == K, "one speed and one checked list per obstacle expected");
  std::vector<Pose> p = K ? poses_of(poses, "poses") : std::vector<Pose>();
  expect(p.size() == K, "one pose per obstacle expected");
  std::vector<Obstacle> obstacles(K);
  for (size_t k = 0; k < K; ++k) {
    expect(bodies[k] != nullptr, "obstacle bodies must not be None");
    obstacles[k].bodies = *bodies[k];
    obstacles[k].pose = p[k];
    obstacles[k].speed = speeds.data()[k];
    obstacles[k].checked = ints_of(checked[k]);
  }
  nb::gil_scoped_release release;
  h.world->set_obstacles(std::move(obstacles));
}

void move_obstacle(WorldHandle& h, int index, const InF& pose) {
  const Pose p = pose_of(pose, "pose");
  nb::gil_scoped_release release;
  h.world->move_obstacle(index, p);
}

void replace_obstacle(WorldHandle& h, int index, const BodySet& bodies) {
  nb::gil_scoped_release release;  // `bodies` is kept alive by the call and never changes
  h.world->replace_obstacle(index, bodies);
}

void replace_obstacle_spheres(WorldHandle& h, int index, const InF& centres, double radius) {
  expect_spheres(centres, radius);
  nb::gil_scoped_release release;  // `centres` is kept alive by the call
  h.world->replace_obstacle_spheres(index, centres.data(), centres.shape(0), radius);
}

void set_reach(WorldHandle& h, const InF& reach) {
  expect_shape(reach, {h.world->kin.n_links, h.world->kin.n_links}, "reach");
  std::vector<double> r = doubles_of(reach);
  nb::gil_scoped_release release;
  h.world->set_reach(std::move(r));
}

bool check_one_binding(const WorldHandle& h, const InF& q, int scope, double margin) {
  h.check_shape(q);
  return check_one(*h.world, h.bounds(), q.data(), scope_of(scope), margin);
}

nb::object check(const WorldHandle& h, const InF& Q, int scope, double margin, int threads) {
  const int64_t N = h.rows(Q);
  Output<bool> hit({static_cast<size_t>(N)});
  {
    nb::gil_scoped_release release;
    check_batch(*h.world, h.bounds(), Q.data(), N, scope_of(scope), margin, threads, hit.data());
  }
  return hit.to_numpy();
}

nb::object pair_collisions(const WorldHandle& h, const InF& Q, int scope, double margin) {
  const int64_t N = h.rows(Q);
  const Scope sc = scope_of(scope);
  Output<bool> hit({static_cast<size_t>(N), static_cast<size_t>(h.world->n_pairs(sc))});
  {
    nb::gil_scoped_release release;
    pair_collision_batch(*h.world, h.bounds(), Q.data(), N, sc, margin, hit.data());
  }
  return hit.to_numpy();
}

nb::tuple distance_one_binding(const WorldHandle& h, const InF& q, int scope) {
  h.check_shape(q);
  const Nearest n = distance_one(*h.world, h.bounds(), q.data(), scope_of(scope));
  return nb::make_tuple(n.score, n.pair, frozen_vec3(n.pa), frozen_vec3(n.pb));
}

nb::tuple min_distance(const WorldHandle& h, const InF& Q, int scope, int threads) {
  const int64_t N = h.rows(Q);
  const size_t n = static_cast<size_t>(N);
  Output<double> d({n}), pa({n, 3}), pb({n, 3});
  Output<int64_t> pair({n});
  {
    nb::gil_scoped_release release;
    min_distance_batch(*h.world, h.bounds(), Q.data(), N, scope_of(scope), threads, d.data(), pair.data(), pa.data(),
                       pb.data());
  }
  return nb::make_tuple(d.to_numpy(), pair.to_numpy(), pa.to_numpy(), pb.to_numpy());
}

nb::tuple clearance(const WorldHandle& h, const InF& Q, int scope, const InF& rates, double limit) {
  const int64_t N = h.rows(Q);
  const Scope sc = scope_of(scope);
  expect(rates.size() == static_cast<size_t>(h.world->n_pairs(sc)), "rates must have one value per pair");
  Output<double> radius({static_cast<size_t>(N)}), dmin({static_cast<size_t>(N)});
  {
    nb::gil_scoped_release release;
    clearance_batch(*h.world, h.bounds(), Q.data(), N, sc, rates.data(), limit, radius.data(), dmin.data());
  }
  return nb::make_tuple(radius.to_numpy(), dmin.to_numpy());
}

nb::tuple all_distances(const WorldHandle& h, const InF& Q, int scope, std::optional<InF> cutoff, int threads) {
  const int64_t N = h.rows(Q);
  const Scope sc = scope_of(scope);
  const size_t P = h.world->n_pairs(sc), n = static_cast<size_t>(N);
  if (cutoff) expect(cutoff->size() == P, "cutoff must have one value per pair");
  Output<double> d({n, P}), pa({n, P, 3}), pb({n, P, 3});
  {
    nb::gil_scoped_release release;
    all_distances_batch(*h.world, h.bounds(), Q.data(), N, sc, cutoff ? cutoff->data() : nullptr, threads, d.data(),
                        pa.data(), pb.data());
  }
  return nb::make_tuple(d.to_numpy(), pa.to_numpy(), pb.to_numpy());
}

void check_rows(const WorldHandle& h, const double* Q, int64_t K) {
  for (int64_t k = 0; k < K; ++k) {
    const int bad = h.bounds().first_bad(Q + k * h.n_dof(), h.n_dof());
    if (bad >= 0) throw RefusedConfiguration(k, bad);
  }
}

// `horizon` [s]: obstacles grown by their speed bound times it (see CollisionWorld).
nb::tuple segment(const WorldHandle& h, const InF& q0, const InF& q1, int scope, double padding, int64_t max_samples,
                  double horizon) {
  h.check_shape(q0);
  h.check_shape(q1);
  check_rows(h, q0.data(), 1);
  check_rows(h, q1.data(), 1);
  expect(horizon >= 0.0 && std::isfinite(horizon), "horizon must be a finite time >= 0 s");
  SegmentResult r;
  {
    nb::gil_scoped_release release;
    std::shared_lock<std::shared_mutex> lock(h.world->mutex);
    SegmentChecker checker(*h.world, scope_of(scope), padding, max_samples);
    checker.set_horizon(horizon);
    r = checker.check(q0.data(), q1.data());
  }
  return nb::make_tuple(r.free, r.t_collision, r.n_distance, r.n_boolean, r.certified, r.min_distance, r.depth);
}

// (B,) speed bound [m per unit t] of every robot body along q0 -> q1 (see SegmentChecker).
nb::object segment_body_rates(const WorldHandle& h, const InF& q0, const InF& q1) {
  h.check_shape(q0);
  h.check_shape(q1);
  check_rows(h, q0.data(), 1);
  check_rows(h, q1.data(), 1);
  Output<double> out({h.world->robot.bodies.size()});
  {
    nb::gil_scoped_release release;
    std::shared_lock<std::shared_mutex> lock(h.world->mutex);
    SegmentChecker checker(*h.world, kScopeAll, 0.0, 1);
    const std::vector<double>& rates = checker.body_rates(q0.data(), q1.data());
    std::copy(rates.begin(), rates.end(), out.data());
  }
  return out.to_numpy();
}

// Certified clearance bounds of a path (K, n_dof): (lower, upper, n_distance, n_boolean).
nb::tuple clearance_of_path(const WorldHandle& h, const InF& path, int scope, double padding, double tol,
                            int64_t max_samples) {
  const int64_t K = h.rows(path);
  expect(K >= 1, "a path needs a waypoint");
  check_rows(h, path.data(), K);
  ClearanceBounds c;
  {
    nb::gil_scoped_release release;
    std::shared_lock<std::shared_mutex> lock(h.world->mutex);
    SegmentChecker checker(*h.world, scope_of(scope), padding, max_samples);
    c = path_clearance(checker, *h.world, scope_of(scope), path.data(), static_cast<int>(K), tol);
  }
  return nb::make_tuple(c.lower, c.upper, c.n_distance, c.n_boolean);
}

// ---------------------------------------------------------------- field and planner

std::vector<Vec3> centroids_of(const WorldHandle& h, const InF& c) {
  expect(c.ndim() == 2 && c.shape(1) == 3 && static_cast<int>(c.shape(0)) == h.world->robot.size(),
         "centroids must be (robot bodies, 3)");
  return points_of(c, "centroids");
}

std::vector<char> movable_of(const WorldHandle& h, const InI& m) {
  expect(m.size() == 0 || static_cast<int>(m.size()) == h.n_dof(), "movable must have n_dof entries");
  return std::vector<char>(m.data(), m.data() + m.size());
}

struct FieldHandle {
  std::shared_ptr<CollisionWorld> world;
  Field field;
};

FieldHandle make_field_binding(const WorldHandle& h, int scope, double padding, const InF& goal, const FieldGains& gains,
                               const InF& lower, const InF& upper, const InF& centroids, const InI& movable) {
  h.check_shape(goal);
  expect(lower.size() == static_cast<size_t>(h.n_dof()) && upper.size() == lower.size(), "limits must have n_dof values");
  std::vector<Vec3> c = centroids_of(h, centroids);
  std::vector<char> m = movable_of(h, movable);
  nb::gil_scoped_release release;
  std::shared_lock<std::shared_mutex> lock(h.world->mutex);
  return {h.world, make_field(*h.world, scope_of(scope), padding, goal.data(), gains, lower.data(), upper.data(), c, m)};
}

// Values (N,) and gradients (N, n_dof) at Q (N, n_dof).
nb::tuple evaluate_field_binding(const FieldHandle& f, const InF& Q, bool repulsion_only) {
  const int n = f.world->kin.n_dof;
  expect(Q.ndim() == 2 && static_cast<int>(Q.shape(1)) == n, "Q must be (N, n_dof)");
  const size_t N = Q.shape(0);
  Output<double> value({N}), grad({N, static_cast<size_t>(n)});
  {
    nb::gil_scoped_release release;
    std::shared_lock<std::shared_mutex> lock(f.world->mutex);
    QueryScratch& s = thread_scratch(*f.world);
    for (size_t r = 0; r < N; ++r)
      value.data()[r] = evaluate_field(*f.world, f.field, Q.data() + r * n, grad.data() + r * n, s, repulsion_only);
  }
  return nb::make_tuple(value.to_numpy(), grad.to_numpy());
}

nb::dict outcome_dict(const PlanOutcome& o, int n) {
  nb::dict d;
  auto rows = [n](const std::vector<double>& v) {
    Output<double> a({v.size() / static_cast<size_t>(std::max(n, 1)), static_cast<size_t>(n)});
    std::copy(v.begin(), v.end(), a.data());
    return a.to_frozen();
  };
  d["status"] = static_cast<int>(o.status);
  d["path"] = rows(o.path);
  d["length"] = path_length(o.path, n);
  d["raw_length"] = o.raw_length;
  d["clearance_lower"] = o.clearance_lower;
  d["clearance_upper"] = o.clearance_upper;
  d["iterations"] = o.iterations;
  d["n_boolean"] = o.n_boolean;
  d["n_distance"] = o.n_distance;
  d["wall_time"] = o.wall_time;
  d["minima_met"] = o.minima_met;
  d["minima_escaped"] = o.minima_escaped;
  d["minima"] = rows(o.minima);
  d["used_sampling"] = o.used_sampling;
  d["out_of_time"] = o.out_of_time;
  d["how"] = o.how;
  d["collision_pair"] = o.collision_pair;
  d["collision_distance"] = o.collision_distance;
  return d;
}

struct Problem {
  std::vector<double> start, goal;
  PlanOptions options;
};

// Plans the problems (starts, goals (M, n_dof), seeds (M,)) on `threads` threads; outcomes in
// input order, each as planning it alone would give.
nb::list plan_batch(const WorldHandle& h, int scope, double padding, const InF& starts, const InF& goals,
                    const std::vector<uint64_t>& seeds, const InF& lower, const InF& upper, const InI& movable,
                    const InF& centroids, const PlanOptions& options, int threads) {
  const int64_t M = h.rows(starts);
  expect(h.rows(goals) == M && static_cast<int64_t>(seeds.size()) == M, "one goal and one seed per start");
  check_rows(h, starts.data(), M);
  check_rows(h, goals.data(), M);
  expect(lower.size() == static_cast<size_t>(h.n_dof()) && upper.size() == lower.size(), "limits must have n_dof values");
  const std::vector<Vec3> c = centroids_of(h, centroids);
  const std::vector<char> m = movable_of(h, movable);
  const int n = h.n_dof();
  std::vector<PlanOutcome> out(M);
  {
    nb::gil_scoped_release release;
    std::atomic<int64_t> next{0};
    const std::function<void(int)> work = [&](int) {
      for (int64_t k; (k = next.fetch_add(1)) < M;) {
        PlanOptions o = options;
        o.seed = seeds[k];
        out[k] = plan(*h.world, scope_of(scope), padding, starts.data() + k * n, goals.data() + k * n, lower.data(),
                      upper.data(), m, c, o);
      }
    };
    ThreadPool::instance().run(std::max(1, std::min<int>(threads, static_cast<int>(M))), work);
  }
  nb::list result;
  for (const PlanOutcome& o : out) result.append(outcome_dict(o, n));
  return result;
}

nb::object shortcut_binding(const WorldHandle& h, const InF& path, int scope, double padding, int attempts,
                               double min_gain, uint64_t seed, int64_t max_samples, double time_limit) {
  const int64_t K = h.rows(path);
  check_rows(h, path.data(), K);
  const int n = h.n_dof();
  std::vector<double> P(path.data(), path.data() + K * n), out;
  {
    nb::gil_scoped_release release;
    out = shortcut_path(*h.world, scope_of(scope), padding, P, attempts, min_gain, seed, max_samples, time_limit);
  }
  Output<double> a({out.size() / static_cast<size_t>(std::max(n, 1)), static_cast<size_t>(n)});
  std::copy(out.begin(), out.end(), a.data());
  return a.to_numpy();
}

// ---------------------------------------------------------------- reactive controller

struct ControllerHandle {
  std::shared_ptr<CollisionWorld> world;
  std::unique_ptr<ReactiveController> controller;
  std::vector<double> lo, hi;  // the world handle's joint bounds
};

ReactiveGoal joint_goal(const WorldHandle& h, const InF& q, double tolerance) {
  h.check_shape(q);
  ReactiveGoal g;
  g.q = doubles_of(q);
  g.joint_tolerance = tolerance;
  return g;
}

LinkGoal link_goal(const WorldHandle& h, int link, const InF& pose, bool orientation, double position_tolerance,
                   double orientation_tolerance) {
  expect(link >= 0 && link < h.world->kin.n_links, "goal link out of range");
  LinkGoal g;
  g.link = link;
  g.pose = pose_of(pose, "pose");
  g.orientation = orientation;
  g.position_tolerance = position_tolerance;
  g.orientation_tolerance = orientation_tolerance;
  return g;
}

ReactiveGoal pose_goal(const WorldHandle& h, int link, const InF& pose, bool orientation, double position_tolerance,
                       double orientation_tolerance) {
  ReactiveGoal g;
  g.is_pose = true;
  g.pose = link_goal(h, link, pose, orientation, position_tolerance, orientation_tolerance);
  return g;
}

// (q, reached): damped least squares from q0 toward the link pose, within [lower, upper].
nb::tuple solve_pose_binding(const WorldHandle& h, int link, const InF& pose, bool orientation,
                             double position_tolerance, double orientation_tolerance, const InF& q0, const InF& lower,
                             const InF& upper) {
  const LinkGoal g = link_goal(h, link, pose, orientation, position_tolerance, orientation_tolerance);
  h.check_shape(q0);
  expect(lower.size() == static_cast<size_t>(h.n_dof()) && upper.size() == lower.size(), "limits must have n_dof values");
  PoseSolution r;
  {
    nb::gil_scoped_release release;
    r = solve_pose(*h.world, g, q0.data(), lower.data(), upper.data(), {});
  }
  Output<double> q({static_cast<size_t>(h.n_dof())});
  std::copy(r.q.begin(), r.q.end(), q.data());
  return nb::make_tuple(q.to_numpy(), r.reached);
}

ControllerHandle make_controller(const WorldHandle& h, const ReactiveOptions& options, const ReactiveGoal& goal,
                                 const InF& lower, const InF& upper, const InF& max_velocity,
                                 const InF& max_acceleration, const InF& rest, const InI& movable) {
  ReactiveOptions o = options;
  o.lower = doubles_of(lower);
  o.upper = doubles_of(upper);
  o.max_velocity = doubles_of(max_velocity);
  o.max_acceleration = doubles_of(max_acceleration);
  o.rest = doubles_of(rest);
  o.movable = movable_of(h, movable);
  return {h.world, std::make_unique<ReactiveController>(h.world, std::move(o), goal), h.lo, h.hi};
}

// (q, velocity, status, clearance, pair, distance, position_error, orientation_error, joint_error,
// blend, n_boolean, n_distance) of the step from q over dt.
nb::tuple controller_step(ControllerHandle& c, const InF& q, double dt) {
  const int n = c.world->kin.n_dof;
  expect(q.ndim() == 1 && static_cast<int>(q.shape(0)) == n, "q must be (n_dof,), got " + shape_of(q));
  const int bad = JointBounds{c.lo.data(), c.hi.data()}.first_bad(q.data(), n);
  if (bad >= 0) throw RefusedConfiguration(0, bad);
  ReactiveStep r;
  {
    nb::gil_scoped_release release;
    r = c.controller->step(q.data(), dt);
  }
  Output<double> next({static_cast<size_t>(n)}), velocity({static_cast<size_t>(n)});
  std::copy(r.q.begin(), r.q.end(), next.data());
  std::copy(r.velocity.begin(), r.velocity.end(), velocity.data());
  return nb::make_tuple(next.to_frozen(), velocity.to_frozen(), static_cast<int>(r.status), r.clearance, r.pair,
                        r.distance, r.position_error, r.orientation_error, r.joint_error, r.blend, r.n_boolean,
                        r.n_distance);
}

}  // namespace

NB_MODULE(_core, m) {
  if (PyArray_ImportNumPyAPI() < 0) throw nb::python_error();
  m.doc() = "fieldplan's compiled core: kinematics, convex bodies, GJK/EPA, collision queries, motion checks.";

  nb::exception<RefusedConfiguration>(m, "RefusedConfiguration", PyExc_ValueError);

  m.attr("CONTACT_TOL") = kContactTol;
  m.attr("BLOCK") = kBlock;
  m.attr("CUBE_GRID") = kCubeGrid;
  m.attr("TREE_LEAF") = kTreeLeaf;
  m.attr("GJK_EPS_ABS") = kGjkEpsAbs;
  m.attr("GJK_EPS_REL") = kGjkEpsRel;
  m.attr("EPA_EPS_ABS") = kEpaEpsAbs;
  m.attr("EPA_EPS_REL") = kEpaEpsRel;

  m.attr("KEPT_OUTPUT_MIN_BYTES") = BufferPool::kMinBytes;
  m.attr("KEPT_OUTPUT_MAX_BYTES") = BufferPool::kMaxKeptBytes;
  m.def("kept_output_bytes", [] { return BufferPool::instance().kept_bytes(); },
        "Bytes of freed outputs the core keeps for reuse (outputs from KEPT_OUTPUT_MIN_BYTES on; at most "
        "KEPT_OUTPUT_MAX_BYTES in all).");
  m.def("num_threads", [] { return ThreadPool::instance().size(); }, "Threads a parallel query uses.");
  m.def("set_num_threads", [](int n) {
    expect(n >= 1, "the thread count must be >= 1");
    nb::gil_scoped_release release;
    ThreadPool::instance().resize(n);
  }, "n"_a);

  nb::class_<KinematicTree>(m, "KinematicTree")
      .def(nb::new_(&make_tree), "order"_a, "parent"_a, "kind"_a, "qidx"_a, "origin"_a, "axis"_a, "mult"_a,
           "offset"_a, "n_dof"_a)
      .def_ro("n_links", &KinematicTree::n_links)
      .def_ro("n_dof", &KinematicTree::n_dof)
      .def("fk", &fk, "Q"_a, "out"_a.none(), "threads"_a, "stream"_a)
      .def("points_and_jacobians", &points_and_jacobians, "Q"_a, "links"_a, "points"_a, "threads"_a);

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

  nb::class_<WorldHandle>(m, "CollisionWorld")
      .def(nb::new_(&make_world), "kinematics"_a, "robot"_a, "body_link"_a, "self_pairs"_a, "lower"_a, "upper"_a)
      .def("set_obstacles", &set_obstacles, "bodies"_a, "poses"_a, "speeds"_a, "checked"_a)
      .def("move_obstacle", &move_obstacle, "index"_a, "pose"_a)
      .def("replace_obstacle", &replace_obstacle, "index"_a, "bodies"_a)
      .def("replace_obstacle_spheres", &replace_obstacle_spheres, "index"_a, "centres"_a, "radius"_a)
      .def("set_reach", &set_reach, "reach"_a)
      .def("n_pairs", [](const WorldHandle& h, int scope) { return h.world->n_pairs(scope_of(scope)); })
      .def("check_one", &check_one_binding, "q"_a, "scope"_a, "margin"_a)
      .def("check", &check, "Q"_a, "scope"_a, "margin"_a, "threads"_a)
      .def("pair_collisions", &pair_collisions, "Q"_a, "scope"_a, "margin"_a)
      .def("distance_one", &distance_one_binding, "q"_a, "scope"_a)
      .def("min_distance", &min_distance, "Q"_a, "scope"_a, "threads"_a)
      .def("clearance", &clearance, "Q"_a, "scope"_a, "rates"_a, "limit"_a)
      .def("all_distances", &all_distances, "Q"_a, "scope"_a, "cutoff"_a.none(), "threads"_a)
      .def("segment", &segment, "q0"_a, "q1"_a, "scope"_a, "padding"_a, "max_samples"_a, "horizon"_a = 0.0)
      .def("segment_body_rates", &segment_body_rates, "q0"_a, "q1"_a)
      .def("path_clearance", &clearance_of_path, "path"_a, "scope"_a, "padding"_a, "tol"_a, "max_samples"_a)
      .def("shortcut", &shortcut_binding, "path"_a, "scope"_a, "padding"_a, "attempts"_a, "min_gain"_a, "seed"_a,
           "max_samples"_a, "time_limit"_a)
      .def("plan", &plan_batch, "scope"_a, "padding"_a, "starts"_a, "goals"_a, "seeds"_a, "lower"_a, "upper"_a,
           "movable"_a, "centroids"_a, "options"_a, "threads"_a);

  nb::class_<ReactiveGoal>(m, "ReactiveGoal");
  m.def("joint_goal", &joint_goal, "world"_a, "q"_a, "tolerance"_a);
  m.def("pose_goal", &pose_goal, "world"_a, "link"_a, "pose"_a, "orientation"_a, "position_tolerance"_a,
        "orientation_tolerance"_a);
  m.def("solve_pose", &solve_pose_binding, "world"_a, "link"_a, "pose"_a, "orientation"_a, "position_tolerance"_a,
        "orientation_tolerance"_a, "q0"_a, "lower"_a, "upper"_a);

  nb::class_<ReactiveOptions>(m, "ReactiveOptions")
      .def(nb::init<>())
      .def_prop_rw(
          "scope", [](const ReactiveOptions& o) { return static_cast<int>(o.scope); },
          [](ReactiveOptions& o, int s) { o.scope = scope_of(s); })
      .def_rw("padding", &ReactiveOptions::padding)
      .def_rw("gain", &ReactiveOptions::gain)
      .def_rw("approach_speed", &ReactiveOptions::approach_speed)
      .def_rw("influence", &ReactiveOptions::influence)
      .def_rw("safety_distance", &ReactiveOptions::safety_distance)
      .def_rw("anticipation", &ReactiveOptions::anticipation)
      .def_rw("damping", &ReactiveOptions::damping)
      .def_rw("null_gain", &ReactiveOptions::null_gain)
      .def_rw("stall_speed", &ReactiveOptions::stall_speed)
      .def_rw("stall_time", &ReactiveOptions::stall_time)
      .def_rw("max_samples", &ReactiveOptions::max_samples);

  nb::class_<ControllerHandle>(m, "ReactiveController")
      .def(nb::new_(&make_controller), "world"_a, "options"_a, "goal"_a, "lower"_a, "upper"_a, "max_velocity"_a,
           "max_acceleration"_a, "rest"_a, "movable"_a)
      .def("step", &controller_step, "q"_a, "dt"_a)
      .def("set_goal", [](ControllerHandle& c, const ReactiveGoal& g) { c.controller->set_goal(g); }, "goal"_a)
      .def("reset", [](ControllerHandle& c) { c.controller->reset(); })
      .def_prop_ro("velocity", [](const ControllerHandle& c) { return c.controller->velocity(); });

  nb::class_<FieldGains>(m, "FieldGains")
      .def(nb::init<>())
      .def_rw("attractive", &FieldGains::attractive)
      .def_rw("repulsive", &FieldGains::repulsive)
      .def_rw("influence", &FieldGains::influence)
      .def_rw("floor", &FieldGains::floor)
      .def_rw("limit", &FieldGains::limit)
      .def_rw("limit_margin", &FieldGains::limit_margin)
      .def_rw("goal_relief", &FieldGains::goal_relief);

  nb::class_<FieldHandle>(m, "Field")
      .def(nb::new_(&make_field_binding), "world"_a, "scope"_a, "padding"_a, "goal"_a, "gains"_a, "lower"_a,
           "upper"_a, "centroids"_a, "movable"_a)
      .def("evaluate", &evaluate_field_binding, "Q"_a, "repulsion_only"_a = false)
      .def_prop_ro("influence", [](const FieldHandle& f) { return f.field.influence; })
      .def_prop_ro("margin_lo", [](const FieldHandle& f) { return f.field.margin_lo; })
      .def_prop_ro("margin_hi", [](const FieldHandle& f) { return f.field.margin_hi; });

  nb::class_<PlanOptions>(m, "PlanOptions")
      .def(nb::init<>())
      .def_rw("step_size", &PlanOptions::step_size)
      .def_rw("min_step", &PlanOptions::min_step)
      .def_rw("max_iterations", &PlanOptions::max_iterations)
      .def_rw("time_limit", &PlanOptions::time_limit)
      .def_rw("smoothing", &PlanOptions::smoothing)
      .def_rw("shortcut_attempts", &PlanOptions::shortcut_attempts)
      .def_rw("field", &PlanOptions::field)
      .def_rw("stall_window", &PlanOptions::stall_window)
      .def_rw("connect_radius", &PlanOptions::connect_radius)
      .def_rw("connect_every", &PlanOptions::connect_every)
      .def_rw("escape_attempts", &PlanOptions::escape_attempts)
      .def_rw("random_walk_length", &PlanOptions::random_walk_length)
      .def_rw("walk_step", &PlanOptions::walk_step)
      .def_rw("backtrack_after", &PlanOptions::backtrack_after)
      .def_rw("sampling", &PlanOptions::sampling)
      .def_rw("rrt_range", &PlanOptions::rrt_range)
      .def_rw("sampling_bounds", &PlanOptions::sampling_bounds)
      .def_rw("max_samples", &PlanOptions::max_samples)
      .def_rw("clearance_tol", &PlanOptions::clearance_tol);
}
