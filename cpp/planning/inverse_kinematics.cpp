#include "planning/inverse_kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <shared_mutex>

#include "planning/jacobian.hpp"

namespace fieldplan {
namespace {

constexpr double kDamping = 1e-2;  // [m] keeps steps bounded near singular postures
constexpr double kMaxStep = 0.2;   // [rad] largest step (2-norm) of one iteration

}  // namespace

PoseSolution solve_pose(const CollisionWorld& w, const LinkGoal& goal, const double* q0, const double* lower,
                        const double* upper, const std::vector<char>& movable, int iterations) {
  const KinematicTree& k = w.kin;
  const int n = k.n_dof, rows = goal.orientation ? 6 : 3;
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  PoseSolution out;
  out.q.assign(q0, q0 + n);
  std::vector<double> J(6 * static_cast<size_t>(n)), dq(n);
  QueryScratch& s = thread_scratch(w);
  for (int it = 0; it <= iterations; ++it) {
    pose_chunk<1>(w, s, out.q.data(), 1);
    const PosedWorld pw(w, s, 1, 0);
    const Pose T = pw.link_pose(goal.link);
    const GoalError e = goal_error(T, goal);
    if (e.within(goal)) {
      out.reached = true;
      return out;
    }
    if (it == iterations) break;
    frame_jacobian(k, pw, goal.link, T.translation(), J.data());
    for (int r = 0; r < rows; ++r)
      for (int i = 0; i < n; ++i)
        if (!movable.empty() && !movable[i]) J[r * n + i] = 0.0;
    const double x[6] = {e.position.x, e.position.y, e.position.z, e.rotation.x, e.rotation.y, e.rotation.z};
    damped_least_squares(J.data(), rows, n, kDamping, x, dq.data());
    double size = 0.0;
    for (double d : dq) size += d * d;
    size = std::sqrt(size);
    const double scale = size > kMaxStep ? kMaxStep / size : 1.0;
    for (int i = 0; i < n; ++i) out.q[i] = std::clamp(out.q[i] + scale * dq[i], lower[i], upper[i]);
  }
  return out;
}

}  // namespace fieldplan
