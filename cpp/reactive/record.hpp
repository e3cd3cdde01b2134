// The motion a reactive controller has certified and executed, tick by tick: the way back to its
// haven (the configuration it started from).
//
// Segment j runs from configuration R_j to R_{j+1} = R_j + v_j dt at the constant joint velocity
// v_j; R_K is where the arm is now. Every segment was certified free of the static obstacles and
// of self-collision when it was taken, and consecutive velocities differ by at most the
// acceleration limits times dt, so the record replayed backwards (R_K -> R_{K-1} at -v_{K-1}, ...)
// is a certified motion the arm can follow. sweep(j)[m] bounds how far any point of robot body m
// travels along the record from R_0 to R_j (summed per segment from the world's link rates), so
// between R_i and R_j no point of body m is farther than |sweep(j)[m] - sweep(i)[m]| from where it is
// at either.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "collision/world.hpp"

namespace fieldplan {

class MotionRecord {
 public:
  // Starts over with the arm at rest at q (n_dof): the haven.
  void restart(const CollisionWorld& w, const double* q) {
    n_ = w.kin.n_dof;
    bodies_ = w.robot.size();
    configs_.assign(q, q + n_);
    velocities_.clear();
    sweeps_.assign(bodies_, 0.0);
    dt_ = 0.0;
  }
  bool started() const { return n_ > 0; }
  void stop() { n_ = 0; }

  int segments() const { return static_cast<int>(velocities_.size()) / std::max(n_, 1); }
  double dt() const { return dt_; }
  const double* config(int j) const { return configs_.data() + static_cast<size_t>(j) * n_; }
  const double* velocity(int j) const { return velocities_.data() + static_cast<size_t>(j) * n_; }
  const double* sweep(int j) const { return sweeps_.data() + static_cast<size_t>(j) * bodies_; }
  const double* end() const { return config(segments()); }

  // The arm moved from end() at velocity v (n_dof) for dt to `to`. A run of rests is kept as one.
  void append(const CollisionWorld& w, const double* v, double dt, const double* to) {
    const int K = segments();
    bool rest = true;
    for (int i = 0; i < n_; ++i) rest = rest && v[i] == 0.0;
    if (rest && K > 0) {
      bool was_rest = true;
      for (int i = 0; i < n_; ++i) was_rest = was_rest && velocity(K - 1)[i] == 0.0;
      if (was_rest) return;
    }
    dt_ = dt;
    const double* from = end();
    const int L = w.kin.n_links;
    const size_t row = sweeps_.size() - bodies_;
    sweeps_.resize(sweeps_.size() + bodies_);
    for (int m = 0; m < bodies_; ++m) {
      const int l = w.body_link[m];
      double s = 0.0;
      for (int i = 0; i < n_; ++i) s += std::fabs(to[i] - from[i]) * w.link_rates[static_cast<size_t>(i) * L + l];
      sweeps_[row + bodies_ + m] = sweeps_[row + m] + s;
    }
    velocities_.insert(velocities_.end(), v, v + n_);
    configs_.insert(configs_.end(), to, to + n_);
    if (segments() > kMaxSegments) forget(segments() - kMaxSegments / 2);
  }

  // Drops the last segment: the arm went back from its end to its start.
  void pop() {
    velocities_.resize(velocities_.size() - n_);
    configs_.resize(configs_.size() - n_);
    sweeps_.resize(sweeps_.size() - bodies_);
  }

  // Was the arm's configuration q (n_dof) reached as the record says (to rounding)?
  bool at_end(const double* q) const {
    const double* e = end();
    for (int i = 0; i < n_; ++i)
      if (std::fabs(q[i] - e[i]) > 1e-9 * (1.0 + std::fabs(e[i]))) return false;
    return true;
  }

 private:
  // The record keeps this many segments at most; past it the oldest half is dropped (the haven
  // moves to the oldest configuration kept).
  static constexpr int kMaxSegments = 1 << 15;

  void forget(int count) {
    velocities_.erase(velocities_.begin(), velocities_.begin() + static_cast<ptrdiff_t>(count) * n_);
    configs_.erase(configs_.begin(), configs_.begin() + static_cast<ptrdiff_t>(count) * n_);
    sweeps_.erase(sweeps_.begin(), sweeps_.begin() + static_cast<ptrdiff_t>(count) * bodies_);
  }

  int n_ = 0, bodies_ = 0;
  std::vector<double> configs_, velocities_, sweeps_;  // (K + 1, n), (K, n), (K + 1, bodies)
  double dt_ = 0.0;
};

}  // namespace fieldplan
