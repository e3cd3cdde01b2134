// Runs a per-configuration query over N configurations, on one thread or on
// the pool, checking every configuration as its block is claimed.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>

#include "queries.hpp"
#include "threads.hpp"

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

// f(PosedWorld&, row) for every row of Q (N, n_dof), on `threads` threads (<= 1: the caller).
// Throws RefusedConfiguration naming the first bad value found (its block is skipped).
template <class F>
void for_each_configuration(const CollisionWorld& w, const double* Q, int64_t N, JointBounds bounds, int threads, F&& f) {
  const int n = w.kin.n_dof;
  std::mutex refused_mutex;
  int64_t refused_row = -1;
  int refused_col = -1;
  parallel_blocks(N, threads, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r) {
      const int bad = bounds.first_bad(Q + r * n, n);
      if (bad < 0) continue;
      std::lock_guard<std::mutex> lock(refused_mutex);
      if (refused_row < 0 || r < refused_row) refused_row = r, refused_col = bad;
      return;  // the call raises: the block is skipped
    }
    QueryScratch& s = thread_scratch(w);
    for (int64_t r = begin; r < end; ++r) {
      PosedWorld pw(w, s, Q + r * n);
      f(pw, r);
    }
  });
  if (refused_row >= 0) throw RefusedConfiguration(refused_row, refused_col);
}

}  // namespace fieldplan
