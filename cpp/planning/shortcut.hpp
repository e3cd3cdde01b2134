// Shortcut smoothing with lazily certified shortcuts.
//
// A shortcut that passes a dense boolean screen is accepted at once and certified only if it is
// still on the path at the end: most are replaced by later shortcuts, and the survivors are
// certified by the pass that computes the path's clearance anyway (see path_clearance). A lazy
// segment found in collision then is replaced by the stretch it had replaced, which joins the same
// two waypoints and is itself certified or lazy.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "planning/checks.hpp"
#include "util/random.hpp"

namespace fieldplan {

class LazyPath {
 public:
  // A path (K, n) whose segments are all certified.
  LazyPath(std::vector<double> q, int n);

  int size() const { return static_cast<int>(q_.size() / n_); }  // waypoints K
  const double* at(int k) const { return &q_[static_cast<size_t>(k) * n_]; }
  const std::vector<double>& waypoints() const { return q_; }
  bool certified(int s) const { return origin_[s] < 0; }  // segment s: at(s) -> at(s + 1)
  // Per segment: 1 certified, 0 lazy (path_clearance's `verified`).
  std::vector<char> verified() const;

  // Segments i..j-1 become one lazy segment at(i) -> at(j).
  void join(int i, int j);
  // Segments s0..s1 (s0 < s1, both certified) become at(s0) -> qa -> qb -> at(s1 + 1), qa on
  // segment s0 and qb on segment s1; the middle one lazy.
  void bridge(int s0, const double* qa, int s1, const double* qb);
  // Lazy segment s, found in collision, gives way to the stretch it replaced.
  void expand(int s);
  // Is segment s certified, by a check now if lazy? A lazy one that fails is expanded.
  bool certify(int s, Checks& checks);
  // Certifies every lazy segment, expanding those that fail: the path is certified.
  void certify_all(Checks& checks);
  // Drops each waypoint equal to the one before (keeps two when all are equal).
  void drop_repeats();

 private:
  // Replaces the waypoints strictly between b and e by `mid` (m of them) and segments b..e-1 by
  // m + 1 with `origins`.
  void splice(int b, int e, const double* mid, int m, const int32_t* origins);

  struct Stretch {  // what a lazy segment replaced: waypoints (both ends included), segment origins
    std::vector<double> q;
    std::vector<int32_t> origin;
  };
  int n_;
  std::vector<double> q_;
  std::vector<int32_t> origin_;  // per segment: -1 certified, else the stretch it replaced
  std::vector<Stretch> stretches_;
};

// Shortens a path of certified edges (K, n): a greedy pass, then `attempts` random vertex
// shortcuts, then `attempts` shortcuts between random points of two segments, each tried only
// when it gains at least min_gain times the current length. Stops early when `late()`.
LazyPath shortcut(Checks& checks, std::vector<double> path, int n, int attempts, double min_gain, Random& rng,
                  const std::function<bool()>& late);

// shortcut() of a path of certified edges, certified throughout; holds the world's lock.
std::vector<double> shortcut_path(const CollisionWorld& w, Scope scope, double padding, const std::vector<double>& path,
                                  int attempts, double min_gain, uint64_t seed, int64_t max_samples,
                                  double time_limit);

}  // namespace fieldplan
