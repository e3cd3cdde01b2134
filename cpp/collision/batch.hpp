// Queries over many configurations, on one thread or on the pool, every configuration
// checked as its block is claimed; and the single-configuration entry points.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include "robot/kinematics.hpp"
#include "collision/queries.hpp"
#include "collision/world.hpp"

namespace fieldplan {

// A configuration value that is not finite or lies outside its bounds: Q[row, col].
class RefusedConfiguration : public std::runtime_error {
 public:
  RefusedConfiguration(int64_t r, int c)
      : std::runtime_error("configuration value q[" + std::to_string(r) + ", " + std::to_string(c) +
                           "] is not finite or outside its bounds"),
        row(r),
        col(c) {}
  int64_t row;
  int col;
};

// Per-joint bounds a configuration must lie within ([-inf, inf]: finite values only).
struct JointBounds {
  const double* lo;
  const double* hi;
  // -1 when q (n values) is acceptable, else the index of the first bad value.
  int first_bad(const double* q, int n) const {
    for (int j = 0; j < n; ++j) {
      const double x = q[j];
      if (!(x >= lo[j] && x <= hi[j]) || !std::isfinite(x)) return j;
    }
    return -1;
  }
};

// Each function reads Q (N, n_dof) row-major and throws RefusedConfiguration naming the first bad
// value; `threads` <= 1 runs on the caller.

// hit (N,): some pair of the scope within margin + kContactTol.
void check_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope, double margin,
                 int threads, bool* hit);
// hit (N, P): each pair of the scope.
void pair_collision_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope,
                          double margin, bool* hit);
// Least signed distance d (N,), its pair (N,; -1: none) and witnesses pa, pb (N, 3; NaN without a pair).
void min_distance_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope, int threads,
                        double* d, int64_t* pair, double* pa, double* pb);
// radius (N,) = min_p (d_p - limit) / rates[p] and the smallest distance evaluated exactly (N,).
void clearance_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope,
                     const double* rates, double limit, double* radius, double* dmin);
// Every pair's signed distance d (N, P) and witnesses (N, P, 3); cutoff (P,) or nullptr (see PosedWorld).
void all_distances_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope,
                         const double* cutoff, int threads, double* d, double* pa, double* pb);

bool check_one(const CollisionWorld& w, JointBounds b, const double* q, Scope scope, double margin);
Nearest distance_one(const CollisionWorld& w, JointBounds b, const double* q, Scope scope);

}  // namespace fieldplan
