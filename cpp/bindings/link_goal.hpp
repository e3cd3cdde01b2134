// A checked LinkGoal from Python's arguments: for solve_pose (planning.cpp) and the reactive
// controller's pose goals (reactive.cpp).
#pragma once

#include "bindings/convert.hpp"
#include "bindings/world_handle.hpp"
#include "planning/inverse_kinematics.hpp"

namespace fieldplan::bindings {

inline LinkGoal link_goal(const WorldHandle& h, int link, const InF& pose, bool orientation, double position_tolerance,
                          double orientation_tolerance) {
  expect(link >= 0 && link < h.world->kin.n_links, "goal link out of range");
  LinkGoal g;
  g.link = link;
  g.pose = pose_of(pose, "pose");
  g.orientation = orientation;
  g.position_tolerance = position_tolerance;
  g.orientation_tolerance = orientation_tolerance;
  return g;
}

}  // namespace fieldplan::bindings
