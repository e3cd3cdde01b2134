// The state a collision query reads: the robot's kinematics and link bodies, the
// obstacles with their tree, and the checked pairs. Built once; a scene change
// replaces the obstacles or moves some of them in place. Each obstacle body has a
// declared speed bound [m/s] (0: static): a query given a time horizon sees every
// obstacle grown by its speed times the horizon, which holds all the places it can
// reach in that time.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <shared_mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "bounds.hpp"
#include "bvh.hpp"
#include "convex.hpp"
#include "kinematics.hpp"

namespace fieldplan {

// Which pairs a query checks: all of them, link-link only, or link-obstacle only.
enum Scope : int32_t { kScopeAll = 0, kScopeSelf = 1, kScopeWorld = 2 };

// Two bodies: self pairs index robot bodies a, b; world pairs robot body a and static body b.
struct BodyPair {
  int32_t a, b;
};

class CollisionWorld {
 public:
  // Robot body m is rigidly attached to link body_link[m] (its body frame is the link frame).
  CollisionWorld(KinematicTree kinematics, BodySet robot_bodies, std::vector<int32_t> links, std::vector<BodyPair> pairs)
      : kin(std::move(kinematics)), robot(std::move(robot_bodies)), body_link(std::move(links)), self_pairs(std::move(pairs)) {
    kin.validate();
    if (static_cast<int>(body_link.size()) != robot.size()) throw std::invalid_argument("one link per robot body expected");
    for (int32_t l : body_link)
      if (l < 0 || l >= kin.n_links) throw std::invalid_argument("robot body attached to an unknown link");
    for (const BodyPair& p : self_pairs)
      if (p.a < 0 || p.b < 0 || p.a >= robot.size() || p.b >= robot.size() || p.a == p.b)
        throw std::invalid_argument("self pair outside the robot bodies");
    link_rates.assign(static_cast<size_t>(kin.n_dof) * kin.n_links, 0.0);
    reach.assign(static_cast<size_t>(kin.n_links) * kin.n_links, 0.0);
    set_obstacles(BodySet(), {}, {});
  }

  // Replaces every obstacle: bodies posed at `poses` (one per body), their speed bounds [m/s] (one
  // per body, or empty: all static) and the pairs they are checked in.
  void set_obstacles(BodySet bodies, std::vector<Pose> poses, std::vector<BodyPair> pairs,
                     std::vector<double> speeds = {}) {
    std::unique_lock<std::shared_mutex> lock(mutex);
    if (static_cast<int>(poses.size()) != bodies.size()) throw std::invalid_argument("one pose per obstacle body expected");
    if (speeds.empty()) speeds.assign(poses.size(), 0.0);
    if (speeds.size() != poses.size()) throw std::invalid_argument("one speed bound per obstacle body expected");
    for (double v : speeds)
      if (!(v >= 0.0) || !std::isfinite(v)) throw std::invalid_argument("speed bounds must be finite and >= 0");
    for (const BodyPair& p : pairs)
      if (p.a < 0 || p.a >= robot.size() || p.b < 0 || p.b >= bodies.size())
        throw std::invalid_argument("world pair outside the bodies");
    statics = std::move(bodies);
    static_pose = std::move(poses);
    world_pairs = std::move(pairs);
    static_speed = std::move(speeds);
    ++layout;
    max_static_speed = 0.0;
    for (double v : static_speed) max_static_speed = std::max(max_static_speed, v);
    const int S = statics.size();
    static_centre.resize(S);
    static_radius.resize(S);
    static_box.resize(S);
    for (int s = 0; s < S; ++s) place_static(s);
    tree.build(static_centre, static_radius);
    const size_t Bm = robot.bodies.size();
    item_pair.assign(static_cast<size_t>(S) * Bm, -1);
    has_world.assign(Bm, 0);
    for (size_t p = 0; p < world_pairs.size(); ++p) {
      const BodyPair& wp = world_pairs[p];
      item_pair[static_cast<size_t>(tree.position[wp.b]) * Bm + wp.a] = static_cast<int32_t>(p);
      has_world[wp.a] = 1;
    }
    unit_rates.assign(self_pairs.size() + world_pairs.size(), 1.0);
    unit_rmax.assign(has_world.begin(), has_world.end());
  }

