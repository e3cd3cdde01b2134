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

#include "geometry/distance.hpp"
#include "collision/world.hpp"

namespace fieldplan {

// Per-thread working memory (sized on first use for each world shape).
struct QueryScratch {
  // the posed chunk (see pose_chunk): link poses, robot body centres (Bm, 3, kLanes) and the
  // bounding-sphere gaps of the self pairs (Ps, kLanes), lane j for configuration j
  std::vector<PoseLanes<kLanes>> links;
  std::vector<PoseLanes<1>> link;  // a chunk of one configuration
  std::vector<double> centre, self_gap;
  // the configuration being queried: body poses and boxes, made when first needed
  std::vector<Pose> body_pose;
  std::vector<WorldBox> body_box;
  std::vector<char> pose_ready, box_ready, cover_ready;
  std::vector<Vec3> cover;  // world centres of the robot bodies' cover spheres, made when first needed
  std::vector<double> key;
  std::vector<int32_t> heap;
  int32_t stack[kTreeStack];
  PairScratch pair;
  WarmStarts warm_starts;  // a table for callers without their own (see WarmStartScope)
  Pose sphere_pose;  // of the cloud sphere being queried (see PosedWorld::static_body)

  void fit(const CollisionWorld& w) {
    const size_t Bm = w.robot.bodies.size(), Ps = w.self_pairs.size();
    links.resize(w.kin.n_links);
    link.resize(w.kin.n_links);
    centre.resize(Bm * 3 * kLanes);
    self_gap.resize(Ps * kLanes);
    body_pose.resize(Bm);
    body_box.resize(Bm);
    pose_ready.resize(Bm);
    box_ready.resize(Bm);
    cover_ready.resize(Bm);
    cover.resize(w.robot_cover.centre.size());
    key.resize(Ps);
    heap.resize(Ps);
  }
};

// The calling thread's scratch, fitted to w.
QueryScratch& thread_scratch(const CollisionWorld& w);

// Switches GJK warm starts on for the pair queries of scratch s while it lives, kept in `table`:
// for one deterministic sequence of queries on one world layout (see warm_start.hpp).
class WarmStartScope {
 public:
  WarmStartScope(QueryScratch& s, WarmStarts& table) : s_(s), outer_(s.pair.warm) { s.pair.warm = &table; }
  ~WarmStartScope() { s_.pair.warm = outer_; }
  WarmStartScope(const WarmStartScope&) = delete;
  WarmStartScope& operator=(const WarmStartScope&) = delete;

 private:
  QueryScratch& s_;
  WarmStarts* outer_;  // the enclosing scope's table (nullptr: none)
};

// Poses the robot at `count` configurations, rows of Q: link poses, body centres and self-pair
// sphere gaps for all of them at once (L = kLanes), or for one (L = 1, count = 1). Then
// PosedWorld(w, s, j) queries configuration j.
template <int L>
void pose_chunk(const CollisionWorld& w, QueryScratch& s, const double* Q, int count);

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
  // Configuration `lane` of the chunk posed last by pose_chunk<L> on s.
  PosedWorld(const CollisionWorld& w, QueryScratch& s, int lanes, int lane) : w_(w), s_(s), lanes_(lanes), lane_(lane) {
    std::fill(s.pose_ready.begin(), s.pose_ready.end(), 0);
    std::fill(s.box_ready.begin(), s.box_ready.end(), 0);
    std::fill(s.cover_ready.begin(), s.cover_ready.end(), 0);
  }

  // From here on, any_collision and nearest see every obstacle grown by its speed bound times
  // `seconds` (see CollisionWorld); 0 (the default): obstacles as they are.
  void set_horizon(double seconds) { horizon_ = seconds; }

  // Some pair of the scope within its margin + kContactTol? Pair margins are `margin` plus, when
  // given, self_extra[p] for self pair p and body_extra[m] for the world pairs of robot body m.
  bool any_collision(Scope scope, double margin, const double* self_extra = nullptr,
                     const double* body_extra = nullptr) {
    for (int p = 0; p < w_.n_self(scope); ++p) {
      const double m = self_extra ? margin + self_extra[p] : margin;
      if (self_culled(p, m + kContactTol)) continue;
      const BodyPair bp = w_.self_pairs[p];
      if (intersect(robot_body(bp.a), robot_body(bp.b), m, s_.pair)) return true;
    }
    return w_.n_world(scope) > 0 && !w_.tree.empty() && world_hit(margin, body_extra);
  }

