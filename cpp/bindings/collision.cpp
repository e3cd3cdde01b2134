// CollisionWorld: a checker's native state, its queries over one or many configurations, and
// certified motions.
#include <nanobind/stl/optional.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <mutex>
#include <optional>
#include <shared_mutex>

#include "bindings/bind.hpp"
#include "bindings/convert.hpp"
#include "bindings/world_handle.hpp"
#include "collision/batch.hpp"
#include "collision/motion.hpp"
#include "collision/queries.hpp"
#include "collision/world.hpp"

namespace fieldplan::bindings {

using namespace nb::literals;

namespace {

std::vector<BodyPair> pairs_of(const InI& a, const char* name) {
  expect(a.size() == 0 || (a.ndim() == 2 && a.shape(1) == 2), std::string(name) + " must be (n, 2)");
  std::vector<BodyPair> out(a.size() / 2);
  for (size_t i = 0; i < out.size(); ++i) out[i] = {a.data()[2 * i], a.data()[2 * i + 1]};
  return out;
}

WorldHandle make_world(const KinematicTree& k, const BodySet& robot, const InI& body_link, const InI& self_pairs,
                       const InF& lo, const InF& hi) {
  expect(lo.size() == static_cast<size_t>(k.n_dof) && hi.size() == lo.size(), "bounds must have n_dof values");
  return {std::make_shared<CollisionWorld>(k, robot, ints_of(body_link), pairs_of(self_pairs, "self_pairs")), doubles_of(lo),
          doubles_of(hi)};
}

void set_obstacles(WorldHandle& h, const std::vector<const BodySet*>& bodies, const InF& poses, const InF& speeds,
                   const InF& accelerations, const std::vector<InI>& checked) {
  const size_t K = bodies.size();
  expect(speeds.size() == K && accelerations.size() == K && checked.size() == K,
         "one speed, one acceleration and one checked list per obstacle expected");
  std::vector<Pose> p = K ? poses_of(poses, "poses") : std::vector<Pose>();
  expect(p.size() == K, "one pose per obstacle expected");
  std::vector<Obstacle> obstacles(K);
  for (size_t k = 0; k < K; ++k) {
    expect(bodies[k] != nullptr, "obstacle bodies must not be None");
    obstacles[k].bodies = *bodies[k];
    obstacles[k].pose = p[k];
    obstacles[k].speed = speeds.data()[k];
    obstacles[k].acceleration = accelerations.data()[k];
    obstacles[k].checked = ints_of(checked[k]);
  }
  nb::gil_scoped_release release;
  h.world->set_obstacles(std::move(obstacles));
}

// velocity: a tracker's (3,) [m/s], or None.
void move_obstacle(WorldHandle& h, int index, const InF& pose, std::optional<InF> velocity) {
  const Pose p = pose_of(pose, "pose");
  Vec3 v;
  if (velocity) {
    expect(velocity->ndim() == 1 && velocity->shape(0) == 3, "velocity must be (3,)");
    v = {velocity->data()[0], velocity->data()[1], velocity->data()[2]};
  }
  nb::gil_scoped_release release;
  h.world->move_obstacle(index, p, velocity ? &v : nullptr);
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

bool check_one_binding(const WorldHandle& h, const InF& q, Scope scope, double margin) {
  h.check_shape(q);
  return check_one(*h.world, h.bounds(), q.data(), scope, margin);
}

nb::object check(const WorldHandle& h, const InF& Q, Scope scope, double margin, int threads) {
  const int64_t N = h.rows(Q);
  Output<bool> hit({static_cast<size_t>(N)});
  {
    nb::gil_scoped_release release;
    check_batch(*h.world, h.bounds(), Q.data(), N, scope, margin, threads, hit.data());
  }
  return hit.to_numpy();
}

nb::object pair_collisions(const WorldHandle& h, const InF& Q, Scope scope, double margin) {
  const int64_t N = h.rows(Q);
  Output<bool> hit({static_cast<size_t>(N), static_cast<size_t>(h.world->n_pairs(scope))});
  {
    nb::gil_scoped_release release;
    pair_collision_batch(*h.world, h.bounds(), Q.data(), N, scope, margin, hit.data());
  }
  return hit.to_numpy();
}

nb::tuple distance_one_binding(const WorldHandle& h, const InF& q, Scope scope) {
  h.check_shape(q);
  const Nearest n = distance_one(*h.world, h.bounds(), q.data(), scope);
  return nb::make_tuple(n.score, n.pair, frozen_vec3(n.pa), frozen_vec3(n.pb));
}

nb::tuple min_distance(const WorldHandle& h, const InF& Q, Scope scope, int threads) {
  const int64_t N = h.rows(Q);
  const size_t n = static_cast<size_t>(N);
  Output<double> d({n}), pa({n, 3}), pb({n, 3});
  Output<int64_t> pair({n});
  {
    nb::gil_scoped_release release;
    min_distance_batch(*h.world, h.bounds(), Q.data(), N, scope, threads, d.data(), pair.data(), pa.data(),
                       pb.data());
  }
  return nb::make_tuple(d.to_numpy(), pair.to_numpy(), pa.to_numpy(), pb.to_numpy());
}

nb::tuple clearance(const WorldHandle& h, const InF& Q, Scope scope, const InF& rates, double limit) {
  const int64_t N = h.rows(Q);
  expect(rates.size() == static_cast<size_t>(h.world->n_pairs(scope)), "rates must have one value per pair");
  Output<double> radius({static_cast<size_t>(N)}), dmin({static_cast<size_t>(N)});
  {
    nb::gil_scoped_release release;
    clearance_batch(*h.world, h.bounds(), Q.data(), N, scope, rates.data(), limit, radius.data(), dmin.data());
  }
  return nb::make_tuple(radius.to_numpy(), dmin.to_numpy());
}

nb::tuple all_distances(const WorldHandle& h, const InF& Q, Scope scope, std::optional<InF> cutoff, int threads) {
  const int64_t N = h.rows(Q);
  const size_t P = h.world->n_pairs(scope), n = static_cast<size_t>(N);
  if (cutoff) expect(cutoff->size() == P, "cutoff must have one value per pair");
  Output<double> d({n, P}), pa({n, P, 3}), pb({n, P, 3});
  {
    nb::gil_scoped_release release;
    all_distances_batch(*h.world, h.bounds(), Q.data(), N, scope, cutoff ? cutoff->data() : nullptr, threads, d.data(),
                        pa.data(), pb.data());
  }
  return nb::make_tuple(d.to_numpy(), pa.to_numpy(), pb.to_numpy());
}

// `horizon` [s]: obstacles grown by their speed bound times it (see CollisionWorld).
nb::tuple segment(const WorldHandle& h, const InF& q0, const InF& q1, Scope scope, double padding, int64_t max_samples,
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
    SegmentChecker checker(*h.world, scope, padding, max_samples);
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
nb::tuple clearance_of_path(const WorldHandle& h, const InF& path, Scope scope, double padding, double tol,
                            int64_t max_samples) {
  const int64_t K = h.rows(path);
  expect(K >= 1, "a path needs a waypoint");
  check_rows(h, path.data(), K);
  ClearanceBounds c;
  {
    nb::gil_scoped_release release;
    std::shared_lock<std::shared_mutex> lock(h.world->mutex);
    SegmentChecker checker(*h.world, scope, padding, max_samples);
    c = path_clearance(checker, *h.world, scope, path.data(), static_cast<int>(K), tol);
  }
  return nb::make_tuple(c.lower, c.upper, c.n_distance, c.n_boolean);
}

// (begin (B + 1,), centres (S, 3) [m] in the body frames, radii (S,) [m]): the robot bodies' sphere
// covers the world checks before the exact tests (see collision/sphere_cover.hpp).
nb::tuple robot_sphere_covers(const WorldHandle& h) {
  const SphereCovers& c = h.world->robot_cover;
  Output<int32_t> begin({c.begin.size()});
  Output<double> centre({c.centre.size(), size_t{3}}), radius({c.radius.size()});
  std::copy(c.begin.begin(), c.begin.end(), begin.data());
  for (size_t k = 0; k < c.centre.size(); ++k) {
    centre.data()[3 * k] = c.centre[k].x, centre.data()[3 * k + 1] = c.centre[k].y, centre.data()[3 * k + 2] = c.centre[k].z;
    radius.data()[k] = c.radius[k];
  }
  return nb::make_tuple(begin.to_numpy(), centre.to_numpy(), radius.to_numpy());
}

}  // namespace

void bind_collision(nb::module_& m) {
  nb::exception<RefusedConfiguration>(m, "RefusedConfiguration", PyExc_ValueError);

  // Which pairs a query covers: every one, the robot's own, or the robot's with obstacles.
  nb::enum_<Scope>(m, "Scope").value("ALL", kScopeAll).value("SELF", kScopeSelf).value("WORLD", kScopeWorld);

  nb::class_<WorldHandle>(m, "CollisionWorld")
      .def(nb::new_(&make_world), "kinematics"_a, "robot"_a, "body_link"_a, "self_pairs"_a, "lower"_a, "upper"_a)
      .def("set_obstacles", &set_obstacles, "bodies"_a, "poses"_a, "speeds"_a, "accelerations"_a, "checked"_a)
      .def("move_obstacle", &move_obstacle, "index"_a, "pose"_a, "velocity"_a.none())
      .def("replace_obstacle", &replace_obstacle, "index"_a, "bodies"_a)
      .def("replace_obstacle_spheres", &replace_obstacle_spheres, "index"_a, "centres"_a, "radius"_a)
      .def("set_reach", &set_reach, "reach"_a)
      .def("sphere_covers", &robot_sphere_covers)
      .def("n_pairs", [](const WorldHandle& h, Scope scope) { return h.world->n_pairs(scope); }, "scope"_a)
      .def("check_one", &check_one_binding, "q"_a, "scope"_a, "margin"_a)
      .def("check", &check, "Q"_a, "scope"_a, "margin"_a, "threads"_a)
      .def("pair_collisions", &pair_collisions, "Q"_a, "scope"_a, "margin"_a)
      .def("distance_one", &distance_one_binding, "q"_a, "scope"_a)
      .def("min_distance", &min_distance, "Q"_a, "scope"_a, "threads"_a)
      .def("clearance", &clearance, "Q"_a, "scope"_a, "rates"_a, "limit"_a)
      .def("all_distances", &all_distances, "Q"_a, "scope"_a, "cutoff"_a.none(), "threads"_a)
      .def("segment", &segment, "q0"_a, "q1"_a, "scope"_a, "padding"_a, "max_samples"_a, "horizon"_a = 0.0)
      .def("segment_body_rates", &segment_body_rates, "q0"_a, "q1"_a)
      .def("path_clearance", &clearance_of_path, "path"_a, "scope"_a, "padding"_a, "tol"_a, "max_samples"_a);
}

}  // namespace fieldplan::bindings
