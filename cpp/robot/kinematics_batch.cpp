#include "robot/kinematics_batch.hpp"

#include <algorithm>
#include <vector>

#include "util/threads.hpp"

namespace fieldplan {

void fk_batch(const KinematicTree& k, const double* Q, int64_t N, int threads, bool stream, double* out) {
  parallel_blocks(N, threads, [&](int64_t begin, int64_t end) {
    std::vector<PoseLanes<kLanes>> T(k.n_links);
    for (int64_t r0 = begin; r0 < end; r0 += kLanes) {
      const int count = static_cast<int>(std::min<int64_t>(kLanes, end - r0));
      k.forward_lanes(Q + r0 * k.n_dof, count, T.data());
      for (int j = 0; j < count; ++j) write_matrices(T.data(), k.n_links, j, out + (r0 + j) * 16 * k.n_links, stream);
    }
    if (stream) stream_fence();
  });
}

void point_jacobian_batch(const KinematicTree& k, const double* Q, int64_t N, const int32_t* links, int K,
                          const double* points, bool shared_points, int threads, double* pos, double* jac) {
  parallel_blocks(N, threads, [&](int64_t begin, int64_t end) {
    std::vector<PoseLanes<1>> lanes(k.n_links);
    std::vector<Pose> T(k.n_links);
    for (int64_t r = begin; r < end; ++r) {
      k.forward_lanes(Q + r * k.n_dof, 1, lanes.data());
      for (int i = 0; i < k.n_links; ++i) T[i] = lanes[i].lane(0);
      k.point_jacobians(T.data(), links, points + (shared_points ? 0 : r * 3 * K), K, pos + r * 3 * K,
                        jac + r * 3 * K * k.n_dof);
    }
  });
}

}  // namespace fieldplan
