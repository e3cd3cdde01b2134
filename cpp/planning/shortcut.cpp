#include "planning/shortcut.hpp"

#include <algorithm>
#include <chrono>
#include <shared_mutex>

#include "planning/joint_path.hpp"

namespace fieldplan {

// A lazily accepted shortcut must pass this many boolean probes (see SegmentChecker::probe): most
// that collide fail one, and few that pass collide between them.
constexpr int kLazyProbes = 15;

LazyPath::LazyPath(std::vector<double> q, int n) : n_(n), q_(std::move(q)) {
  origin_.assign(std::max(size() - 1, 0), -1);
}

std::vector<char> LazyPath::verified() const {
  std::vector<char> out(origin_.size());
  for (size_t s = 0; s < origin_.size(); ++s) out[s] = origin_[s] < 0;
  return out;
}

void LazyPath::splice(int b, int e, const double* mid, int m, const int32_t* origins) {
  q_.erase(q_.begin() + static_cast<size_t>(b + 1) * n_, q_.begin() + static_cast<size_t>(e) * n_);
  q_.insert(q_.begin() + static_cast<size_t>(b + 1) * n_, mid, mid + static_cast<size_t>(m) * n_);
  origin_.erase(origin_.begin() + b, origin_.begin() + e);
  origin_.insert(origin_.begin() + b, origins, origins + m + 1);
}

void LazyPath::join(int i, int j) {
  stretches_.push_back({std::vector<double>(at(i), at(j) + n_), std::vector<int32_t>(&origin_[i], &origin_[j])});
  const int32_t id = static_cast<int32_t>(stretches_.size() - 1);
  splice(i, j, nullptr, 0, &id);
}

void LazyPath::bridge(int s0, const double* qa, int s1, const double* qb) {
  Stretch st;  // qa -> at(s0 + 1) ... at(s1) -> qb: the ends are pieces of certified segments
  st.q.assign(qa, qa + n_);
  st.q.insert(st.q.end(), at(s0 + 1), at(s1) + n_);
  st.q.insert(st.q.end(), qb, qb + n_);
  st.origin.push_back(-1);
  st.origin.insert(st.origin.end(), &origin_[s0 + 1], &origin_[s1]);
  st.origin.push_back(-1);
  stretches_.push_back(std::move(st));
  std::vector<double> mid(qa, qa + n_);
  mid.insert(mid.end(), qb, qb + n_);
  const int32_t origins[3] = {-1, static_cast<int32_t>(stretches_.size() - 1), -1};
  splice(s0, s1 + 1, mid.data(), 2, origins);
}

void LazyPath::expand(int s) {
  const Stretch st = stretches_[origin_[s]];  // a copy: splice may not alias it
  const int m = static_cast<int>(st.q.size() / n_) - 2;
  splice(s, s + 1, st.q.data() + n_, m, st.origin.data());
}

bool LazyPath::certify(int s, Checks& checks) {
  if (certified(s)) return true;
  if (checks.free(at(s), at(s + 1), true)) {
    origin_[s] = -1;
    return true;
  }
  expand(s);
  return false;
}

void LazyPath::certify_all(Checks& checks) {
  for (int s = 0; s + 1 < size();)
    if (certify(s, checks)) ++s;  // else s is now the stretch's first segment
}

void LazyPath::drop_repeats() {
  for (int k = 1; k < size() && size() > 2;) {
    if (std::equal(at(k), at(k) + n_, at(k - 1))) {  // a zero-length segment k - 1: nothing to certify
      origin_.erase(origin_.begin() + (k - 1));
      q_.erase(q_.begin() + static_cast<size_t>(k) * n_, q_.begin() + static_cast<size_t>(k + 1) * n_);
    } else {
      ++k;
    }
  }
}

LazyPath shortcut(Checks& checks, std::vector<double> path, int n, int attempts, double min_gain, Random& rng,
                  const std::function<bool()>& late) {
  LazyPath P(std::move(path), n);
  auto K = [&] { return P.size(); };
  // greedy pass from the start: jump to the farthest directly reachable of two candidates
  for (int i = 0; i < K() - 2 && !late(); ++i)
    for (int j : {K() - 1, (i + K() - 1) / 2 + 1})
      if (j > i + 1 && checks.probe(P.at(i), P.at(j), kLazyProbes)) {
        P.join(i, j);
        break;
      }
  auto two = [&](int m, int& i, int& j) {  // two distinct indices of 0..m-1, in order
    i = static_cast<int>(rng.below(m));
    j = static_cast<int>(rng.below(m - 1));
    if (j >= i) ++j;
    if (i > j) std::swap(i, j);
  };
  for (int a = 0; a < attempts && K() > 2 && !late(); ++a) {
    int i, j;
    two(K(), i, j);
    if (j - i >= 2 && checks.probe(P.at(i), P.at(j), kLazyProbes)) P.join(i, j);
  }
  std::vector<double> qa(n), qb(n);
  for (int a = 0; a < attempts && K() > 2 && !late(); ++a) {
    int s0, s1;
    two(K() - 1, s0, s1);
    const double t0 = rng.uniform(), t1 = rng.uniform();
    for (int d = 0; d < n; ++d) {
      qa[d] = P.at(s0)[d] + t0 * (P.at(s0 + 1)[d] - P.at(s0)[d]);
      qb[d] = P.at(s1)[d] + t1 * (P.at(s1 + 1)[d] - P.at(s1)[d]);
    }
    double old = distance_between(qa.data(), P.at(s0 + 1), n) + distance_between(P.at(s1), qb.data(), n);
    for (int k = s0 + 1; k < s1; ++k) old += distance_between(P.at(k), P.at(k + 1), n);
    if (distance_between(qa.data(), qb.data(), n) >= old - 1e-12 - min_gain * path_length(P.waypoints(), n)) continue;
    if (!checks.probe(qa.data(), qb.data(), kLazyProbes)) continue;
    // qa and qb must lie on certified segments (the pieces they leave stay on the path); a lazy
    // one that fails gives way to its stretch, and this attempt ends
    if (!P.certify(s1, checks) || !P.certify(s0, checks)) continue;
    P.bridge(s0, qa.data(), s1, qb.data());
  }
  P.drop_repeats();
  return P;
}

std::vector<double> shortcut_path(const CollisionWorld& w, Scope scope, double padding, const std::vector<double>& path,
                                  int attempts, double min_gain, uint64_t seed, int64_t max_samples,
                                  double time_limit) {
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  Checks checks(w, scope, padding, max_samples);
  Random rng(seed);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                               std::chrono::duration<double>(time_limit));
  LazyPath P = shortcut(checks, path, w.kin.n_dof, attempts, min_gain, rng,
                        [&] { return std::chrono::steady_clock::now() >= deadline; });
  P.certify_all(checks);
  P.drop_repeats();
  return P.waypoints();
}

}  // namespace fieldplan
