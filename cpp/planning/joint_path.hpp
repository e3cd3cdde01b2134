// Joint-space paths as flat arrays of K waypoints of n values each.
#pragma once

#include <cmath>
#include <vector>

namespace fieldplan {

// Squared Euclidean distance [rad^2] between two configurations of n values.
inline double squared_distance(const double* a, const double* b, int n) {
  double s = 0.0;
  for (int i = 0; i < n; ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return s;
}

// Euclidean distance [rad] between two configurations of n values.
inline double distance_between(const double* a, const double* b, int n) { return std::sqrt(squared_distance(a, b, n)); }

// Joint-space length [rad] of a path (K, n).
inline double path_length(const std::vector<double>& path, int n) {
  double len = 0.0;
  for (size_t k = n; k < path.size(); k += n) len += distance_between(&path[k - n], &path[k], n);
  return len;
}

}  // namespace fieldplan
