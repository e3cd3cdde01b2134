#include "motion.hpp"

#include <algorithm>
#include <cmath>
#include <shared_mutex>

namespace fieldplan {

void pair_rates(const CollisionWorld& w, Scope scope, const double* dq, double* rates) {
  const int n = w.kin.n_dof, L = w.kin.n_links;
  for (int p = 0; p < w.n_pairs(scope); ++p) {
    const BodyPair bp = w.pair(scope, p);
    const int la = w.body_link[bp.a];
    const int lb = w.is_world(scope, p) ? -1 : w.body_link[bp.b];
    double r = 0.0;
    for (int i = 0; i < n; ++i) {
      double ri = w.link_rates[static_cast<size_t>(i) * L + la];
      if (lb >= 0) ri += w.link_rates[static_cast<size_t>(i) * L + lb];
      r += ri * std::fabs(dq[i]);
    }
    rates[p] = r;
  }
}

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

SegmentResult SegmentChecker::check(const double* a, const double* b) { return check(a, b, padding_); }

SegmentResult SegmentChecker::check(const double* a, const double* b, double padding) {
  SegmentResult out;
  const int P = w_.n_pairs(scope_);
  if (P == 0) return out;
  const int n = w_.kin.n_dof, L = w_.kin.n_links, Bm = w_.robot.size();
  dq_.resize(n), q_.resize(n), rates_.resize(P), self_extra_.resize(w_.n_self(scope_)), body_extra_.resize(Bm);
  for (int i = 0; i < n; ++i) dq_[i] = b[i] - a[i];
  pair_rates(w_, scope_, dq_.data(), rates_.data());
  // a world pair moves with its link alone: one rate per robot body
  body_rate_.assign(Bm, 0.0);
  for (int m = 0; m < Bm; ++m)
    for (int i = 0; i < n; ++i) body_rate_[m] += w_.link_rates[static_cast<size_t>(i) * L + w_.body_link[m]] * std::fabs(dq_[i]);
  for (double& r : rates_) r = std::max(r, kStaticRate);
  world_rate_bounds(w_, scope_, rates_.data(), rmax_);
  const double limit = padding + kContactTol;
  QueryScratch& s = thread_scratch(w_);
  stack_.assign(1, {0.0, 1.0, 0});
  while (!stack_.empty()) {
    const Span span = stack_.back();
    stack_.pop_back();
    out.depth = std::max(out.depth, span.depth);
    if (out.n_boolean + out.n_distance >= max_samples_) {
      out.free = false;
      out.certified = false;
      return out;
    }
    const double t = 0.5 * (span.t0 + span.t1);
    const double rho = 0.5 * (span.t1 - span.t0) * (1.0 + 1e-9);  // the interval, endpoints included
    for (int i = 0; i < n; ++i) q_[i] = a[i] + t * dq_[i];
    pose_chunk<1>(w_, s, q_.data(), 1);
    PosedWorld pw(w_, s, 1, 0);
    for (size_t p = 0; p < self_extra_.size(); ++p) self_extra_[p] = rho * rates_[p];
    for (int m = 0; m < Bm; ++m) body_extra_[m] = rho * body_rate_[m];
    ++out.n_boolean;
    if (!pw.any_collision(scope_, padding, self_extra_.data(), body_extra_.data())) continue;  // span certified
    ++out.n_distance;
    const Nearest nr = pw.nearest(scope_, rates_.data(), rmax_.data(), limit, false, true);
    out.min_distance = std::min(out.min_distance, nr.smallest);
    if (nr.smallest <= limit) {
      out.free = false;
      out.t_collision = t;
      return out;
    }
    const double r = nr.score * kRadiusSafety;  // certifies (t - r, t + r)
    if (t + r < span.t1) stack_.push_back({t + r, span.t1, span.depth + 1});
    if (t - r > span.t0) stack_.push_back({span.t0, t - r, span.depth + 1});
  }
  return out;
}

SegmentResult segment_free(const CollisionWorld& w, Scope scope, const double* a, const double* b, double padding,
                           int64_t max_samples) {
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  SegmentChecker checker(w, scope, padding, max_samples);
  return checker.check(a, b);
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
  // Certify the path at padding c = upper - tol: a check that passes proves every distance > c;
  // one that fails at a sample lowers `upper` to that sample's distance; one that runs out of
  // samples (a grazing pass) backs c off towards the certified level.
  auto certified = [&](double c, double& seen) {
    seen = std::numeric_limits<double>::infinity();
    for (int k = 0; k + 1 < std::max(K, 2); ++k) {
      const double* a = path + static_cast<size_t>(k) * n;
      const double* b = K > 1 ? a + n : a;
      const SegmentResult r = checker.check(a, b, c);
      out.n_distance += r.n_distance;
      out.n_boolean += r.n_boolean;
      seen = std::min(seen, r.min_distance);
      if (!r.free) return false;
    }
    return true;
  };
  double seen = std::numeric_limits<double>::infinity();
  double c = std::max(0.0, out.upper - tol);
  if (known >= 0.0) {
    out.lower = known;
  } else {
    if (out.upper <= 0.0 || !certified(0.0, seen)) {  // not free: no certified clearance
      out.upper = std::min(out.upper, seen);
      return out;
    }
    out.lower = 0.0;
  }
  out.upper = std::min(out.upper, seen);
  for (int it = 0; it < 40 && out.upper - out.lower > tol; ++it) {
    c = std::max(c, out.lower + 0.25 * (out.upper - out.lower));
    c = std::min(c, out.upper - 0.5 * tol);
    if (certified(c, seen)) {
      out.lower = c;
      c = out.upper - tol;
    } else if (seen < out.upper) {
      out.upper = seen;
      c = out.upper - tol;
    } else {
      c = 0.5 * (out.lower + c);
    }
    out.upper = std::min(out.upper, seen);
  }
  return out;
}

}  // namespace fieldplan
