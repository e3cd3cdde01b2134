// The planner's motion checks: certified segment checks and cheap boolean screens, with counters.
#pragma once

#include <cstdint>

#include "collision/motion.hpp"

namespace fieldplan {

class Checks {
 public:
  Checks(const CollisionWorld& w, Scope scope, double padding, int64_t max_samples)
      : checker(w, scope, padding, max_samples) {}
  // Is the motion a -> b certified free? `b_free`: b is known free (on a certified path, or the goal).
  bool free(const double* a, const double* b, bool b_free = false) {
    const SegmentResult r = checker.check(a, b, b_free);
    n_boolean += r.n_boolean;
    n_distance += r.n_distance;
    return r.free;
  }
  // A cheap screen of the motion a -> b: b and the middle free at the padding (nothing certified).
  bool screen(const double* a, const double* b) { return checker.probe(a, b, 1, n_boolean, true); }
  // Are `probes` points of a -> b free (see SegmentChecker::probe)? Nothing certified.
  bool probe(const double* a, const double* b, int probes) { return checker.probe(a, b, probes, n_boolean, false); }
  SegmentChecker checker;
  int64_t n_boolean = 0, n_distance = 0;
};

}  // namespace fieldplan
