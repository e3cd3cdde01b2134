// The state a collision query reads: the robot's kinematics and link bodies, the
// obstacles with their tree, and the checked pairs. Built once; a scene change
// replaces the obstacles, moves one in place or gives one new bodies. Each obstacle body has a
// declared speed bound [m/s] (0: static): a query given a time horizon sees every
// obstacle grown by its speed times the horizon, which holds all the places it can
// reach in that time.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <shared_mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "collision/sphere_cover.hpp"
#include "geometry/bounds.hpp"
#include "geometry/bvh.hpp"
#include "geometry/convex.hpp"
#include "robot/kinematics.hpp"

namespace fieldplan {

// Which pairs a query checks: all of them, link-link only, or link-obstacle only.
enum Scope : int32_t { kScopeAll = 0, kScopeSelf = 1, kScopeWorld = 2 };

// Two bodies: self pairs index robot bodies a, b; world pairs robot body a and static body b.
struct BodyPair {
  int32_t a, b;
};

// One obstacle: its bodies in its own frame, its world pose, its speed bound [m/s] and the robot
// bodies it is checked against (an obstacle allowed to touch a link is not checked against it).
// A point cloud keeps only its sphere centres (obstacle frame) and radius, in place of `bodies`.
// `acceleration` bounds how fast the velocity of any of its points changes [m/s^2] (inf: no bound
// declared); `velocity` is a tracker's measurement of its velocity [m/s] at its pose, when
// `tracked`; `shape_version` counts the times its bodies were replaced.
struct Obstacle {
  BodySet bodies;
  Pose pose;
  double speed = 0.0;
  double acceleration = std::numeric_limits<double>::infinity();
  Vec3 velocity;
  bool tracked = false;
  uint64_t shape_version = 0;
  std::vector<int32_t> checked;
  std::vector<Vec3> sphere_centres;
  double sphere_radius = 0.0;

  int size() const { return sphere_centres.empty() ? bodies.size() : static_cast<int>(sphere_centres.size()); }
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
    robot_cover = build_sphere_covers(robot);
    rebuild();
  }

  // Replaces every obstacle.
  void set_obstacles(std::vector<Obstacle> replacement) {
    std::unique_lock<std::shared_mutex> lock(mutex);
    for (const Obstacle& o : replacement) validate(o);
    obstacles = std::move(replacement);
    ++generation;
    rebuild();
  }

  // Obstacle `index` gets the world pose `pose` and, when `velocity` is given, a tracker's velocity
  // [m/s] (else none: the velocity is to be estimated from its poses); nothing else is rebuilt.
  void move_obstacle(int index, const Pose& pose, const Vec3* velocity = nullptr) {
    std::unique_lock<std::shared_mutex> lock(mutex);
    check_index(index);
    if (velocity && !(std::isfinite(velocity->x) && std::isfinite(velocity->y) && std::isfinite(velocity->z)))
      throw std::invalid_argument("an obstacle's velocity must be finite");
    obstacles[index].pose = pose;
    obstacles[index].tracked = velocity != nullptr;
    if (velocity) obstacles[index].velocity = *velocity;
    place_obstacle(index);
    tree.refit(obstacle_begin[index], obstacle_begin[index + 1], static_centre, static_radius);
  }

  // Obstacle `index` gets new bodies (its pose, speed bound and checked robot bodies stay): the
  // obstacle arrays, pairs and tree are rebuilt in time linear in the obstacle bodies, the other
  // obstacles' bodies copied rather than packed again.
  void replace_obstacle(int index, const BodySet& bodies) {
    std::unique_lock<std::shared_mutex> lock(mutex);
    check_index(index);
    obstacles[index].bodies = bodies;  // copy-assignment reuses the old bodies' storage
    obstacles[index].sphere_centres.clear();
    ++obstacles[index].shape_version;
    rebuild();
  }

