#include "collision/queries.hpp"

#include "util/clones.hpp"

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Boxes sqrt(g2) apart hold only pairs with (d - limit) >= reach.
bool prunes(double g2, double limit, double reach) { return g2 > 0.0 && std::sqrt(g2) - limit - kBoundSlack >= reach; }

// Restores the min-heap order of heap[0..n) (entries index key) below position i.
void sift_down(int32_t* heap, const double* key, int n, int i) {
  for (;;) {
    int c = 2 * i + 1;
    if (c >= n) return;
    if (c + 1 < n && key[heap[c + 1]] < key[heap[c]]) ++c;
    if (key[heap[c]] >= key[heap[i]]) return;
    std::swap(heap[i], heap[c]);
    i = c;
  }
}

}  // namespace

QueryScratch& thread_scratch(const CollisionWorld& w) {
  thread_local QueryScratch scratch;
  scratch.fit(w);
  return scratch;
}

namespace {

// World centres out (3, kLanes) of a body centred at c in links T; as Pose::apply.
template <int L>
inline void place_centre(const PoseLanes<L>& __restrict T, Vec3 c, double* __restrict out) {
  for (int r = 0; r < 3; ++r) {
    const double *a0 = T.m[4 * r], *a1 = T.m[4 * r + 1], *a2 = T.m[4 * r + 2], *a3 = T.m[4 * r + 3];
    double* o = out + r * kLanes;
    for (int j = 0; j < L; ++j) o[j] = a0[j] * c.x + a1[j] * c.y + a2[j] * c.z + a3[j];
  }
}

// Sphere gaps of two bodies of centres ca, cb (3, kLanes); as sphere_gap().
template <int L>
inline void sphere_gaps(const double* __restrict ca, const double* __restrict cb, double ra, double rb,
                        double* __restrict gap) {
  for (int j = 0; j < L; ++j) {
    const double dx = ca[j] - cb[j], dy = ca[kLanes + j] - cb[kLanes + j], dz = ca[2 * kLanes + j] - cb[2 * kLanes + j];
    gap[j] = std::sqrt(dx * dx + dy * dy + dz * dz) - ra - rb;
  }
}

template <int L>
inline __attribute__((always_inline)) void place_bodies(const CollisionWorld& w, QueryScratch& s,
                                                        const PoseLanes<L>* links) {
  const int Bm = w.robot.size();
  for (int m = 0; m < Bm; ++m)
    place_centre<L>(links[w.body_link[m]], w.robot.bodies[m].centre, &s.centre[static_cast<size_t>(m) * 3 * kLanes]);
  const int Ps = static_cast<int>(w.self_pairs.size());
  for (int p = 0; p < Ps; ++p) {
    const BodyPair bp = w.self_pairs[p];
    sphere_gaps<L>(&s.centre[static_cast<size_t>(bp.a) * 3 * kLanes], &s.centre[static_cast<size_t>(bp.b) * 3 * kLanes],
                   w.robot.bodies[bp.a].radius, w.robot.bodies[bp.b].radius, &s.self_gap[static_cast<size_t>(p) * kLanes]);
  }
}

FIELDPLAN_CLONES void place_chunk(const CollisionWorld& w, QueryScratch& s) {
  place_bodies<kLanes>(w, s, s.links.data());
}

}  // namespace

template <>
void pose_chunk<kLanes>(const CollisionWorld& w, QueryScratch& s, const double* Q, int count) {
  w.kin.forward_lanes(Q, count, s.links.data());
  place_chunk(w, s);
}

template <>
void pose_chunk<1>(const CollisionWorld& w, QueryScratch& s, const double* q, int count) {
  w.kin.forward_lanes(q, count, s.link.data());
  place_bodies<1>(w, s, s.link.data());
}

bool PosedWorld::world_hit(double base_margin, const double* body_extra) {
  return visit_near_world(base_margin, body_extra, [&](int m, int s, int, double margin) {
    return intersect(robot_body(m), static_body(s), margin + grown(s), s_.pair);
  });
}

