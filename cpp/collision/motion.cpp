#include "collision/motion.hpp"

#include <algorithm>
#include <cmath>
#include <shared_mutex>

namespace fieldplan {

void world_rate_bounds(const CollisionWorld& w, Scope scope, const double* rates, std::vector<double>& rmax) {
  rmax.assign(w.robot.bodies.size(), 0.0);
  const int offset = w.n_self(scope);
  for (int p = 0; p < w.n_world(scope); ++p) {
    const int m = w.world_pairs[p].a;
    rmax[m] = std::max(rmax[m], rates[offset + p]);
  }
}

SegmentChecker::SegmentChecker(const CollisionWorld& w, Scope scope, double padding, int64_t max_samples)
    : w_(w), scope_(scope), padding_(padding), max_samples_(max_samples) {}

SegmentResult SegmentChecker::check(const double* a, const double* b, bool b_free) {
  return cover(a, b, padding_, b_free, nullptr);
}

bool SegmentChecker::probe(const double* a, const double* b, int count, int64_t& n_boolean, bool with_end) {
  const int n = w_.kin.n_dof;
  QueryScratch& s = thread_scratch(w_);
  // the points in the order they are checked: b, then 1/2, 1/4, 3/4, 1/8, ... (coarse to fine)
  probe_t_.clear();
  if (with_end) probe_t_.push_back(1.0);
  for (int level = 2; count > 0; level *= 2)
    for (int k = 1; k < level && count > 0; k += 2, --count) probe_t_.push_back(static_cast<double>(k) / level);
  const int total = static_cast<int>(probe_t_.size());
  q_.resize(static_cast<size_t>(kLanes) * n);
  // The first points one by one (a motion that collides mostly fails on them), the rest posed
  // kLanes at a time in lock-step (SIMD forward kinematics), checked in the same order.
  constexpr int kSingle = 2;
  for (int k = 0; k < total;) {
    const int chunk = k < kSingle ? 1 : std::min(kLanes, total - k);
    for (int j = 0; j < chunk; ++j)
      for (int i = 0; i < n; ++i) q_[static_cast<size_t>(j) * n + i] = a[i] + probe_t_[k + j] * (b[i] - a[i]);
    if (chunk == 1)
      pose_chunk<1>(w_, s, q_.data(), 1);
    else
      pose_chunk<kLanes>(w_, s, q_.data(), chunk);
    for (int j = 0; j < chunk; ++j) {
      ++n_boolean;
      if (PosedWorld(w_, s, chunk == 1 ? 1 : kLanes, j).any_collision(scope_, padding_)) return false;
    }
    k += chunk;
  }
  return true;
}

SegmentResult SegmentChecker::certify(const double* a, const double* b, Lowering& low) {
  return cover(a, b, low.level, true, &low);
}

namespace {

// Distance [m] of point c from the axis (unit, in frame T) through T's origin.
double axis_distance(const Vec3& c, const Pose& T, const Vec3& axis) {
  const Vec3 r = c - T.translation(), u = T.rotate(axis);
  const double along = dot(r, u);
  return std::sqrt(std::max(0.0, dot(r, r) - along * along));
}

}  // namespace

const std::vector<double>& SegmentChecker::body_rates(const double* a, const double* b) {
  const KinematicTree& k = w_.kin;
  dq_.resize(k.n_dof);
  for (int i = 0; i < k.n_dof; ++i) dq_[i] = b[i] - a[i];
  const int L = k.n_links, Bm = w_.robot.size();
  const double* reach = w_.reach.data();
  ends_.resize(2 * static_cast<size_t>(L));
  k.forward_lanes(a, 1, ends_.data());
  k.forward_lanes(b, 1, ends_.data() + L);
  // joint k's own speed |mult_k dq_k| (rad or m per unit t)
  speed_.resize(L);
  for (int j = 0; j < L; ++j) speed_[j] = k.kind[j] == kFixed ? 0.0 : std::fabs(k.mult[j] * dq_[k.qidx[j]]);
  body_rate_.assign(Bm, 0.0);
  for (int m = 0; m < Bm; ++m) {
    const int l = w_.body_link[m];
    const Body& body = w_.robot.bodies[m];
    const Vec3 ca = ends_[l].lane(0).apply(body.centre), cb = ends_[L + l].lane(0).apply(body.centre);
    double rate = 0.0;
    // relative: how fast l's points can move away from joint k's origin (joints below k only)
    double below = 0.0;
    for (int j = l; j >= 0; j = k.parent[j]) {
      if (k.kind[j] == kRevolute) {
        const double global = reach[static_cast<size_t>(j) * L + l];
        // a point's speed from joint j is |dq_j| times its distance to j's axis, which only
        // the joints between j and the body change: from da at t = 0 (db at t = 1) at most
        // at rate `below`
        const double da = axis_distance(ca, ends_[j].lane(0), k.axis[j]) + body.radius;
        const double db = axis_distance(cb, ends_[L + j].lane(0), k.axis[j]) + body.radius;
        rate += speed_[j] * std::min(global, 0.5 * (da + db + below));
        below += speed_[j] * global;
      } else if (k.kind[j] == kPrismatic) {
        rate += speed_[j];
        below += speed_[j];
      }
    }
    body_rate_[m] = rate;
  }
  return body_rate_;
}

SegmentResult SegmentChecker::cover(const double* a, const double* b, double padding, bool b_free, Lowering* low) {
  SegmentResult out;
  const int P = w_.n_pairs(scope_);
  if (P == 0) return out;
  const int n = w_.kin.n_dof, Bm = w_.robot.size();
  QueryScratch& s = thread_scratch(w_);
  // obstacles grown for the time until motion parameter `until` (see set_horizon)
  auto pose = [&](const double* q, double until) {
    pose_chunk<1>(w_, s, q, 1);
    PosedWorld posed(w_, s, 1, 0);
    posed.set_horizon(horizon_ * until);
    return posed;
  };
  if (!b_free) {
    ++out.n_boolean;
    if (pose(b, 1.0).any_collision(scope_, padding)) {
      out.free = false;
      out.t_collision = 1.0;
      return out;
    }
  }
  q_.resize(n), self_extra_.resize(w_.n_self(scope_)), body_extra_.resize(Bm);
  body_rates(a, b);
  // A pair approaches at most as fast as its two bodies move (made per pair met: a point cloud
  // has one pair per point and link).
  auto rate = [&](int p) {
    const BodyPair bp = w_.pair(scope_, p);
    return std::max(body_rate_[bp.a] + (w_.is_world(scope_, p) ? 0.0 : body_rate_[bp.b]), kStaticRate);
  };
  // q(t), with the obstacles grown as at `until` >= t: what it certifies holds up to there
  auto at = [&](double t, double until) {
    for (int i = 0; i < n; ++i) q_[i] = a[i] + t * dq_[i];
    return pose(q_.data(), until);
  };
  // The root: the pairs the middle's padded check for the whole motion leaves (broad phase only).
  pairs_.clear();
  spans_.clear();
  {
    const double rho = 0.5 * (1.0 + 1e-9);  // the whole motion, endpoints included
    for (size_t p = 0; p < self_extra_.size(); ++p) self_extra_[p] = rho * rate(static_cast<int>(p));
    for (int m = 0; m < Bm; ++m) body_extra_[m] = rho * body_rate_[m];
    at(0.5, 1.0).near_pairs(scope_, padding, self_extra_.data(), body_extra_.data(), pairs_);
    if (pairs_.empty()) {
      ++out.n_boolean;
      return out;
    }
    spans_.push_back({0.0, 1.0, 0, static_cast<int32_t>(pairs_.size()), 0});
  }
  // Each span [t0, t1] is examined at its middle t for its own pairs only: a pair farther than
  // limit + rho M_p is certified over the whole span and dropped; otherwise its exact clearance d_p
  // certifies |t' - t| < (d_p - limit) / M_p. The parts the closest pair leaves become spans
  // holding the pairs that do not cover them. The root's pairs were found at the middle already.
  auto longer = [](const Span& x, const Span& y) { return x.t1 - x.t0 < y.t1 - y.t0; };
  bool posed_root = true;
  while (!spans_.empty()) {
    std::pop_heap(spans_.begin(), spans_.end(), longer);
    const Span span = spans_.back();
    spans_.pop_back();
    out.depth = std::max(out.depth, span.depth);
    if (out.n_boolean + out.n_distance >= max_samples_) {
      out.free = false;
      out.certified = false;
      return out;
    }
    const double t = 0.5 * (span.t0 + span.t1);
    const double rho = 0.5 * (span.t1 - span.t0) * (1.0 + 1e-9);  // the span, endpoints included
    PosedWorld posed = posed_root ? PosedWorld(w_, s, 1, 0) : at(t, span.t1);  // the root: q(0.5) posed above
    if (posed_root) posed.set_horizon(horizon_);
    posed_root = false;
    kept_.clear();
    // Best first: a pair's sphere gap gives it a radius already; its boxes' gap, then its exact
    // clearance, are computed in order of that bound, while it is below the least radius found.
    auto cutoff = [&](double rate_p) { return padding + kContactTol + rho * rate_p; };  // certifies the span
    auto radius = [&](double rate_p, double d) { return (d - padding - kContactTol) / rate_p * kRadiusSafety; };
    order_.clear();
    for (int32_t k = span.begin; k < span.end; ++k) {
      const int p = pairs_[k];
      const double gap = posed.pair_gap(scope_, p), rate_p = rate(p);
      if (!(gap > cutoff(rate_p))) order_.push_back({p, radius(rate_p, gap), rate_p});
    }
    std::sort(order_.begin(), order_.end(), [](const Kept& x, const Kept& y) { return x.radius < y.radius; });
    double r = std::numeric_limits<double>::infinity();  // the least radius of the kept pairs
    bool exact = false, split = false;
    for (const Kept& o : order_) {
      const int p = o.pair;
      if (o.radius >= r) {
        kept_.push_back(o);
        continue;
      }
      const double boxed = posed.pair_box_gap(scope_, p, cutoff(o.rate));
      if (boxed > cutoff(o.rate)) continue;
      if (radius(o.rate, boxed) >= r) {
        kept_.push_back({p, radius(o.rate, boxed), o.rate});
        continue;
      }
      for (;;) {
        const double limit = padding + kContactTol;
        // a lower bound within kLooseDistance of its excess over the limit serves a radius; one
        // at most the limit is exact (see LooseStop), so a contact is decided on the distance
        const DistanceResult d = posed.pair_distance(scope_, p, cutoff(o.rate), false, {kLooseDistance, limit});
        if (d.status == DistanceStatus::kAbove) break;
        exact = true;
        out.min_distance = std::min(out.min_distance, d.distance);
        if (low) low->upper = std::min(low->upper, d.distance);
        if (d.lower > cutoff(o.rate)) break;
        if (d.lower > limit) {
          kept_.push_back({p, radius(o.rate, d.lower), o.rate});
          r = std::min(r, kept_.back().radius);
          break;
        }
        if (horizon_ > 0.0) {  // free with the growth of t's own time? then split the span there
          posed.set_horizon(horizon_ * t);
          const DistanceResult own = posed.pair_distance(scope_, p, limit, false);
          posed.set_horizon(horizon_ * span.t1);
          if (own.status == DistanceStatus::kAbove || own.distance > limit) {
            kept_.push_back({p, 0.0, o.rate});
            split = true;
            r = 0.0;
            break;
          }
        }
        if (!low || d.distance <= low->floor + kContactTol) {
          ++out.n_distance;
          out.free = false;
          out.t_collision = t;
          return out;
        }
        padding = low->level = std::max(low->floor, low->upper - low->tol);  // and p again at the lower level
      }
    }
    ++(exact ? out.n_distance : out.n_boolean);
    if (kept_.empty()) continue;
    // the children: [t0, t - r] and [t + r, t1] for the least radius r (split: the two halves)
    auto child = [&](double c0, double c1, bool left) {
      if (!(c1 > c0)) return;
      const int32_t begin = static_cast<int32_t>(pairs_.size());
      for (const Kept& c : kept_)
        if (split || (left ? t - c.radius > c0 : t + c.radius < c1)) pairs_.push_back(c.pair);
      spans_.push_back({c0, c1, begin, static_cast<int32_t>(pairs_.size()), span.depth + 1});
      std::push_heap(spans_.begin(), spans_.end(), longer);
    };
    child(span.t0, t - r, true);
    child(t + r, span.t1, false);
  }
  return out;
}

ClearanceBounds path_clearance(SegmentChecker& checker, const CollisionWorld& w, Scope scope, const double* path,
                               int K, double tol, double known, const char* verified) {
  ClearanceBounds out;
  const int n = w.kin.n_dof;
  if (w.n_pairs(scope) == 0) return out;
  QueryScratch& s = thread_scratch(w);
  for (int k = 0; k < K; ++k) {  // the waypoints' own distances: a first upper bound
    pose_chunk<1>(w, s, path + static_cast<size_t>(k) * n, 1);
    out.upper = std::min(out.upper, PosedWorld(w, s, 1, 0).nearest(scope, w.unit_rates.data(), w.unit_rmax.data(),
                                                                    0.0, true, false).score);
    ++out.n_distance;
  }
  const int segments = std::max(K - 1, 1);
  auto segment = [&](int k, const double*& a, const double*& b) {
    a = path + static_cast<size_t>(k) * n;
    b = K > 1 ? a + n : a;
  };
  if (!(known >= 0.0)) {  // free at all? (the distances it meets also lower the upper bound)
    if (out.upper <= 0.0) return out;
    SegmentChecker::Lowering low{0.0, out.upper, 0.0, 0.0};
    for (int k = 0; k < segments; ++k) {
      const double *a, *b;
      segment(k, a, b);
      const SegmentResult r = checker.certify(a, b, low);
      out.n_distance += r.n_distance;
      out.n_boolean += r.n_boolean;
      out.upper = std::min(out.upper, r.min_distance);
      if (!r.free) return out;
    }
    known = 0.0;
  }
  auto is_verified = [&](int k) { return !verified || K < 2 || verified[k]; };
  bool all_verified = true;
  for (int k = 0; k < segments; ++k) all_verified = all_verified && is_verified(k);
  if (all_verified && out.upper - tol <= known) {  // already as precise as asked
    out.lower = known;
    return out;
  }
  // One pass at a level just below the least distance seen; a closer sample lowers it. A
  // segment whose sample budget runs out (a long grazing pass) is certified again at a level
  // halfway down to the known one. Segments not verified come first: one in collision ends the
  // pass early.
  std::vector<int> order(segments);
  for (int k = 0; k < segments; ++k) order[k] = k;
  std::stable_partition(order.begin(), order.end(), [&](int k) { return !is_verified(k); });
  SegmentChecker::Lowering low{std::max(known, out.upper - tol), out.upper, tol, known};
  for (int k : order) {
    const double *a, *b;
    segment(k, a, b);
    for (;;) {
      const SegmentResult r = checker.certify(a, b, low);
      out.n_distance += r.n_distance;
      out.n_boolean += r.n_boolean;
      if (r.free) break;
      const bool floor = low.level <= known;
      if (!is_verified(k) && (r.certified || floor)) {  // in collision, or not certified free at all
        out.failed = k;
        out.lower = -std::numeric_limits<double>::infinity();
        out.upper = std::numeric_limits<double>::infinity();
        return out;
      }
      if (floor) break;
      low.level = known + 0.5 * (low.level - known);
      if (low.level - known <= kContactTol) {
        low.level = known;
        if (is_verified(k)) break;
      }
    }
  }
  out.lower = low.level;
  out.upper = std::min(out.upper, low.upper);
  return out;
}

}  // namespace fieldplan
