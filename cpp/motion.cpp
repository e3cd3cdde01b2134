#include "motion.hpp"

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
  q_.resize(n), rates_.resize(P), self_extra_.resize(w_.n_self(scope_)), body_extra_.resize(Bm);
  body_rates(a, b);
  for (int p = 0; p < P; ++p) {  // a pair approaches at most as fast as its two bodies move
    const BodyPair bp = w_.pair(scope_, p);
    rates_[p] = std::max(body_rate_[bp.a] + (w_.is_world(scope_, p) ? 0.0 : body_rate_[bp.b]), kStaticRate);
  }
  world_rate_bounds(w_, scope_, rates_.data(), rmax_);
  // q(t), with the obstacles grown as at `until` >= t: what it certifies holds up to there
  auto at = [&](double t, double until) {
    for (int i = 0; i < n; ++i) q_[i] = a[i] + t * dq_[i];
    return pose(q_.data(), until);
  };
  auto spent = [&] { return out.n_boolean + out.n_distance >= max_samples_; };
  // The exact clearance radius at t (the weighted minimum), obstacles grown as at `until`: 1,
  // certifying (t - r, t + r) up to `until`; 0 when t collides; 2 when only the growth until
  // `until` collides (t is free at its own time: the span is split there).
  enum Found { kCollides = 0, kRadius = 1, kSplit = 2 };
  auto radius = [&](double t, double until, double& r) {
    PosedWorld posed = at(t, until);
    for (;;) {
      ++out.n_distance;
      const double limit = padding + kContactTol;
      const Nearest nr = posed.nearest(scope_, rates_.data(), rmax_.data(), limit, false, true);
      out.min_distance = std::min(out.min_distance, nr.smallest);
      if (low) low->upper = std::min(low->upper, nr.smallest);
      if (nr.smallest > limit) {
        r = nr.score * kRadiusSafety;  // certifies (t - r, t + r)
        return kRadius;
      }
      if (horizon_ > 0.0 && until > t) {  // free with the growth of t's own time?
        ++out.n_boolean;
        posed.set_horizon(horizon_ * t);
        const bool hit = posed.any_collision(scope_, padding);
        posed.set_horizon(horizon_ * until);
        if (!hit) return kSplit;
      }
      if (!low || nr.smallest <= low->floor + kContactTol) {
        out.free = false;
        out.t_collision = t;
        return kCollides;
      }
      padding = low->level = std::max(low->floor, low->upper - low->tol);
    }
  };
  // Cover [0, 1] by halving. A span is first checked at its middle with the padding that would
  // certify all of it (a boolean query); that is tried only when the span is not much longer
  // than the exact radius found at its parent (else it would fail). Otherwise, or when it fails,
  // the middle's exact radius is computed and the parts it leaves are halved in turn.
  stack_.assign(1, {0.0, 1.0, std::numeric_limits<double>::infinity(), 0});
  while (!stack_.empty()) {
    const Span span = stack_.back();
    stack_.pop_back();
    out.depth = std::max(out.depth, span.depth);
    if (spent()) {
      out.free = false;
      out.certified = false;
      return out;
    }
    const double t = 0.5 * (span.t0 + span.t1);
    const double rho = 0.5 * (span.t1 - span.t0) * (1.0 + 1e-9);  // the span, endpoints included
    if (rho <= 2.0 * span.hint) {
      for (size_t p = 0; p < self_extra_.size(); ++p) self_extra_[p] = rho * rates_[p];
      for (int m = 0; m < Bm; ++m) body_extra_[m] = rho * body_rate_[m];
      ++out.n_boolean;
      if (!at(t, span.t1).any_collision(scope_, padding, self_extra_.data(), body_extra_.data())) continue;
    }
    double r;  // certifies (t - r, t + r) within the span
    const int found = radius(t, span.t1, r);
    if (found == kCollides) return out;
    if (found == kSplit) {
      stack_.push_back({t, span.t1, 0.0, span.depth + 1});
      stack_.push_back({span.t0, t, 0.0, span.depth + 1});
      continue;
    }
    if (t - r > span.t0) stack_.push_back({span.t0, t - r, r, span.depth + 1});
    if (t + r < span.t1) stack_.push_back({t + r, span.t1, r, span.depth + 1});
  }
  return out;
}

ClearanceBounds path_clearance(SegmentChecker& checker, const CollisionWorld& w, Scope scope, const double* path,
                               int K, double tol, double known) {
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
  if (out.upper - tol <= known) {  // already as precise as asked
    out.lower = known;
    return out;
  }
  // One pass at a level just below the least distance seen; a closer sample lowers it. A
  // segment whose sample budget runs out (a long grazing pass) is certified again at a level
  // halfway down to the known one.
  SegmentChecker::Lowering low{std::max(known, out.upper - tol), out.upper, tol, known};
  for (int k = 0; k < segments; ++k) {
    const double *a, *b;
    segment(k, a, b);
    for (;;) {
      const SegmentResult r = checker.certify(a, b, low);
      out.n_distance += r.n_distance;
      out.n_boolean += r.n_boolean;
      if (r.free) break;
      low.level = known + 0.5 * (low.level - known);
      if (low.level - known <= kContactTol) {
        low.level = known;
        break;
      }
    }
  }
  out.lower = low.level;
  out.upper = std::min(out.upper, low.upper);
  return out;
}

}  // namespace fieldplan