void PosedWorld::near_pairs(Scope scope, double margin, const double* self_extra, const double* body_extra,
                            std::vector<int32_t>& out) {
  const int ns = w_.n_self(scope);
  for (int p = 0; p < ns; ++p)
    if (!self_culled(p, (self_extra ? margin + self_extra[p] : margin) + kContactTol)) out.push_back(p);
  if (w_.n_world(scope) == 0 || w_.tree.empty()) return;
  visit_near_world(margin, body_extra, [&](int, int, int wp, double) {
    out.push_back(ns + wp);
    return false;
  });
}

double PosedWorld::try_pair(Scope scope, int p, const double* rates, double limit, bool signed_distance, Nearest& n,
                            Vec3& normal, double& h) {
  h = kInf;
  const BodyPair bp = w_.pair(scope, p);
  const bool world = w_.is_world(scope, p);
  const double grow = world ? grown(bp.b) : 0.0;
  const double reach = limit + n.score * rates[p];  // of the distance to the grown obstacle
  if (reach < kInf && pair_box_gap(scope, p, reach) >= reach) return kInf;
  const double cutoff = reach + grow;  // of the true distance
  const DistanceResult r =
      distance(robot_body(bp.a), world ? static_body(bp.b) : robot_body(bp.b), signed_distance, cutoff, s_.pair);
  if (r.status == DistanceStatus::kAbove) return kInf;
  const double d = r.distance - grow;
  n.smallest = std::min(n.smallest, d);
  const double score = (d - limit) / rates[p];
  if (score < n.score) {
    n.score = score;
    n.pair = p;
    n.pa = r.pa;
    n.pb = r.pb;
  }
  if (r.distance > 0.0) {
    const double len = r.distance;
    normal = {(r.pb.x - r.pa.x) / len, (r.pb.y - r.pa.y) / len, (r.pb.z - r.pa.z) / len};
    h = dot(normal, r.pa);
  }
  return d;
}

void PosedWorld::world_nearest(Scope scope, const double* rates, const double* rmax, double limit,
                               bool signed_distance, bool stop, Nearest& n, bool& hit, int only_body) {
  const ObstacleTree& tree = w_.tree;
  const int Bm = w_.robot.size();
  const int offset = w_.n_self(scope);
  for (int m = Bm - 1; m >= 0; --m) {  // distal links first: they come nearest most often
    if (only_body >= 0 && m != only_body) continue;
    const double rm = rmax[m];
    if (rm <= 0.0) continue;
    const Vec3 c = centre(m);
    const double r = robot_radius(m);
    if (prunes(gap2(tree.box[0], aabb_of_sphere(c, r)), limit + grown_node(0), n.score * rm)) continue;
    const WorldBox& box = robot_box(m);
    const Aabb mb = aabb_of(box);
    // each separated result of m gives a plane normal . x = h supporting m: nodes and bodies
    // beyond it by the cutoff are skipped
    Vec3 normal;
    double h = kInf;
    int32_t* stack = s_.stack;
    stack[0] = 0;
    int sp = 1;
    while (sp > 0) {
      const int i = stack[--sp];
      const double node_limit = limit + grown_node(i);
      const double reach = node_limit + n.score * rm;  // no pair of m under node i scores below n.score beyond this
      const Aabb& nb = tree.box[i];
      if (prunes(gap2(nb, mb), node_limit, n.score * rm)) continue;
      if (h < kInf) {
        const double lo_n = (dot(normal, nb.lo + nb.hi) - std::fabs(normal.x) * (nb.hi.x - nb.lo.x) -
                             std::fabs(normal.y) * (nb.hi.y - nb.lo.y) - std::fabs(normal.z) * (nb.hi.z - nb.lo.z)) *
                            0.5;
        if (lo_n - h - kBoundSlack >= reach) continue;
      }
      if (!tree.is_leaf(i)) {
        int c0 = 2 * i + 1, c1 = c0 + 1;
        if (gap2(tree.box[c0], mb) > gap2(tree.box[c1], mb)) std::swap(c0, c1);
        stack[sp++] = c1;  // the nearer child is popped first
        stack[sp++] = c0;
        continue;
      }
      for (int k = tree.first[i]; k < tree.last[i]; ++k) {
        const int s = tree.item[k];
        const int pw = w_.world_pair(s, m);
        if (pw < 0) continue;
        const double g = grown(s);
        const Vec3 cs = w_.static_centre[s];
        const double rs = w_.static_radius[s] + g;
        const double reach_k = limit + n.score * rm;  // rm >= rates[p]
        if (sphere_gap(c, r, cs, rs) >= reach_k) continue;
        if (h < kInf && dot(normal, cs) - rs - h - kBoundSlack >= reach_k) continue;
        if (box_sphere_gap(box, cs, rs) - kBoundSlack >= reach_k) continue;
        Vec3 pn;
        double ph;
        const double d = try_pair(scope, offset + pw, rates, limit, signed_distance, n, pn, ph);
        if (stop && d <= limit) {
          hit = true;
          return;
        }
        if (ph < kInf) normal = pn, h = ph;  // pairs are (robot, static): the plane supports m
      }
    }
  }
}

