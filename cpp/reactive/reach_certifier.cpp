#include "reactive/reach_certifier.hpp"

#include <algorithm>
#include <cmath>

#include "geometry/bounds.hpp"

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
  directed_slot_.clear();
  directed_bodies_ = 0;
  for (int o : directed_list_) {
    directed_slot_.push_back(directed_bodies_);
    directed_bodies_ += w.obstacle_begin[o + 1] - w.obstacle_begin[o];
  }
  at_q_.assign(static_cast<size_t>(w.robot.size()) * directed_bodies_, Kept{});
  seen_.resize(O);
  for (int o = 0; o < O; ++o) seen_[o] = {w.obstacles[o].pose, w.obstacles[o].shape_version};
  generation_ = w.generation;
}

DistanceResult ReachCertifier::unshifted(PosedWorld& pw, int m, int s, int slot, double cutoff) {
  if (slot < 0) return pw.shifted_distance(m, s, Vec3{}, cutoff);
  Kept& k = at_q_[static_cast<size_t>(m) * directed_bodies_ + slot];
  // an exact distance serves any cutoff, kAbove any cutoff up to the one it was found above
  if (k.cutoff >= 0.0 && (k.d.status != DistanceStatus::kAbove || cutoff <= k.cutoff)) return k.d;
  k.d = pw.shifted_distance(m, s, Vec3{}, cutoff);
  k.cutoff = cutoff;
  return k.d;
}

