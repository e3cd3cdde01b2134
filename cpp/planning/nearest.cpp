#include "planning/nearest.hpp"

#include <cstddef>
#include <limits>

#include "util/clones.hpp"

namespace fieldplan {
namespace {

// dist[i] = sum over d of (col[d][i] - q[d])^2, the joints in order (no FMA: -ffp-contract=off).
FIELDPLAN_CLONES void squared_distances(const std::vector<std::vector<double>>& col, const double* q, int count,
                                        double* __restrict dist) {
  for (int i = 0; i < count; ++i) dist[i] = 0.0;
  for (std::size_t d = 0; d < col.size(); ++d) {
    const double* __restrict x = col[d].data();
    const double qd = q[d];
    for (int i = 0; i < count; ++i) {
      const double e = x[i] - qd;
      dist[i] = dist[i] + e * e;
    }
  }
}

}  // namespace

void NearestSet::add(const double* q) {
  for (int d = 0; d < n_; ++d) col_[d].push_back(q[d]);
  ++size_;
}

int NearestSet::nearest(const double* q, const char* skip) const {
  dist_.resize(size_);
  squared_distances(col_, q, size_, dist_.data());
  int best = -1;
  double bd = std::numeric_limits<double>::infinity();
  for (int i = 0; i < size_; ++i)
    if (dist_[i] < bd && !(skip && skip[i])) bd = dist_[i], best = i;
  return best;
}

}  // namespace fieldplan
