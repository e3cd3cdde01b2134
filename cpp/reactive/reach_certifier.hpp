// How long a configuration stays clear of the moving obstacles' forward-reachable sets.
//
// Each tick the certifier observes the moving obstacles (speed bound > 0) and makes each one's
// ObstacleReach (reach.hpp): directed when its velocity is known, from a tracker (taken as exact)
// or from its last two poses (translation only, same bodies, one tick apart: the mean velocity
// over the tick, within a_max dt / 2 of the velocity now), and when an acceleration bound is
// declared; otherwise the speed ball alone. window() then certifies an arm that stays within
// margin[m] of a posed configuration over a time window [t0, t1] (seconds from now): every moving
// obstacle body's reachable set stays farther than margin[m] + clearance from robot body m.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "collision/queries.hpp"
#include "reactive/reach.hpp"

namespace fieldplan {

// The nearest moving obstacle body: its distance [m] (inf: none within the search range), the
// robot body and obstacle it is between (-1: none).
struct Separation {
  double distance = std::numeric_limits<double>::infinity();
  int body = -1, obstacle = -1;
};

class ReachCertifier {
 public:
  // The obstacles as they are now, `dt` [s] after the last observation.
  void observe(const CollisionWorld& w, double dt);
  // Forgets the obstacles' history (their next velocities are unknown).
  void forget() { seen_.clear(); }

  const ObstacleReach& reach(int obstacle) const { return reach_[obstacle]; }
  double max_speed() const { return max_speed_; }
  bool any_directed() const { return !directed_list_.empty(); }

  // With the arm at q (posed in pw): the nearest moving obstacle (searched within `range` [m]) and,
  // per robot body, the distance to the nearest moving obstacle known only by its speed ball: a
  // lower bound first (sphere covers and boxes, no exact distance), made exact where it matters
  // (for the nearest, and by undirected_window).
  void measure(PosedWorld& pw, double range);
  const Separation& separation() const { return separation_; }
  bool any_undirected() const { return undirected_speed_ > 0.0; }

  // The first time in [t0, t1] at which some speed ball may come within margin[m] + clearance of
  // robot body m anywhere within offset[m] of where it is at q (posed in pw_q); t1 when none does.
  // The same as with every body's exact distance: a lower bound that already certifies up to the
  // earliest time so far is kept, the others made exact.
  double undirected_window(PosedWorld& pw_q, const double* margin, const double* offset, double clearance,
                           double t0, double t1);
  // The first time in [t0, t1] at which some drifting ball may come within margin[m] + clearance of
  // robot body m of the configuration posed in pw; t1 when none does. at_q: pw holds this tick's q
  // (as measure's), whose unshifted distances are kept for the windows after.
  double directed_window(PosedWorld& pw, const double* margin, double clearance, double t0, double t1,
                         bool at_q = false);

 private:
  // The first time in [t0, t1] at which robot body m, widened by need, may touch static body s (the
  // slot-th drifting body; -1: pw is not at q).
  double pair_window(PosedWorld& pw, int m, int s, int slot, double need, double t0, double t1);
  // pw.shifted_distance(m, s, 0, cutoff), at q kept per robot body and drifting body (slot >= 0).
  DistanceResult unshifted(PosedWorld& pw, int m, int s, int slot, double cutoff);
  bool directed_body(int s, const CollisionWorld& w) const { return reach_[w.static_obstacle[s]].directed; }
  // undirected_[m] made exact: the distance from robot body m to the nearest undirected moving body
  // within the search range (the range when none), and separation_ lowered to it.
  void exact_undirected(PosedWorld& pw, int m);

  struct Seen {
    Pose pose;
    uint64_t shape_version;
  };
  std::vector<Seen> seen_;
  std::vector<ObstacleReach> reach_;
  uint64_t generation_ = 0;
  double max_speed_ = 0.0, undirected_speed_ = 0.0;
  std::vector<int> directed_list_;  // the obstacles with a drifting ball ...
  std::vector<int> directed_slot_;  // ... and the slot of their first body (their bodies in a row)
  int directed_bodies_ = 0;
  // At q, per robot body m and drifting body slot k (m * directed_bodies_ + k): the unshifted
  // distance and the cutoff it was asked with (below 0: not yet).
  struct Kept {
    DistanceResult d;
    double cutoff = -1.0;
  };
  std::vector<Kept> at_q_;
  std::vector<double> undirected_;  // per robot body [m]: a lower bound, or exact where exact_
  std::vector<char> exact_;
  std::vector<int> order_;  // robot bodies by their lower bound
  std::vector<std::pair<double, int>> limits_;  // undirected_window's (time bound, robot body)
  double range_ = 0.0;      // [m] of this tick's search
  Separation separation_;
};

}  // namespace fieldplan