  // Calls visit(m, s, wp, margin_m) for each robot body m and static body s of world pair wp that
  // the broad phase cannot put beyond margin_m + kContactTol, margin_m = margin + body_extra[m]
  // (nullptr: none), while visit returns false; true when it stops.
  template <class Visit>
  bool visit_near_world(double margin, const double* body_extra, Visit&& visit);

  // Appends to `out` every pair of the scope the broad phase cannot put beyond its margin +
  // kContactTol (margins as any_collision): the pairs a padded check would have to test exactly.
  void near_pairs(Scope scope, double margin, const double* self_extra, const double* body_extra,
                  std::vector<int32_t>& out);

  // A lower bound [m] of pair p's distance (to the grown obstacle): its bounding spheres' gap.
  double pair_gap(Scope scope, int p) const {
    if (!w_.is_world(scope, p)) return self_gap(p);
    const BodyPair bp = w_.pair(scope, p);
    return sphere_gap(centre(bp.a), robot_radius(bp.a), w_.static_centre[bp.b], w_.static_radius[bp.b] + grown(bp.b));
  }

  // A lower bound [m] of pair p's distance (to the grown obstacle) from the bodies' boxes, exact up
  // to `stop` (beyond it: some value above stop).
  double pair_box_gap(Scope scope, int p, double stop) {
    const BodyPair bp = w_.pair(scope, p);
    const bool world = w_.is_world(scope, p);
    // the sphere covers first: their bound is often the larger one, and cheaper
    const double covered = world ? cover_static_gap(bp.a, bp.b, grown(bp.b)) : cover_gap(bp.a, bp.b);
    if (covered > stop) return covered;
    if (!world) return std::max(covered, box_gap(robot_box(bp.a), robot_box(bp.b), stop + kBoundSlack) - kBoundSlack);
    return std::max(covered, static_box_gap(robot_box(bp.a), bp.b, grown(bp.b), stop));
  }

  // out[p] (n_pairs(scope) entries): pair p within margin + kContactTol.
  void pair_collisions(Scope scope, double margin, bool* out) {
    const double lim = margin + kContactTol;
    for (int p = 0; p < w_.n_pairs(scope); ++p) {
      const BodyPair bp = w_.pair(scope, p);
      if (w_.is_world(scope, p)) {
        out[p] = !world_culled(bp.a, bp.b, lim) && intersect(robot_body(bp.a), static_body(bp.b), margin, s_.pair);
      } else {
        out[p] = !self_culled(p, lim) && intersect(robot_body(bp.a), robot_body(bp.b), margin, s_.pair);
      }
    }
  }

  // Lowest (d_p - limit) / rates[p] over the scope's pairs. `rmax` (robot bodies): the largest rate
  // of each body's world pairs (0: none). `stop`: end at the first pair with d <= limit. Distances
  // are to the grown obstacles (see set_horizon); witnesses lie on the true ones.
  Nearest nearest(Scope scope, const double* rates, const double* rmax, double limit, bool signed_distance, bool stop);

  // The obstacle nearest robot body m (grown, see set_horizon) among its world pairs closer than
  // `cutoff` [m]: Nearest::score is its distance, pair its world-pair index (-1: none that close).
  Nearest body_nearest(int m, double cutoff);

  // Signed (unsigned: 0 on overlap) distance of pair p of the scope, to the grown obstacle (see
  // set_horizon), or kAbove once it is surely above `cutoff` [m]; `loose` as distance()'s, its
  // offset too of the distance to the grown obstacle.
  DistanceResult pair_distance(Scope scope, int p, double cutoff, bool signed_distance = true, LooseStop loose = {}) {
    const BodyPair bp = w_.pair(scope, p);
    if (!w_.is_world(scope, p)) {
      if (self_gap(p) > cutoff) return {DistanceStatus::kAbove, cutoff, {}, {}};
      return distance(robot_body(bp.a), robot_body(bp.b), signed_distance, cutoff, s_.pair, loose);
    }
    const double g = grown(bp.b);
    if (spheres_apart(centre(bp.a), robot_radius(bp.a), w_.static_centre[bp.b], w_.static_radius[bp.b] + g, cutoff))
      return {DistanceStatus::kAbove, cutoff, {}, {}};
    loose.offset += g;
    DistanceResult r = distance(robot_body(bp.a), static_body(bp.b), signed_distance, cutoff + g, s_.pair, loose);
    r.distance -= g;
    r.lower -= g;
    return r;
  }

