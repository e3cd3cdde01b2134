// Forward kinematics and point Jacobians over many configurations, on one thread or the pool.
#pragma once

#include <cstdint>

#include "robot/kinematics.hpp"

namespace fieldplan {

// Link poses out (N, n_links, 4, 4); `stream`: non-temporal stores (out 16-byte aligned).
void fk_batch(const KinematicTree& k, const double* Q, int64_t N, int threads, bool stream, double* out);
// World points pos (N, K, 3) and Jacobians jac (N, K, 3, n_dof) of points (M, K, 3), M = 1 or N, on links (K,).
void point_jacobian_batch(const KinematicTree& k, const double* Q, int64_t N, const int32_t* links, int K,
                          const double* points, bool shared_points, int threads, double* pos, double* jac);

}  // namespace fieldplan