double ReachCertifier::pair_window(PosedWorld& pw, int m, int s, int slot, double need, double t0, double t1) {
  const CollisionWorld& w = pw.world();
  const ObstacleReach& r = reach_[w.static_obstacle[s]];
  const Vec3 c = pw.body_centre(m), cs = w.static_centre[s];
  const double radii = pw.body_radius(m) + w.static_radius[s] + need;
  // the speed ball: clear until (d0 - need) / v_max
  auto speed_ball = [&]() {
    if (norm(c - cs) - radii - r.speed * t1 > 0.0) return t1;
    const DistanceResult d0 = unshifted(pw, m, s, slot, need + r.speed * t1);
    if (d0.status == DistanceStatus::kAbove) return t1;
    return (d0.distance - kSlack - need) / r.speed;
  };
  if (!r.directed) return std::min(t1, speed_ball());
  // the drifting ball, by tangents of the convex distance to the translated obstacle
  if (segment_distance(c, cs, r.velocity, t0, t1) - radii - r.growth(t1) > 0.0) return t1;
  double tau = t0;
  for (int k = 0; k < kTangents; ++k) {
    const double reach = r.growth(t1) + norm(r.velocity) * (t1 - tau);  // the tangent falls no faster
    const DistanceResult d = tau == 0.0 ? unshifted(pw, m, s, slot, need + reach)
                                        : pw.shifted_distance(m, s, tau * r.velocity, need + reach);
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

double ReachCertifier::undirected_window(PosedWorld& pw_q, const double* margin, const double* offset,
                                         double clearance, double t0, double t1) {
  if (!(undirected_speed_ > 0.0)) return t1;
  double until = t1;
  auto limit = [&](int m) { return (undirected_[m] - kSlack - offset[m] - margin[m] - clearance) / undirected_speed_; };
  // branch and bound: the bodies by the time their bound gives, the earliest first; each made exact
  // until the next bound is no earlier than the earliest exact time (an exact distance is no smaller)
  limits_.clear();
  for (int m = 0; m < static_cast<int>(undirected_.size()); ++m)
    if (limit(m) < t1) limits_.push_back({limit(m), m});
  std::sort(limits_.begin(), limits_.end());
  for (const auto& [bound, m] : limits_) {
    if (!(bound < until)) break;
    if (!exact_[m]) exact_undirected(pw_q, m);
    until = std::min(until, limit(m));
  }
  return std::max(t0, until);
}

double ReachCertifier::directed_window(PosedWorld& pw, const double* margin, double clearance, double t0, double t1,
                                       bool at_q) {
  const CollisionWorld& w = pw.world();
  if (directed_list_.empty() || t1 <= t0) return t1;
  double until = t1;
  auto reach = [&](double t) {  // the farthest any drifting ball's points get by t
    double out = 0.0;
    for (int o : directed_list_) out = std::max(out, reach_[o].displacement(t));
    return out;
  };
  // the drifting balls are few obstacles: visited directly (the tree does not tell them apart)
  const double far = reach(until);
  for (int m = 0; m < w.robot.size() && until > t0; ++m) {
    if (!w.has_world[m]) continue;
    const double need = margin[m] + clearance;
    const Vec3 c = pw.body_centre(m);
    const double rm = pw.body_radius(m);
    for (size_t k = 0; k < directed_list_.size(); ++k) {
      const int o = directed_list_[k];
      for (int s = w.obstacle_begin[o]; s < w.obstacle_begin[o + 1] && until > t0; ++s) {
        if (w.world_pair(s, m) < 0) continue;
        if (norm(c - w.static_centre[s]) - rm - w.static_radius[s] - need - far > kSlack) continue;
        const int slot = at_q ? directed_slot_[k] + (s - w.obstacle_begin[o]) : -1;
        until = std::min(until, pair_window(pw, m, s, slot, need, t0, until));
      }
    }
  }
  return std::max(t0, until);
}

void ReachCertifier::exact_undirected(PosedWorld& pw, int m) {
  const CollisionWorld& w = pw.world();
  exact_[m] = 1;
  const Vec3 c = pw.body_centre(m);
  double best = range_;
  // a nearest search over the tree around each cover sphere (a body nearer than best is nearer than
  // best to one of them): the exact distance only where the bounds cannot rule it out
  for (int i = 0; i < pw.cover_count(m); ++i) {
    double thr = best;
    pw.visit_moving_near(m, pw.cover_centre(m, i), pw.cover_radius(m, i), thr, [&](int s, int wp) {
      if (directed_body(s, w)) return;
      if (norm(c - w.static_centre[s]) - pw.body_radius(m) - w.static_radius[s] >= best) return;
      if (pw.pair_box_gap(kScopeWorld, wp, best) >= best) return;
      const DistanceResult d = pw.shifted_distance(m, s, Vec3{}, best);
      if (d.status == DistanceStatus::kAbove || d.distance >= best) return;
      best = thr = d.distance;
      if (best < separation_.distance) separation_ = {best, m, w.static_obstacle[s]};
    });
  }
  undirected_[m] = best;
}

void ReachCertifier::measure(PosedWorld& pw, double range) {
  const CollisionWorld& w = pw.world();
  const int B = w.robot.size();
  separation_ = {};
  range_ = range;
  undirected_.assign(B, kInf);  // no world pairs: nothing to keep clear of
  exact_.assign(B, 1);
  if (!(max_speed_ > 0.0)) return;
  // the drifting balls' bodies (few): exact distances, each body's search bounded by the nearest yet
  double nearest = range;
  for (int m = 0; m < B; ++m) {
    if (!w.has_world[m]) continue;
    const Vec3 c = pw.body_centre(m);
    for (int o : directed_list_)
      for (int s = w.obstacle_begin[o]; s < w.obstacle_begin[o + 1]; ++s) {
        const int wp = w.world_pair(s, m);
        if (wp < 0) continue;
        if (norm(c - w.static_centre[s]) - pw.body_radius(m) - w.static_radius[s] >= nearest) continue;
        if (pw.pair_box_gap(kScopeWorld, wp, nearest) >= nearest) continue;
        const DistanceResult d = pw.shifted_distance(m, s, Vec3{}, nearest);
        if (d.status == DistanceStatus::kAbove || d.distance >= nearest) continue;
        nearest = d.distance;
        separation_ = {nearest, m, o};
      }
  }
  if (!(undirected_speed_ > 0.0)) return;
  // the speed balls (a cloud may hold thousands): per robot body a lower bound, by a nearest search
  // over the tree on the bounding spheres, sphere covers and boxes alone
  order_.clear();
  for (int m = 0; m < B; ++m) {
    if (!w.has_world[m]) continue;
    // the least gap of a cover sphere and a body's bounding sphere (the cover holds the robot body,
    // the bounding sphere the obstacle's): a nearest search over the tree per cover sphere
    double bound = range;
    for (int i = 0; i < pw.cover_count(m); ++i) {
      const Vec3 c = pw.cover_centre(m, i);
      const double r = pw.cover_radius(m, i);
      double thr = bound;
      pw.visit_moving_near(m, c, r, thr, [&](int s, int) {
        if (directed_body(s, w)) return;
        const double gap = norm(c - w.static_centre[s]) - r - w.static_radius[s] - kBoundSlack;
        if (gap < bound) bound = thr = gap;
      });
    }
    undirected_[m] = bound;
    if (bound < range) exact_[m] = 0, order_.push_back(m);
  }
  // the nearest moving obstacle exactly: the bodies whose bound is below the nearest found
  std::sort(order_.begin(), order_.end(), [&](int a, int b) { return undirected_[a] < undirected_[b]; });
  for (int m : order_) {
    if (!(undirected_[m] < separation_.distance)) break;
    exact_undirected(pw, m);
  }
}

}  // namespace fieldplan