  // World pose of link l in this configuration.
  Pose link_pose(int l) const { return lanes_ == 1 ? s_.link[l].lane(0) : s_.links[l].lane(lane_); }

  const CollisionWorld& world() const { return w_; }
  // Robot body m's bounding sphere in this configuration: its centre and radius [m].
  Vec3 body_centre(int m) const { return centre(m); }
  double body_radius(int m) const { return robot_radius(m); }

  // Signed distance of robot body m and static body s translated by `shift` [m] (the obstacle where
  // it will be after moving by it), or kAbove once surely above `cutoff`. No warm start.
  DistanceResult shifted_distance(int m, int s, Vec3 shift, double cutoff) {
    PosedBody b = static_body(s);
    Pose moved = *b.pose;
    moved.m[3] += shift.x, moved.m[7] += shift.y, moved.m[11] += shift.z;
    b.pose = &moved;
    b.id = -1;
    PosedBody a = robot_body(m);
    a.id = -1;
    return distance(a, b, true, cutoff, s_.pair);
  }

  // Calls visit(s, wp) for each static body s of a moving obstacle (speed bound > 0) that has world
  // pair wp with robot body m and lies under a tree node whose box comes within `thr` [m] of m's
  // bounding sphere; nodes over static obstacles only are skipped whole. visit may lower thr (a
  // nearest search: the nearer child is visited first).
  template <class Visit>
  void visit_moving(int m, double& thr, Visit&& visit) {
    visit_moving_near(m, centre(m), robot_radius(m), thr, visit);
  }
  // The same for the tree nodes within thr of the sphere (c, r) instead of m's bounding sphere: a
  // cover sphere of m (see cover_centres) visits far fewer of a dense cloud's bodies.
  template <class Visit>
  void visit_moving_near(int m, Vec3 c, double r, double& thr, Visit&& visit) {
    const ObstacleTree& tree = w_.tree;
    if (tree.empty() || !w_.has_world[m]) return;
    const Aabb mb = {c, c};  // the box's distance to the centre, less r: the sphere's (tighter than its box's)
    int32_t* stack = s_.stack;
    stack[0] = 0;
    int sp = 1;
    while (sp > 0) {
      const int i = stack[--sp];
      if (!(tree.speed[i] > 0.0) || far_apart(gap2(tree.box[i], mb), thr + r)) continue;
      if (!tree.is_leaf(i)) {
        const int a = 2 * i + 1, b = 2 * i + 2;
        const bool a_first = gap2(tree.box[a], mb) <= gap2(tree.box[b], mb);
        stack[sp++] = a_first ? b : a;
        stack[sp++] = a_first ? a : b;
        continue;
      }
      for (int k = tree.first[i]; k < tree.last[i]; ++k) {
        const int s = tree.item[k];
        if (!(w_.static_speed[s] > 0.0)) continue;
        const int wp = w_.world_pair(s, m);
        if (wp >= 0) visit(s, wp);
      }
    }
  }

  // Robot body m's cover spheres (sphere_cover.hpp; their union holds the body): how many, the
  // world centre and the radius [m] of the i-th.
  int cover_count(int m) const { return w_.robot_cover.count(m); }
  Vec3 cover_centre(int m, int i) { return cover_centres(m)[i]; }
  double cover_radius(int m, int i) const { return w_.robot_cover.radius[w_.robot_cover.begin[m] + i]; }

  // Signed distance and witnesses of every pair of the scope; a pair whose bounding spheres are
  // farther apart than cutoff[p] (nullptr: none) gets inf and NaN witnesses instead.
  void all_distances(Scope scope, const double* cutoff, double* d, double* pa, double* pb);

 private:
  Vec3 centre(int m) const {
    const double* c = &s_.centre[static_cast<size_t>(m) * 3 * kLanes + lane_];
    return {c[0], c[kLanes], c[2 * kLanes]};
  }
  double self_gap(int p) const { return s_.self_gap[static_cast<size_t>(p) * kLanes + lane_]; }