  // Obstacle `index` becomes spheres of `radius` at the n centres xyz (n, 3) (its frame): a point
  // cloud. The centres are copied into the obstacle's storage, which a cloud replaced every tick
  // reuses.
  void replace_obstacle_spheres(int index, const double* xyz, size_t n, double radius) {
    std::unique_lock<std::shared_mutex> lock(mutex);
    check_index(index);
    Obstacle& o = obstacles[index];
    o.bodies.clear();
    o.sphere_centres.resize(n);
    for (size_t i = 0; i < n; ++i) o.sphere_centres[i] = {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]};
    o.sphere_radius = radius;
    ++o.shape_version;
    rebuild();
  }

  int n_obstacles() const { return static_cast<int>(obstacles.size()); }

  // Is static body s a sphere of a point cloud (its bounding sphere is the body itself)?
  bool is_cloud_sphere(int s) const { return cloud_shape[static_shape[s]] != 0; }

  // The world pair of static body s and robot body m, -1 when they are not checked.
  int world_pair(int s, int m) const {
    const int o = static_obstacle[s];
    const int rank = checked_rank[static_cast<size_t>(o) * robot.bodies.size() + m];
    if (rank < 0) return -1;
    return pair_begin[o] + (s - obstacle_begin[o]) * static_cast<int>(obstacles[o].checked.size()) + rank;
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
  SphereCovers robot_cover;  // checked before the exact tests (see sphere_cover.hpp)
  std::vector<int32_t> body_link;
  std::vector<BodyPair> self_pairs;

  std::vector<Obstacle> obstacles;
  std::vector<int32_t> obstacle_begin;  // (n_obstacles + 1,): obstacle k owns statics [begin[k], begin[k + 1])
  // Static body s has the shape statics.bodies[static_shape[s]], posed at its obstacle's pose and
  // boxed by shape_box of that shape: every obstacle's bodies in obstacle order, except that the
  // spheres of a point cloud share one shape, a sphere at the origin (cloud_shape), placed by their
  // centres alone (static_centre): a cloud replaced every tick writes little more than its centres.
  BodySet statics;
  std::vector<int32_t> static_shape;
  std::vector<WorldBox> shape_box;
  std::vector<char> cloud_shape;
  std::vector<Vec3> static_centre;  // world bounding-sphere centres
  std::vector<double> static_radius;
  ObstacleTree tree;
  std::vector<double> static_speed;  // [m/s] per static body
  uint64_t layout = 0;               // counts rebuilds: pair indices change with it
  uint64_t generation = 0;           // counts set_obstacles: obstacle indices change with it
  double max_static_speed = 0.0;
  std::vector<BodyPair> world_pairs;
  std::vector<int32_t> static_obstacle;  // obstacle of each static body
  std::vector<int32_t> pair_begin;       // (n_obstacles + 1,): obstacle k owns world pairs [begin[k], begin[k + 1])
  std::vector<int32_t> checked_rank;     // (obstacle, robot body) -> rank in the obstacle's `checked`, -1: none
  std::vector<char> has_world;           // robot body has some world pair
  // Rates of a nearest-distance search: 1 for every pair (and robot body with world pairs).
  std::vector<double> unit_rates, unit_rmax;

  std::vector<double> reach, link_rates;

  // Queries hold it shared, updates exclusively (queries run without the GIL).
  mutable std::shared_mutex mutex;

 private:
  void validate(const Obstacle& o) const {
    if (!(o.speed >= 0.0) || !std::isfinite(o.speed)) throw std::invalid_argument("speed bounds must be finite and >= 0");
    if (!(o.acceleration >= 0.0)) throw std::invalid_argument("acceleration bounds must be >= 0 (inf: none)");
    std::vector<char> seen(robot.bodies.size(), 0);
    for (int32_t a : o.checked) {
      if (a < 0 || a >= robot.size()) throw std::invalid_argument("obstacle checked against a robot body that does not exist");
      if (seen[a]++) throw std::invalid_argument("obstacle checked twice against robot body " + std::to_string(a));
    }
  }

  void check_index(int index) const {
    if (index < 0 || index >= n_obstacles()) throw std::invalid_argument("no obstacle " + std::to_string(index));
  }

  // Everything derived from `obstacles`: bodies, poses, speeds, pairs (obstacle body-major, checked
  // robot bodies in their given order) and tree. Linear in the obstacle bodies and pairs.
  void rebuild() {
    statics.clear();  // refilled in place: a cloud replaced every tick allocates nothing
    static_shape.clear();
    cloud_shape.clear();
    for (const Obstacle& o : obstacles) {
      const int first = statics.size();
      if (o.sphere_centres.empty()) {
        append_bodies(statics, o.bodies);
        for (int b = first; b < statics.size(); ++b) static_shape.push_back(b);
      } else {
        append_spheres(statics, {Vec3{}}, o.sphere_radius);
        static_shape.insert(static_shape.end(), o.sphere_centres.size(), first);
      }
      cloud_shape.resize(statics.size(), !o.sphere_centres.empty());
    }
    const int S = static_cast<int>(static_shape.size());
    const size_t Bm = robot.bodies.size();
    shape_box.resize(statics.size());
    static_speed.resize(S);
    static_obstacle.resize(S);
    obstacle_begin.assign(1, 0);
    pair_begin.assign(1, 0);
    checked_rank.assign(obstacles.size() * Bm, -1);
    has_world.assign(Bm, 0);
    max_static_speed = 0.0;
    for (size_t k = 0; k < obstacles.size(); ++k) {
      const Obstacle& o = obstacles[k];
      const int begin = obstacle_begin.back(), end = begin + o.size();
      std::fill(static_speed.begin() + begin, static_speed.begin() + end, o.speed);
      std::fill(static_obstacle.begin() + begin, static_obstacle.begin() + end, static_cast<int32_t>(k));
      for (size_t r = 0; r < o.checked.size(); ++r) {
        checked_rank[k * Bm + o.checked[r]] = static_cast<int32_t>(r);
        if (end > begin) has_world[o.checked[r]] = 1;
      }
      obstacle_begin.push_back(end);
      pair_begin.push_back(pair_begin.back() + (end - begin) * static_cast<int32_t>(o.checked.size()));
      max_static_speed = std::max(max_static_speed, o.speed);
    }
    world_pairs.resize(pair_begin.back());
    for (size_t k = 0; k < obstacles.size(); ++k) {
      const std::vector<int32_t>& checked = obstacles[k].checked;
      BodyPair* out = world_pairs.data() + pair_begin[k];
      for (int s = obstacle_begin[k]; s < obstacle_begin[k + 1]; ++s)
        for (int32_t a : checked) *out++ = {a, s};
    }
    ++layout;
    static_centre.resize(S);
    static_radius.resize(S);
    for (int k = 0; k < n_obstacles(); ++k) place_obstacle(k);
    tree.build(static_centre, static_radius, static_speed);
    unit_rates.resize(self_pairs.size() + world_pairs.size(), 1.0);  // all ones: only new entries are written
    unit_rmax.assign(has_world.begin(), has_world.end());
  }

  // The boxes of obstacle k's shapes and the bounding spheres of its static bodies, from its pose.
  void place_obstacle(int k) {
    const Obstacle& o = obstacles[k];
    const int begin = obstacle_begin[k], end = obstacle_begin[k + 1];
    if (begin == end) return;
    if (o.sphere_centres.empty()) {
      for (int s = begin; s < end; ++s) {
        const int b = static_shape[s];
        const Body& body = statics.bodies[b];
        shape_box[b] = world_box(body.box, o.pose);
        static_centre[s] = o.pose.apply(body.centre);
        static_radius[s] = body.radius;
      }
      return;
    }
    for (int s = begin; s < end; ++s) {  // a cloud's shape has no box of its own
      static_centre[s] = o.pose.apply(o.sphere_centres[s - begin]);
      static_radius[s] = o.sphere_radius;
    }
  }
};

}  // namespace fieldplan
