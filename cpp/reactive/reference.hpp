// A timed joint reference for the reactive controller to track: a piecewise cubic in time.
//
// Piece m holds on [breaks[m], breaks[m + 1]] and is q(t) = c0 + c1 tau + c2 tau^2 + c3 tau^3 in
// tau = t - breaks[m], its coefficients (c0, c1, c2, c3) each n_dof values. Before 0 it rests at
// its first position, from `duration()` on at `end` (the layout of fieldplan.Trajectory).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <utility>
#include <vector>

namespace fieldplan {

class JointReference {
 public:
  // breaks (M + 1,) from 0, never decreasing; coefficients (M, 4, n) row-major; end (n,).
  JointReference(std::vector<double> breaks, std::vector<double> coefficients, std::vector<double> end)
      : breaks_(std::move(breaks)), coefficients_(std::move(coefficients)), end_(std::move(end)) {
    const size_t n = end_.size(), M = breaks_.empty() ? 0 : breaks_.size() - 1;
    if (M == 0 || n == 0 || coefficients_.size() != M * 4 * n)
      throw std::invalid_argument("a reference needs breaks (M + 1,), coefficients (M, 4, n_dof) and end (n_dof,)");
    if (breaks_[0] != 0.0) throw std::invalid_argument("a reference's breaks must start at 0");
    for (size_t m = 0; m < M; ++m)
      if (!(breaks_[m + 1] >= breaks_[m]) || !std::isfinite(breaks_[m + 1]))
        throw std::invalid_argument("a reference's breaks must be finite and never decrease");
    for (double c : coefficients_)
      if (!std::isfinite(c)) throw std::invalid_argument("a reference's coefficients must be finite");
    for (double e : end_)
      if (!std::isfinite(e)) throw std::invalid_argument("a reference's end must be finite");
  }

  int n_dof() const { return static_cast<int>(end_.size()); }
  double duration() const { return breaks_.back(); }
  const std::vector<double>& end() const { return end_; }

  // Position q and velocity v (n_dof each) at time t [s].
  void sample(double t, double* q, double* v) const {
    const size_t n = end_.size();
    if (t >= duration()) {
      std::copy(end_.begin(), end_.end(), q);
      std::fill(v, v + n, 0.0);
      return;
    }
    const size_t M = breaks_.size() - 1;
    const double clamped = std::max(t, 0.0);
    // the last piece starting at or before t
    const size_t m = std::min<size_t>(
        M - 1, static_cast<size_t>(std::upper_bound(breaks_.begin(), breaks_.end(), clamped) - breaks_.begin()) - 1);
    const double tau = clamped - breaks_[m];
    const double* c = coefficients_.data() + m * 4 * n;
    for (size_t i = 0; i < n; ++i) {
      const double c0 = c[i], c1 = c[n + i], c2 = c[2 * n + i], c3 = c[3 * n + i];
      q[i] = c0 + tau * (c1 + tau * (c2 + tau * c3));
      v[i] = t < 0.0 ? 0.0 : c1 + tau * (2.0 * c2 + tau * 3.0 * c3);
    }
  }

 private:
  std::vector<double> breaks_, coefficients_, end_;
};

}  // namespace fieldplan