  const Pose& body_pose(int m) {
    if (!s_.pose_ready[m]) {
      s_.body_pose[m] = link_pose(w_.body_link[m]);
      s_.pose_ready[m] = 1;
    }
    return s_.body_pose[m];
  }

  PosedBody robot_body(int m) { return {&w_.robot, m, &body_pose(m), m}; }
  // Valid until the next call: a cloud's sphere is posed in the scratch by its centre alone.
  PosedBody static_body(int s) const {
    const int b = w_.static_shape[s];
    const int id = w_.robot.size() + s;
    if (!w_.cloud_shape[b]) return {&w_.statics, b, &w_.obstacles[w_.static_obstacle[s]].pose, id};
    const Vec3 c = w_.static_centre[s];
    Pose& pose = s_.sphere_pose;
    pose.m[3] = c.x, pose.m[7] = c.y, pose.m[11] = c.z;
    return {&w_.statics, b, &pose, id};
  }

  // A lower bound [m] of the distance between a body inside `box` and static body s grown by g,
  // exact up to `stop` (beyond it: some value above stop). A cloud's sphere is its bounding sphere.
  double static_box_gap(const WorldBox& box, int s, double g, double stop) const {
    if (w_.is_cloud_sphere(s)) return box_sphere_gap(box, w_.static_centre[s], w_.static_radius[s] + g) - kBoundSlack;
    return box_gap(box, w_.shape_box[w_.static_shape[s]], stop + g + kBoundSlack) - kBoundSlack - g;
  }
  double robot_radius(int m) const { return w_.robot.bodies[m].radius; }

  const WorldBox& robot_box(int m) {
    if (!s_.box_ready[m]) {
      s_.body_box[m] = world_box(w_.robot.bodies[m].box, body_pose(m));
      s_.box_ready[m] = 1;
    }
    return s_.body_box[m];
  }

  bool self_culled(int p, double lim) {
    if (self_gap(p) > lim) return true;
    const BodyPair bp = w_.self_pairs[p];
    if (cover_gap(bp.a, bp.b) > lim) return true;
    return box_gap(robot_box(bp.a), robot_box(bp.b), lim + kBoundSlack) > lim + kBoundSlack;
  }

  // World centres of robot body m's cover spheres (see sphere_cover.hpp).
  const Vec3* cover_centres(int m) {
    const SphereCovers& c = w_.robot_cover;
    Vec3* out = &s_.cover[c.begin[m]];
    if (!s_.cover_ready[m]) {
      const Pose& T = body_pose(m);
      for (int k = c.begin[m]; k < c.begin[m + 1]; ++k) out[k - c.begin[m]] = T.apply(c.centre[k]);
      s_.cover_ready[m] = 1;
    }
    return out;
  }

  // A lower bound [m] of the distance of robot bodies a and b from their covers: the least gap of
  // their spheres (every one: a partial least would not bound), -inf unless the covers are apart
  // (a union of spheres bounds a separation, not a penetration depth).
  double cover_gap(int a, int b) {
    const SphereCovers& c = w_.robot_cover;
    const Vec3 *ca = cover_centres(a), *cb = cover_centres(b);
    const double* ra = &c.radius[c.begin[a]];
    const double* rb = &c.radius[c.begin[b]];
    double g = std::numeric_limits<double>::infinity();
    for (int i = 0; i < c.count(a); ++i)
      for (int j = 0; j < c.count(b); ++j) {
        g = std::min(g, sphere_gap(ca[i], ra[i], cb[j], rb[j]) - kBoundSlack);
      }
    return separation(g);
  }
  static double separation(double g) { return g > 0.0 ? g : -std::numeric_limits<double>::infinity(); }

  // The same for robot body m and static body s grown by g: each cover sphere against s's box (a
  // cloud's sphere: against the sphere); -inf unless apart.
  double cover_static_gap(int m, int s, double g) {
    const SphereCovers& c = w_.robot_cover;
    const Vec3* cm = cover_centres(m);
    const double* rm = &c.radius[c.begin[m]];
    const bool cloud = w_.is_cloud_sphere(s);
    const WorldBox& box = w_.shape_box[w_.static_shape[s]];
    double out = std::numeric_limits<double>::infinity();
    for (int i = 0; i < c.count(m); ++i) {
      const double gap = cloud ? sphere_gap(cm[i], rm[i], w_.static_centre[s], w_.static_radius[s] + g)
                               : box_sphere_gap(box, cm[i], rm[i] + g);
      out = std::min(out, gap - kBoundSlack);
    }
    return separation(out);
  }

