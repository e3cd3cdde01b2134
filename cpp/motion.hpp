// Certified validation of straight joint-space motions by conservative advancement.
//
// Along q(t) = a + t (b - a), t in [0, 1], pair p's distance shrinks at most at
// rate M_p = sum_i (r[i, la] + r[i, lb]) |b_i - a_i| per unit t, with r the link
// rates of the world (n_dof, n_links; obstacles add 0). A sample at t whose
// clearance is c_p = d_p - limit for every pair certifies the open interval
// |t' - t| < min_p c_p / M_p. Samples are placed in the middle of every gap the
// certified intervals leave, round by round, until [0, 1] is covered, a sample
// collides, or the sample budget is spent (then the motion is not certified).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "queries.hpp"

namespace fieldplan {

// A pair that does not move along a motion gets this rate (keeps it last in the visit order).
constexpr double kStaticRate = 1e-12;
// Relative safety factor on a certified radius (guards rounding in the bound).
constexpr double kRadiusSafety = 1.0 - 1e-9;

struct SegmentResult {
  bool free = true;
  double t_collision = std::numeric_limits<double>::quiet_NaN();  // smallest sampled t found colliding
  int64_t n_queries = 0;                                          // configurations evaluated
  bool certified = true;  // false: the sample budget ran out before [0, 1] was covered
  double min_distance = std::numeric_limits<double>::infinity();  // smallest distance evaluated at the samples
  int rounds = 0;
};

// Rates M_p (n_pairs(scope)) of the pairs along dq (n_dof).
void pair_rates(const CollisionWorld& w, Scope scope, const double* dq, double* rates);

// Largest rate of each robot body's world pairs (0: none), for the tree descent.
void world_rate_bounds(const CollisionWorld& w, Scope scope, const double* rates, std::vector<double>& rmax);

// Is the motion a -> b (n_dof each, valid configurations) free of every pair of the scope with
// distance above `limit`? At most max_samples configurations are evaluated.
SegmentResult segment_free(const CollisionWorld& w, Scope scope, const double* a, const double* b, double limit,
                           int64_t max_samples);

}  // namespace fieldplan