Nearest PosedWorld::nearest(Scope scope, const double* rates, const double* rmax, double limit, bool signed_distance,
                            bool stop) {
  Nearest n;
  const int ns = w_.n_self(scope);
  double* key = s_.key.data();
  int q0 = -1;
  for (int p = 0; p < ns; ++p) {
    key[p] = (self_gap(p) - limit) / rates[p];
    if (q0 < 0 || key[p] < key[q0]) q0 = p;
  }
  Vec3 pn;
  double ph;
  if (q0 >= 0) {  // the self pair of lowest sphere bound first: a good bound for the rest
    const double d = try_pair(scope, q0, rates, limit, signed_distance, n, pn, ph);
    if (stop && d <= limit) return n;
  }
  if (w_.n_world(scope) > 0 && !w_.tree.empty()) {
    bool hit = false;
    world_nearest(scope, rates, rmax, limit, signed_distance, stop, n, hit);
    if (hit) return n;
  }
  int32_t* heap = s_.heap.data();
  int nc = 0;
  for (int p = 0; p < ns; ++p)
    if (p != q0 && key[p] < n.score) heap[nc++] = p;
  for (int k = nc / 2 - 1; k >= 0; --k) sift_down(heap, key, nc, k);
  while (nc > 0) {
    const int p = heap[0];
    if (key[p] >= n.score) break;
    heap[0] = heap[--nc];
    sift_down(heap, key, nc, 0);
    const double d = try_pair(scope, p, rates, limit, signed_distance, n, pn, ph);
    if (stop && d <= limit) break;
  }
  return n;
}

Nearest PosedWorld::body_nearest(int m, double cutoff) {
  Nearest n;
  n.score = cutoff;
  if (!w_.has_world[m] || w_.tree.empty()) return n;
  // unit rates: every world pair of the scope `world` has rate 1 (see CollisionWorld::unit_rates)
  bool hit = false;
  world_nearest(kScopeWorld, w_.unit_rates.data(), w_.unit_rmax.data(), 0.0, true, false, n, hit, m);
  return n;
}

void PosedWorld::all_distances(Scope scope, const double* cutoff, double* d, double* pa, double* pb) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int p = 0; p < w_.n_pairs(scope); ++p) {
    const BodyPair bp = w_.pair(scope, p);
    const bool world = w_.is_world(scope, p);
    const bool apart = world ? spheres_apart(centre(bp.a), robot_radius(bp.a), w_.static_centre[bp.b],
                                             w_.static_radius[bp.b], cutoff ? cutoff[p] : kInf)
                             : self_gap(p) > (cutoff ? cutoff[p] : kInf);
    if (cutoff && cutoff[p] < kInf && apart) {
      d[p] = kInf;
      for (int c = 0; c < 3; ++c) pa[3 * p + c] = pb[3 * p + c] = nan;
      continue;
    }
    const DistanceResult r = distance(robot_body(bp.a), world ? static_body(bp.b) : robot_body(bp.b), true, kInf, s_.pair);
    d[p] = r.distance;
    pa[3 * p] = r.pa.x, pa[3 * p + 1] = r.pa.y, pa[3 * p + 2] = r.pa.z;
    pb[3 * p] = r.pb.x, pb[3 * p + 1] = r.pb.y, pb[3 * p + 2] = r.pb.z;
  }
}

}  // namespace fieldplan