  bool world_culled(int m, int s, double lim) {
    if (spheres_apart(centre(m), robot_radius(m), w_.static_centre[s], w_.static_radius[s], lim)) return true;
    return static_box_gap(robot_box(m), s, 0.0, lim) > lim;
  }

  // How much static body s is grown by the horizon, and the most any is.
  double grown(int s) const { return horizon_ > 0.0 ? horizon_ * w_.static_speed[s] : 0.0; }
  // How much the bodies under tree node i are grown at most: nodes bound the true obstacles.
  double grown_node(int i) const { return horizon_ > 0.0 ? horizon_ * w_.tree.speed[i] : 0.0; }

  // Depth first over the obstacle tree: for each static body s under a node whose box, grown, comes
  // within `thr` [m] of `mb`, and which has a world pair wp with robot body m, calls visit(s, wp);
  // stops and returns true as soon as visit does.
  template <class Visit>
  bool visit_near_statics(int m, const Aabb& mb, double thr, Visit&& visit) {
    const ObstacleTree& tree = w_.tree;
    if (tree.empty()) return false;
    int32_t* stack = s_.stack;
    stack[0] = 0;
    int sp = 1;
    while (sp > 0) {
      const int i = stack[--sp];
      if (far_apart(gap2(tree.box[i], mb), thr + grown_node(i))) continue;
      if (!tree.is_leaf(i)) {
        stack[sp++] = 2 * i + 1;
        stack[sp++] = 2 * i + 2;
        continue;
      }
      for (int k = tree.first[i]; k < tree.last[i]; ++k) {
        const int s = tree.item[k];
        const int wp = w_.world_pair(s, m);
        if (wp >= 0 && visit(s, wp)) return true;
      }
    }
    return false;
  }

  // May static body s, grown, come within thr [m] of robot body m (its box `box`)? Sphere and box tests.
  bool world_near(int m, const WorldBox& box, int s, double thr) {
    const double g = grown(s);
    const Vec3 cs = w_.static_centre[s];
    const double rs = w_.static_radius[s] + g;
    if (spheres_apart(centre(m), robot_radius(m), cs, rs, thr)) return false;
    if (box_sphere_gap(box, cs, rs) > thr) return false;
    if (cover_static_gap(m, s, g) > thr) return false;
    return w_.is_cloud_sphere(s) || box_gap(box, w_.shape_box[w_.static_shape[s]], thr + g) <= thr + g;
  }

  bool world_hit(double margin, const double* body_extra);

  // Evaluates pair p (a, b) of the scope if it may score below n.score; returns the distance to
  // the grown obstacle (inf when skipped), and, when the bodies are apart, the plane normal . x = h
  // through a's witness facing b (h = inf otherwise).
  double try_pair(Scope scope, int p, const double* rates, double limit, bool signed_distance, Nearest& n,
                  Vec3& normal, double& h);

  // The world part of nearest() for the robot bodies m with rmax[m] > 0.
  void world_nearest(Scope scope, const double* rates, const double* rmax, double limit, bool signed_distance,
                     bool stop, Nearest& n, bool& hit, int only_body = -1);

  const CollisionWorld& w_;
  QueryScratch& s_;
  int lanes_, lane_;
  double horizon_ = 0.0;
};

template <class Visit>
inline bool PosedWorld::visit_near_world(double base_margin, const double* body_extra, Visit&& visit) {
  const ObstacleTree& tree = w_.tree;
  for (int m = w_.robot.size() - 1; m >= 0; --m) {  // distal links first: they hit most
    if (!w_.has_world[m]) continue;
    const double margin = body_extra ? base_margin + body_extra[m] : base_margin;
    const double thr = margin + kContactTol + kBoundSlack;
    if (far_apart(gap2(tree.box[0], aabb_of_sphere(centre(m), robot_radius(m))), thr + grown_node(0))) continue;
    const WorldBox& box = robot_box(m);
    const bool stop = visit_near_statics(m, aabb_of(box), thr, [&](int s, int wp) {
      return world_near(m, box, s, thr) && visit(m, s, wp, margin);
    });
    if (stop) return true;
  }
  return false;
}

}  // namespace fieldplan
