// The reactive controller, its goals and options.
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <memory>
#include <vector>

#include "bindings/bind.hpp"
#include "bindings/convert.hpp"
#include "bindings/link_goal.hpp"
#include "bindings/world_handle.hpp"
#include "collision/batch.hpp"
#include "reactive/reactive.hpp"

namespace fieldplan::bindings {

using namespace nb::literals;

namespace {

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

// A joint reference: breaks (M + 1,), coefficients (M, 4, n_dof), ending at `end` (n_dof,).
ReactiveGoal trajectory_goal(const WorldHandle& h, const InF& breaks, const InF& coefficients, const InF& end,
                             double tolerance) {
  ReactiveGoal g = joint_goal(h, end, tolerance);
  const size_t n = static_cast<size_t>(h.world->kin.n_dof);
  expect(breaks.ndim() == 1 && breaks.shape(0) >= 2, "breaks must be (M + 1,) with M >= 1, got " + shape_of(breaks));
  expect(coefficients.ndim() == 3 && coefficients.shape(0) == breaks.shape(0) - 1 && coefficients.shape(1) == 4 &&
             coefficients.shape(2) == n,
         "coefficients must be (M, 4, n_dof), got " + shape_of(coefficients));
  g.reference = std::make_shared<const JointReference>(doubles_of(breaks), doubles_of(coefficients), g.q);
  return g;
}

ReactiveGoal pose_goal(const WorldHandle& h, int link, const InF& pose, bool orientation, double position_tolerance,
                       double orientation_tolerance) {
  ReactiveGoal g;
  g.is_pose = true;
  g.pose = link_goal(h, link, pose, orientation, position_tolerance, orientation_tolerance);
  return g;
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
// blend, n_boolean, n_distance, horizon, separation, protective_distance, speed_scale, backup) of
// the step from q over dt.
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
  return nb::make_tuple(next.to_frozen(), velocity.to_frozen(), r.status, r.clearance, r.pair,
                        r.distance, r.position_error, r.orientation_error, r.joint_error, r.blend, r.n_boolean,
                        r.n_distance, r.horizon, r.separation, r.protective_distance, r.speed_scale,
                        r.backup);
}

}  // namespace

void bind_reactive(nb::module_& m) {
  nb::enum_<ReactiveStatus>(m, "ReactiveStatus")
      .value("MOVING", ReactiveStatus::kMoving)
      .value("REACHED", ReactiveStatus::kReached)
      .value("BLOCKED", ReactiveStatus::kBlocked)
      .value("LOCAL_MINIMUM", ReactiveStatus::kLocalMinimum)
      .value("EVADING", ReactiveStatus::kEvading);

  nb::enum_<ReactiveRule>(m, "ReactiveRule")
      .value("BACKUP", ReactiveRule::kBackup)
      .value("STOP", ReactiveRule::kStop)
      .value("NONE", ReactiveRule::kNone);

  nb::class_<ReactiveGoal>(m, "ReactiveGoal");
  m.def("joint_goal", &joint_goal, "world"_a, "q"_a, "tolerance"_a);
  m.def("trajectory_goal", &trajectory_goal, "world"_a, "breaks"_a, "coefficients"_a, "end"_a, "tolerance"_a);
  m.def("pose_goal", &pose_goal, "world"_a, "link"_a, "pose"_a, "orientation"_a, "position_tolerance"_a,
        "orientation_tolerance"_a);

  // A default-constructed one holds the defaults the Python API shows; the per-joint vectors are
  // the controller's arguments instead.
  nb::class_<ReactiveOptions>(m, "ReactiveOptions")
      .def(nb::init<>())
      .def_rw("scope", &ReactiveOptions::scope)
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
      .def_rw("max_samples", &ReactiveOptions::max_samples)
      .def_rw("rule", &ReactiveOptions::rule)
      .def_rw("backup_horizon", &ReactiveOptions::backup_horizon)
      .def_rw("tracking_tolerance", &ReactiveOptions::tracking_tolerance);

  nb::class_<ControllerHandle>(m, "ReactiveController")
      .def(nb::new_(&make_controller), "world"_a, "options"_a, "goal"_a, "lower"_a, "upper"_a, "max_velocity"_a,
           "max_acceleration"_a, "rest"_a, "movable"_a)
      .def("step", &controller_step, "q"_a, "dt"_a)
      .def("set_goal", [](ControllerHandle& c, const ReactiveGoal& g) { c.controller->set_goal(g); }, "goal"_a)
      .def("reset", [](ControllerHandle& c) { c.controller->reset(); })
      .def_prop_ro("velocity", [](const ControllerHandle& c) { return c.controller->velocity(); })
      .def_prop_ro("reference_time", [](const ControllerHandle& c) { return c.controller->reference_time(); });
}

}  // namespace fieldplan::bindings