  // Obstacle bodies [begin, end) (all of one obstacle) get the world pose `pose`.
  void move_obstacle(int begin, int end, const Pose& pose) {
    std::unique_lock<std::shared_mutex> lock(mutex);
    if (begin < 0 || end > statics.size() || begin > end) throw std::invalid_argument("obstacle bodies out of range");
    std::vector<int32_t> moved;
    for (int s = begin; s < end; ++s) {
      static_pose[s] = pose;
      place_static(s);
      moved.push_back(s);
    }
    tree.refit(moved, static_centre, static_radius);
  }

  // (n_links, n_links) row-major: reach[k][l] bounds the distance [m] from the origin of link k's
  // joint to any point of link l's body over all configurations (0 unless k is l or an ancestor).
  // Sets the link rates: link_rates[i][l] bounds how fast any point of link l's body moves per unit
  // of joint i (see motion.hpp).
  void set_reach(std::vector<double> r) {
    std::unique_lock<std::shared_mutex> lock(mutex);
    const size_t L = kin.n_links;
    if (r.size() != L * L) throw std::invalid_argument("reach must be (n_links, n_links)");
    reach = std::move(r);
    link_rates.assign(static_cast<size_t>(kin.n_dof) * L, 0.0);
    for (size_t l = 0; l < L; ++l)
      for (int k = static_cast<int>(l); k >= 0; k = kin.parent[k]) {
        const double rk = reach[k * L + l];
        if (kin.kind[k] == kFixed || !(rk > 0.0)) continue;
        link_rates[static_cast<size_t>(kin.qidx[k]) * L + l] +=
            std::fabs(kin.mult[k]) * (kin.kind[k] == kRevolute ? rk : 1.0);
      }
  }

  int n_self(Scope scope) const { return scope == kScopeWorld ? 0 : static_cast<int>(self_pairs.size()); }
  int n_world(Scope scope) const { return scope == kScopeSelf ? 0 : static_cast<int>(world_pairs.size()); }
  int n_pairs(Scope scope) const { return n_self(scope) + n_world(scope); }
  // Pair p of a scope: self pairs first, then world pairs.
  bool is_world(Scope scope, int p) const { return p >= n_self(scope); }
  BodyPair pair(Scope scope, int p) const {
    const int ns = n_self(scope);
    return p < ns ? self_pairs[p] : world_pairs[p - ns];
  }

  KinematicTree kin;
  BodySet robot;
  std::vector<int32_t> body_link;
  std::vector<BodyPair> self_pairs;

  BodySet statics;
  std::vector<Pose> static_pose;
  std::vector<Vec3> static_centre;  // world bounding-sphere centres
  std::vector<double> static_radius;
  std::vector<WorldBox> static_box;
  ObstacleTree tree;
  std::vector<double> static_speed;  // [m/s] per static body
  uint64_t layout = 0;               // counts set_obstacles calls: pair indices change with it
  double max_static_speed = 0.0;
  std::vector<BodyPair> world_pairs;
  std::vector<int32_t> item_pair;  // (tree item position, robot body) -> world pair index, -1: none
  std::vector<char> has_world;     // robot body has some world pair
  // Rates of a nearest-distance search: 1 for every pair (and robot body with world pairs).
  std::vector<double> unit_rates, unit_rmax;

  std::vector<double> reach, link_rates;

  // Queries hold it shared, updates exclusively (queries run without the GIL).
  mutable std::shared_mutex mutex;

 private:
  void place_static(int s) {
    const Body& b = statics.bodies[s];
    static_centre[s] = static_pose[s].apply(b.centre);
    static_radius[s] = b.radius;
    static_box[s] = world_box(b.box, static_pose[s]);
  }
};

}  // namespace fieldplan
