// Link pose goals and damped least-squares inverse kinematics.
#pragma once

#include <vector>

#include "collision/world.hpp"

namespace fieldplan {

// A goal pose of link `link`'s frame (its origin and, when `orientation`, its rotation).
struct LinkGoal {
  int link = -1;
  Pose pose;
  bool orientation = true;
  double position_tolerance = 1e-3;     // [m]
  double orientation_tolerance = 1e-2;  // [rad]
};

// Position error (goal - current) [m] and rotation-vector error [rad] of a link frame at T.
struct GoalError {
  Vec3 position, rotation;
  bool within(const LinkGoal& g) const {
    return norm(position) <= g.position_tolerance && (!g.orientation || norm(rotation) <= g.orientation_tolerance);
  }
};
inline GoalError goal_error(const Pose& T, const LinkGoal& g) {
  return {g.pose.translation() - T.translation(), g.orientation ? rotation_between(T, g.pose) : Vec3{}};
}

struct PoseSolution {
  std::vector<double> q;
  bool reached = false;
};

// Damped least-squares iterations from q0 (n_dof) toward the goal, joints clamped to [lower,
// upper], only the `movable` ones (empty: all) moving; at most `iterations`. Ignores collisions.
PoseSolution solve_pose(const CollisionWorld& w, const LinkGoal& goal, const double* q0, const double* lower,
                        const double* upper, const std::vector<char>& movable, int iterations = 300);

}  // namespace fieldplan
