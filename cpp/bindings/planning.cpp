// The workspace field, plans and shortcuts, and link poses by inverse kinematics.
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <mutex>
#include <shared_mutex>

#include "bindings/bind.hpp"
#include "bindings/convert.hpp"
#include "bindings/link_goal.hpp"
#include "bindings/world_handle.hpp"
#include "planning/field.hpp"
#include "planning/inverse_kinematics.hpp"
#include "planning/joint_path.hpp"
#include "planning/planner.hpp"
#include "planning/shortcut.hpp"
#include "util/threads.hpp"

namespace fieldplan::bindings {

using namespace nb::literals;

namespace {

std::vector<Vec3> centroids_of(const WorldHandle& h, const InF& c) {
  expect(c.ndim() == 2 && c.shape(1) == 3 && static_cast<int>(c.shape(0)) == h.world->robot.size(),
         "centroids must be (robot bodies, 3)");
  return points_of(c, "centroids");
}

struct FieldHandle {
  std::shared_ptr<CollisionWorld> world;
  Field field;
};

FieldHandle make_field_binding(const WorldHandle& h, Scope scope, double padding, const InF& goal, const FieldGains& gains,
                               const InF& lower, const InF& upper, const InF& centroids, const InI& movable) {
  h.check_shape(goal);
  expect(lower.size() == static_cast<size_t>(h.n_dof()) && upper.size() == lower.size(), "limits must have n_dof values");
  std::vector<Vec3> c = centroids_of(h, centroids);
  std::vector<char> m = movable_of(h, movable);
  nb::gil_scoped_release release;
  std::shared_lock<std::shared_mutex> lock(h.world->mutex);
  return {h.world, make_field(*h.world, scope, padding, goal.data(), gains, lower.data(), upper.data(), c, m)};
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
  d["status"] = nb::cast(o.status);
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
  nb::dict seconds, queries;
  for (int k = 0; k < kStageCount; ++k) {
    seconds[kStageNames[k]] = o.stage_seconds[k];
    queries[kStageNames[k]] = o.stage_queries[k];
  }
  d["stage_seconds"] = seconds;
  d["stage_queries"] = queries;
  return d;
}

// Plans the problems (starts, goals (M, n_dof), seeds (M,)) on `threads` threads; outcomes in
// input order, each as planning it alone would give.
nb::list plan_batch(const WorldHandle& h, Scope scope, double padding, const InF& starts, const InF& goals,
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
        out[k] = plan(*h.world, scope, padding, starts.data() + k * n, goals.data() + k * n, lower.data(),
                      upper.data(), m, c, o);
      }
    };
    ThreadPool::instance().run(std::max(1, std::min<int>(threads, static_cast<int>(M))), work);
  }
  nb::list result;
  for (const PlanOutcome& o : out) result.append(outcome_dict(o, n));
  return result;
}

nb::object shortcut_binding(const WorldHandle& h, const InF& path, Scope scope, double padding, int attempts,
                               double min_gain, uint64_t seed, int64_t max_samples, double time_limit) {
  const int64_t K = h.rows(path);
  check_rows(h, path.data(), K);
  const int n = h.n_dof();
  std::vector<double> P(path.data(), path.data() + K * n), out;
  {
    nb::gil_scoped_release release;
    out = shortcut_path(*h.world, scope, padding, P, attempts, min_gain, seed, max_samples, time_limit);
  }
  Output<double> a({out.size() / static_cast<size_t>(std::max(n, 1)), static_cast<size_t>(n)});
  std::copy(out.begin(), out.end(), a.data());
  return a.to_numpy();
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

}  // namespace

void bind_planning(nb::module_& m) {
  nb::enum_<PlanStatus>(m, "PlanStatus")
      .value("SUCCESS", PlanStatus::kSuccess)
      .value("START_IN_COLLISION", PlanStatus::kStartInCollision)
      .value("GOAL_IN_COLLISION", PlanStatus::kGoalInCollision)
      .value("LOCAL_MINIMUM", PlanStatus::kLocalMinimum)
      .value("BUDGET_EXHAUSTED", PlanStatus::kBudgetExhausted);

  // Option structs: a default-constructed one holds the defaults the Python API shows.
  nb::class_<FieldGains>(m, "FieldGains")
      .def(nb::init<>())
      .def_rw("attractive", &FieldGains::attractive)
      .def_rw("repulsive", &FieldGains::repulsive)
      .def_rw("influence", &FieldGains::influence)
      .def_rw("floor", &FieldGains::floor)
      .def_rw("limit", &FieldGains::limit)
      .def_rw("limit_margin", &FieldGains::limit_margin)
      .def_rw("goal_relief", &FieldGains::goal_relief);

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
      .def_rw("descent", &PlanOptions::descent)
      .def_rw("sampling", &PlanOptions::sampling)
      .def_rw("rrt_range", &PlanOptions::rrt_range)
      .def_rw("sampling_bounds", &PlanOptions::sampling_bounds)
      .def_rw("max_samples", &PlanOptions::max_samples)
      .def_rw("clearance_tol", &PlanOptions::clearance_tol);

  nb::class_<FieldHandle>(m, "Field")
      .def(nb::new_(&make_field_binding), "world"_a, "scope"_a, "padding"_a, "goal"_a, "gains"_a, "lower"_a,
           "upper"_a, "centroids"_a, "movable"_a)
      .def("evaluate", &evaluate_field_binding, "Q"_a, "repulsion_only"_a = false)
      .def_prop_ro("influence", [](const FieldHandle& f) { return f.field.influence; })
      .def_prop_ro("margin_lo", [](const FieldHandle& f) { return f.field.margin_lo; })
      .def_prop_ro("margin_hi", [](const FieldHandle& f) { return f.field.margin_hi; });

  m.def("shortcut", &shortcut_binding, "world"_a, "path"_a, "scope"_a, "padding"_a, "attempts"_a, "min_gain"_a,
        "seed"_a, "max_samples"_a, "time_limit"_a);
  m.def("plan", &plan_batch, "world"_a, "scope"_a, "padding"_a, "starts"_a, "goals"_a, "seeds"_a, "lower"_a,
        "upper"_a, "movable"_a, "centroids"_a, "options"_a, "threads"_a);
  m.def("solve_pose", &solve_pose_binding, "world"_a, "link"_a, "pose"_a, "orientation"_a, "position_tolerance"_a,
        "orientation_tolerance"_a, "q0"_a, "lower"_a, "upper"_a);
}

}  // namespace fieldplan::bindings
