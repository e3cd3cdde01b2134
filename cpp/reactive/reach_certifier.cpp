#include "reactive/reach_certifier.hpp"

#include <algorithm>
#include <cmath>

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Tangents of the drifting-ball bound a pair is given before its window is cut short.
constexpr int kTangents = 4;
// [m] below a distance found, for its error (GJK's is below 1e-12 + 1e-10 of the distance).
constexpr double kSlack = 1e-9;

bool same_rotation(const Pose& a, const Pose& b) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (a.m[4 * r + c] != b.m[4 * r + c]) return false;
  return true;
}

// Distance from point c to the segment p + v [t0, t1].
double segment_distance(Vec3 c, Vec3 p, Vec3 v, double t0, double t1) {
  const double vv = norm2(v);
  double t = t0;
  if (vv > 0.0) t = std::clamp(dot(c - p, v) / vv, t0, t1);
  return norm(c - (p + t * v));
}

}  // namespace

void ReachCertifier::observe(const CollisionWorld& w, double dt) {
  const int O = w.n_obstacles();
  const bool history = generation_ == w.generation && static_cast<int>(seen_.size()) == O && dt > 0.0;
  reach_.resize(O);
  max_speed_ = undirected_speed_ = 0.0;
  directed_list_.clear();
  for (int o = 0; o < O; ++o) {
    const Obstacle& ob = w.obstacles[o];
    ObstacleReach& r = reach_[o];
    r = ObstacleReach{};
    r.speed = ob.speed;
    r.acceleration = ob.acceleration;
    max_speed_ = std::max(max_speed_, ob.speed);
    if (ob.speed > 0.0 && std::isfinite(ob.acceleration)) {
      if (ob.tracked) {
        r.directed = true;
        r.velocity = ob.velocity;
      } else if (history && seen_[o].shape_version == ob.shape_version && same_rotation(seen_[o].pose, ob.pose)) {
        r.directed = true;
        r.velocity = (1.0 / dt) * (ob.pose.translation() - seen_[o].pose.translation());
        r.error = 0.5 * ob.acceleration * dt;
      }
    }
    if (r.directed) directed_list_.push_back(o);
    if (ob.speed > 0.0 && !r.directed) undirected_speed_ = std::max(undirected_speed_, ob.speed);
  }
  seen_.resize(O);
  for (int o = 0; o < O; ++o) seen_[o] = {w.obstacles[o].pose, w.obstacles[o].shape_version};
  generation_ = w.generation;
}

double ReachCertifier::pair_window(PosedWorld& pw, int m, int s, double need, double t0, double t1) const {
  const CollisionWorld& w = pw.world();
  const ObstacleReach& r = reach_[w.static_obstacle[s]];
  const Vec3 c = pw.body_centre(m), cs = w.static_centre[s];
  const double radii = pw.body_radius(m) + w.static_radius[s] + need;
  // the speed ball: clear until (d0 - need) / v_max
  auto speed_ball = [&]() {
    if (norm(c - cs) - radii - r.speed * t1 > 0.0) return t1;
    const DistanceResult d0 = pw.shifted_distance(m, s, Vec3{}, need + r.speed * t1);
    if (d0.status == DistanceStatus::kAbove) return t1;
    return (d0.distance - kSlack - need) / r.speed;
  };
  if (!r.directed) return std::min(t1, speed_ball());
  // the drifting ball, by tangents of the convex distance to the translated obstacle
  if (segment_distance(c, cs, r.velocity, t0, t1) - radii - r.growth(t1) > 0.0) return t1;
  double tau = t0;
  for (int k = 0; k < kTangents; ++k) {
    const double reach = r.growth(t1) + norm(r.velocity) * (t1 - tau);  // the tangent falls no faster
    const DistanceResult d = pw.shifted_distance(m, s, tau * r.velocity, need + reach);
    if (d.status == DistanceStatus::kAbove) return t1;
    const double level = d.distance - kSlack - need;
    if (!(level > r.growth(tau))) break;
    const Vec3 gap = d.pb - d.pa;
    const double len = norm(gap);
    const double slope = len > 0.0 ? dot(gap, r.velocity) / len : -norm(r.velocity);
    const double next = r.first_touch(level, slope, tau, t1);
    if (next >= t1) return t1;
    if (next <= tau) break;
    tau = next;
  }
  return std::min(t1, std::max(tau, speed_ball()));
}

