// The planner: descent on the workspace field with step control, randomized escapes from local
// minima with backtracking (Barraquand & Latombe), an RRT-Connect bridge from the explored tree
// (Kuffner & LaValle), certified shortcut smoothing, and the certified clearance of the result.
// Every edge of a returned path is certified free by SegmentChecker (bridge edges lazily, once
// they join the trees; shortcuts lazily, by the clearance pass); all randomness comes from the seed.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "planning/field.hpp"
#include "collision/motion.hpp"
#include "util/random.hpp"
#include "collision/world.hpp"

namespace fieldplan {

// A default-constructed PlanOptions holds the defaults of fieldplan.plan's options (the Python
// PlanOptions reads them from here); min_step, walk_step and rrt_range are derived from the others
// there when not given.
struct PlanOptions {
  double step_size = 0.3;  // [rad] largest descent step (2-norm)
  double min_step = 0.3 / 64;
  int64_t max_iterations = 100000;
  double time_limit = 10.0;  // [s]
  uint64_t seed = 0;
  bool smoothing = true;
  int shortcut_attempts = 20;
  FieldGains field = {1.0, 1e-3, 0.05, 0.0025, 1e-3, 0.05, true};  // a plan's field: weak, short-ranged repulsion
  int stall_window = 8;
  double connect_radius = 1.5;  // [rad]
  int connect_every = 4;
  int escape_attempts = 0;
  int random_walk_length = 8;
  double walk_step = 0.3;  // [rad]
  int backtrack_after = 2;
  bool descent = true;  // descend the field (with escapes) before sampling; false: sampling at once
  bool sampling = true;
  double rrt_range = 0.0;  // [rad]; <= 0: 0.2 x the joint-space diagonal
  double sampling_bounds = 3.141592653589793;  // [rad] half-width of the sampling box of unlimited joints
  int64_t max_samples = 4096;                  // per certified segment check
  double clearance_tol = 5e-4;                 // [m] precision of the certified clearance
};

// The stages of a plan, in the order they run (PlanOutcome::stage_seconds).
enum class PlanStage : int { kEnds = 0, kStraight, kDescent, kSampling, kShortcut, kClearance, kCount };
inline constexpr const char* kStageNames[] = {"ends", "straight", "descent", "sampling", "shortcut", "clearance"};
constexpr int kStageCount = static_cast<int>(PlanStage::kCount);

enum class PlanStatus : int32_t { kSuccess = 0, kStartInCollision, kGoalInCollision, kLocalMinimum, kBudgetExhausted };

struct PlanOutcome {
  PlanStatus status = PlanStatus::kBudgetExhausted;
  std::vector<double> path;  // (K, n_dof): start to goal, or the explored branch closest to the goal
  double raw_length = 0.0;   // [rad] before smoothing
  double clearance_lower = std::numeric_limits<double>::quiet_NaN();  // certified bounds [m] (success)
  double clearance_upper = std::numeric_limits<double>::quiet_NaN();
  int64_t iterations = 0, n_boolean = 0, n_distance = 0;
  double wall_time = 0.0;  // [s]
  int minima_met = 0, minima_escaped = 0;
  std::vector<double> minima;  // (M, n_dof) the distinct local minima met
  bool used_sampling = false;
  bool out_of_time = false;  // the budget ended by the clock (else by iterations)
  std::string how;           // "straight", "descent" or "sampling" for a success
  int collision_pair = -1;   // start or goal in collision: the pair and its distance [m]
  double collision_distance = 0.0;
  // Per stage: the thread's CPU time in it [s] (not wall time: it does not count time the
  // thread waited for a core) and the motion queries (boolean + distance) it made.
  std::array<double, kStageCount> stage_seconds{};
  std::array<int64_t, kStageCount> stage_queries{};
};

// Plans from start to goal (n_dof each, within [lower, upper]) for the pairs of `scope`, moving
// only the `movable` joints (empty: all). `centroid`: per robot body, for the field. Holds the
// world's lock while it runs.
PlanOutcome plan(const CollisionWorld& w, Scope scope, double padding, const double* start, const double* goal,
                 const double* lower, const double* upper, const std::vector<char>& movable,
                 const std::vector<Vec3>& centroid, const PlanOptions& options);

}  // namespace fieldplan
