// The Python object CollisionWorld: a shared world and the joint bounds its queries enforce.
// Planning and the reactive controller take it too, so it lives apart from collision.cpp.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "bindings/convert.hpp"
#include "collision/batch.hpp"
#include "collision/world.hpp"

namespace fieldplan::bindings {

struct WorldHandle {
  std::shared_ptr<CollisionWorld> world;
  std::vector<double> lo, hi;  // per-joint bounds every configuration must lie within

  JointBounds bounds() const { return {lo.data(), hi.data()}; }
  int n_dof() const { return world->kin.n_dof; }

  int64_t rows(const InF& Q) const {
    expect(Q.ndim() == 2 && static_cast<int>(Q.shape(1)) == n_dof(), "Q must be (N, n_dof), got " + shape_of(Q));
    return static_cast<int64_t>(Q.shape(0));
  }
  void check_shape(const InF& q) const {
    expect(q.ndim() == 1 && static_cast<int>(q.shape(0)) == n_dof(), "q must be (n_dof,), got " + shape_of(q));
  }
};

// Throws RefusedConfiguration for the first value of Q (K, n_dof) outside the handle's bounds.
inline void check_rows(const WorldHandle& h, const double* Q, int64_t K) {
  for (int64_t k = 0; k < K; ++k) {
    const int bad = h.bounds().first_bad(Q + k * h.n_dof(), h.n_dof());
    if (bad >= 0) throw RefusedConfiguration(k, bad);
  }
}

// Per-joint flags of the joints that may move (empty: all).
inline std::vector<char> movable_of(const WorldHandle& h, const InI& m) {
  expect(m.size() == 0 || static_cast<int>(m.size()) == h.n_dof(), "movable must have n_dof entries");
  return std::vector<char>(m.data(), m.data() + m.size());
}

}  // namespace fieldplan::bindings
