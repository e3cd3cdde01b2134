#include "motion.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <shared_mutex>
#include <utility>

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

namespace {

// Gaps of [0, 1] outside the open intervals (t_k - r_k, t_k + r_k); the samples include 0 and 1.
void uncovered(std::vector<std::pair<double, double>>& samples, std::vector<std::pair<double, double>>& gaps) {
  std::sort(samples.begin(), samples.end());
  gaps.clear();
  double reach = samples[0].first + samples[0].second;
  for (size_t k = 1; k < samples.size(); ++k) {
    const double lo = samples[k].first - samples[k].second;
    if (lo >= reach) gaps.emplace_back(reach, lo);
    reach = std::max(reach, samples[k].first + samples[k].second);
  }
}

}  // namespace

SegmentResult segment_free(const CollisionWorld& w, Scope scope, const double* a, const double* b, double limit,
                                  int64_t max_samples) {
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  SegmentResult out;
  const int P = w.n_pairs(scope);
  if (P == 0) return out;
  const int n = w.kin.n_dof;
  std::vector<double> dq(n), q(n), rates(P), rmax;
  for (int i = 0; i < n; ++i) dq[i] = b[i] - a[i];
  pair_rates(w, scope, dq.data(), rates.data());
  const double max_rate = *std::max_element(rates.begin(), rates.end());
  for (double& r : rates) r = std::max(r, kStaticRate);
  world_rate_bounds(w, scope, rates.data(), rmax);
  // first round: the endpoints and interior samples spaced for a ~2 cm clearance
  const int n_inner = static_cast<int>(std::min(14.0, std::max(0.0, std::ceil(max_rate / 0.04) - 1.0)));
  std::vector<double> fresh(n_inner + 2);
  for (int k = 0; k <= n_inner + 1; ++k) fresh[k] = static_cast<double>(k) / (n_inner + 1);
  std::vector<std::pair<double, double>> samples, gaps;
  QueryScratch& s = thread_scratch(w);
  for (;;) {
    ++out.rounds;
    out.n_queries += static_cast<int64_t>(fresh.size());
    double t_bad = std::numeric_limits<double>::infinity();
    for (double t : fresh) {
      for (int i = 0; i < n; ++i) q[i] = a[i] + t * dq[i];
      pose_chunk<1>(w, s, q.data(), 1);
      PosedWorld pw(w, s, 1, 0);
      const Nearest nr = pw.nearest(scope, rates.data(), rmax.data(), limit, false, true);
      out.min_distance = std::min(out.min_distance, nr.smallest);
      if (nr.smallest <= limit) t_bad = std::min(t_bad, t);
      samples.emplace_back(t, nr.score * kRadiusSafety);
    }
    if (t_bad < std::numeric_limits<double>::infinity()) {
      out.free = false;
      out.t_collision = t_bad;
      return out;
    }
    uncovered(samples, gaps);
    if (gaps.empty()) return out;
    const int64_t remaining = max_samples - out.n_queries;
    if (remaining <= 0) {
      out.free = false;
      out.certified = false;
      return out;
    }
    fresh.clear();
    for (size_t g = 0; g < gaps.size() && static_cast<int64_t>(g) < remaining; ++g)
      fresh.push_back((gaps[g].first + gaps[g].second) * 0.5);
  }
}

}  // namespace fieldplan
