// Queries of one configuration: the world with the robot posed, and the boolean,
// per-pair, nearest-pair and all-pairs queries over the pairs of a scope.
//
// Broad phase: self pairs are culled by bounding spheres, then by oriented boxes;
// each robot body with world pairs descends the obstacle tree with its box, so
// obstacles and cloud points far from it cost only the nodes that prune them.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "distance.hpp"
#include "world.hpp"

namespace fieldplan {

// Per-thread working memory (sized on first use for each world shape).
struct QueryScratch {
  std::vector<Pose> link_pose, body_pose;
  std::vector<Vec3> body_centre;
  std::vector<WorldBox> body_box;
  std::vector<char> box_ready;
  std::vector<double> key;
  std::vector<int32_t> heap;
  int32_t stack[kTreeStack];
  PairScratch pair;

  void fit(const CollisionWorld& w) {
    const size_t Bm = w.robot.bodies.size();
    link_pose.resize(w.kin.n_links);
    body_pose.resize(Bm);
    body_centre.resize(Bm);
    body_box.resize(Bm);
    box_ready.resize(Bm);
    key.resize(w.self_pairs.size());
    heap.resize(w.self_pairs.size());
  }
};

// The calling thread's scratch, fitted to w.
QueryScratch& thread_scratch(const CollisionWorld& w);

// The result of a nearest-pair search: the lowest score (d_p - limit) / rate_p over the pairs,
// the pair realising it (-1: none), the smallest distance evaluated exactly and the witnesses.
struct Nearest {
  double score = std::numeric_limits<double>::infinity();
  int pair = -1;
  double smallest = std::numeric_limits<double>::infinity();
  Vec3 pa, pb;
};

class PosedWorld {
 public:
  // Poses the robot of w at q (n_dof values, assumed valid).
  PosedWorld(const CollisionWorld& w, QueryScratch& s, const double* q) : w_(w), s_(s) {
    w.kin.forward(q, s.link_pose.data());
    const auto& bodies = w.robot.bodies;
    for (size_t m = 0; m < bodies.size(); ++m) {
      s.body_pose[m] = s.link_pose[w.body_link[m]];
      s.body_centre[m] = s.body_pose[m].apply(bodies[m].centre);
      s.box_ready[m] = 0;
    }
  }

  const Pose* link_poses() const { return s_.link_pose.data(); }

  // Some pair of the scope within margin + kContactTol?
  bool any_collision(Scope scope, double margin) {
    const double lim = margin + kContactTol;
    for (int p = 0; p < w_.n_self(scope); ++p) {
      const BodyPair bp = w_.self_pairs[p];
      if (self_culled(bp, lim)) continue;
      if (intersect(robot_body(bp.a), robot_body(bp.b), margin, s_.pair)) return true;
    }
    return w_.n_world(scope) > 0 && !w_.tree.empty() && world_hit(margin, lim);
  }

  // out[p] (n_pairs(scope) entries): pair p within margin + kContactTol.
  void pair_collisions(Scope scope, double margin, bool* out) {
    const double lim = margin + kContactTol;
    for (int p = 0; p < w_.n_pairs(scope); ++p) {
      const BodyPair bp = w_.pair(scope, p);
      if (w_.is_world(scope, p)) {
        out[p] = !world_culled(bp.a, bp.b, lim) && intersect(robot_body(bp.a), static_body(bp.b), margin, s_.pair);
      } else {
        out[p] = !self_culled(bp, lim) && intersect(robot_body(bp.a), robot_body(bp.b), margin, s_.pair);
      }
    }
  }

  // Lowest (d_p - limit) / rates[p] over the scope's pairs. `rmax` (robot bodies): the largest rate
  // of each body's world pairs (0: none). `stop`: end at the first pair with d <= limit.
  Nearest nearest(Scope scope, const double* rates, const double* rmax, double limit, bool signed_distance, bool stop);

  // Signed distance and witnesses of every pair of the scope; a pair whose bounding spheres are
  // farther apart than cutoff[p] (nullptr: none) gets inf and NaN witnesses instead.
  void all_distances(Scope scope, const double* cutoff, double* d, double* pa, double* pb);

 private:
  PosedBody robot_body(int m) const { return {&w_.robot, m, &s_.body_pose[m]}; }
  PosedBody static_body(int s) const { return {&w_.statics, s, &w_.static_pose[s]}; }
  double robot_radius(int m) const { return w_.robot.bodies[m].radius; }

  const WorldBox& robot_box(int m) {
    if (!s_.box_ready[m]) {
      s_.body_box[m] = world_box(w_.robot.bodies[m].box, s_.body_pose[m]);
      s_.box_ready[m] = 1;
    }
    return s_.body_box[m];
  }

  bool self_culled(BodyPair bp, double lim) {
    if (spheres_apart(s_.body_centre[bp.a], robot_radius(bp.a), s_.body_centre[bp.b], robot_radius(bp.b), lim)) return true;
    return box_gap(robot_box(bp.a), robot_box(bp.b), lim + kBoundSlack) > lim + kBoundSlack;
  }

  bool world_culled(int m, int s, double lim) {
    if (spheres_apart(s_.body_centre[m], robot_radius(m), w_.static_centre[s], w_.static_radius[s], lim)) return true;
    return box_gap(robot_box(m), w_.static_box[s], lim + kBoundSlack) > lim + kBoundSlack;
  }

  bool world_hit(double margin, double lim);

  // Evaluates pair p (a, b) of the scope if it may score below n.score; returns the distance
  // (inf when skipped) and, when the bodies are apart, the plane normal . x = h through a's
  // witness facing b (h = inf otherwise).
  double try_pair(Scope scope, int p, const double* rates, double limit, bool signed_distance, Nearest& n,
                  Vec3& normal, double& h);

  void world_nearest(Scope scope, const double* rates, const double* rmax, double limit, bool signed_distance,
                     bool stop, Nearest& n, bool& hit);

  const CollisionWorld& w_;
  QueryScratch& s_;
};

}  // namespace fieldplan