double ReachCertifier::undirected_window(const double* margin, const double* offset, double clearance, double t0,
                                         double t1) const {
  if (!(undirected_speed_ > 0.0)) return t1;
  double until = t1;
  for (size_t m = 0; m < undirected_.size(); ++m)
    until = std::min(until, (undirected_[m] - kSlack - offset[m] - margin[m] - clearance) / undirected_speed_);
  return std::max(t0, until);
}

double ReachCertifier::directed_window(PosedWorld& pw, const double* margin, double clearance, double t0, double t1) {
  const CollisionWorld& w = pw.world();
  if (directed_list_.empty() || t1 <= t0) return t1;
  double until = t1;
  auto reach = [&](double t) {  // the farthest any drifting ball's points get by t
    double out = 0.0;
    for (const ObstacleReach& r : reach_)
      if (r.directed) out = std::max(out, r.displacement(t));
    return out;
  };
  // the drifting balls are few obstacles: visited directly (the tree does not tell them apart)
  const double far = reach(until);
  for (int m = 0; m < w.robot.size() && until > t0; ++m) {
    if (!w.has_world[m]) continue;
    const double need = margin[m] + clearance;
    const Vec3 c = pw.body_centre(m);
    const double rm = pw.body_radius(m);
    for (int o : directed_list_) {
      for (int s = w.obstacle_begin[o]; s < w.obstacle_begin[o + 1] && until > t0; ++s) {
        if (w.world_pair(s, m) < 0) continue;
        if (norm(c - w.static_centre[s]) - rm - w.static_radius[s] - need - far > kSlack) continue;
        until = std::min(until, pair_window(pw, m, s, need, t0, until));
      }
    }
  }
  return std::max(t0, until);
}

void ReachCertifier::measure(PosedWorld& pw, double range) {
  const CollisionWorld& w = pw.world();
  separation_ = {};
  undirected_.assign(w.robot.size(), kInf);
  if (!(max_speed_ > 0.0)) return;
  double nearest = range;
  for (int m = 0; m < w.robot.size(); ++m) {
    if (!w.has_world[m]) continue;
    // the speed balls beyond v H + range are no concern of the backups: their distance counts as that
    const Vec3 c = pw.body_centre(m);
    double best = range;
    auto consider = [&](int s, int wp) {
      if (norm(c - w.static_centre[s]) - pw.body_radius(m) - w.static_radius[s] >= best) return;
      if (pw.pair_box_gap(kScopeWorld, wp, best) >= best) return;
      const DistanceResult d = pw.shifted_distance(m, s, Vec3{}, best);
      if (d.status == DistanceStatus::kAbove || d.distance >= best) return;
      best = d.distance;
      if (best < nearest) nearest = best, separation_ = {best, m, w.static_obstacle[s]};
    };
    if (undirected_speed_ > 0.0) {  // the speed balls, by a nearest search over the tree
      double thr = best;
      pw.visit_moving(m, thr, [&](int s, int wp) {
        if (directed_body(s, w)) return;
        consider(s, wp);
        thr = best;
      });
    }
    undirected_[m] = best;
    best = nearest;
    for (int o : directed_list_)
      for (int s = w.obstacle_begin[o]; s < w.obstacle_begin[o + 1]; ++s)
        if (w.world_pair(s, m) >= 0) consider(s, w.world_pair(s, m));
  }
}

}  // namespace fieldplan
