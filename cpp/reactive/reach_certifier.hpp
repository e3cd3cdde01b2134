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
  // per robot body, the distance to the nearest moving obstacle known only by its speed ball.
  void measure(PosedWorld& pw, double range);
  const Separation& separation() const { return separation_; }

  // The first time in [t0, t1] at which some speed ball may come within margin[m] + clearance of
  // robot body m anywhere within offset[m] of where it is at q (see measure); t1 when none does.
  double undirected_window(const double* margin, const double* offset, double clearance, double t0,
                           double t1) const;
  // The first time in [t0, t1] at which some drifting ball may come within margin[m] + clearance of
  // robot body m of the configuration posed in pw; t1 when none does.
  double directed_window(PosedWorld& pw, const double* margin, double clearance, double t0, double t1);

 private:
  // The first time in [t0, t1] at which robot body m, widened by need, may touch static body s.
  double pair_window(PosedWorld& pw, int m, int s, double need, double t0, double t1) const;
  bool directed_body(int s, const CollisionWorld& w) const { return reach_[w.static_obstacle[s]].directed; }

  struct Seen {
    Pose pose;
    uint64_t shape_version;
  };
  std::vector<Seen> seen_;
  std::vector<ObstacleReach> reach_;
  uint64_t generation_ = 0;
  double max_speed_ = 0.0, undirected_speed_ = 0.0;
  std::vector<int> directed_list_;  // the obstacles with a drifting ball
  std::vector<double> undirected_;  // per robot body [m]
  Separation separation_;
};

}  // namespace fieldplan
