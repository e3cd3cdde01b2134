#include "geometry/mesh_distance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "geometry/bounds.hpp"

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// One triangle of a mesh as a convex body of three points (the calling thread's; reloaded per
// triangle), so that GJK and EPA run on it unchanged.
struct TriangleBody {
  BodySet set;
  TriangleBody() {
    set.clear();
    Element e;
    e.kind = kPoints;
    e.vert_begin = 0;
    e.vert_end = 3;
    set.elements.push_back(e);
    Body b;
    b.elem_begin = 0;
    b.elem_end = 1;
    set.bodies.push_back(b);
    set.vertices.resize(3);
    set.adj_start.assign(4, 0);
  }
  void load(Vec3 a, Vec3 b, Vec3 c) {
    set.vertices[0] = a, set.vertices[1] = b, set.vertices[2] = c;
    set.bodies[0].centre = (1.0 / 3.0) * (a + b + c);
  }
};

// The calling thread's triangle bodies: k = 0 for a convex-mesh pair or a mesh pair's A side, 1
// for its B side.
TriangleBody& triangle_body(int k = 0) {
  thread_local TriangleBody t[2];
  return t[k];
}

// Convex body A's box in the mesh's frame (mesh pose T): its axes u[k], centre c, half sizes h,
// and its axis-aligned bounds. Every test below gives a lower bound [m] of the distance between
// A and a triangle or a node's box (a separating axis's gap), -inf when they overlap along it.
struct LocalBox {
  Vec3 u[3], c;
  double h[3];
  Aabb aabb;

  LocalBox(const PosedBody& A, const Pose& T) {
    const WorldBox w = world_box(A.set->bodies[A.index].box, *A.pose);
    WorldBox l;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) l.R[3 * r + k] = T.m[r] * w.R[k] + T.m[4 + r] * w.R[3 + k] + T.m[8 + r] * w.R[6 + k];
    l.c = T.rotate_inv(w.c - T.translation());
    l.h = w.h;
    aabb = aabb_of(l);
    for (int k = 0; k < 3; ++k) u[k] = {l.R[k], l.R[3 + k], l.R[6 + k]};
    c = l.c;
    h[0] = w.h.x, h[1] = w.h.y, h[2] = w.h.z;
  }

  // Along the box's axes and the triangle's normal.
  double triangle_gap(Vec3 a, Vec3 b, Vec3 cc) const {
    double g = -kInf;
    for (int k = 0; k < 3; ++k) {
      const double pa = dot(u[k], a - c), pb = dot(u[k], b - c), pc = dot(u[k], cc - c);
      const double lo = std::min({pa, pb, pc}), hi = std::max({pa, pb, pc});
      g = std::max(g, std::max(lo - h[k], -h[k] - hi));
    }
    Vec3 n = cross(b - a, cc - a);
    const double nn = norm(n);
    if (nn > 0.0) {
      n = (1.0 / nn) * n;
      const double r = h[0] * std::fabs(dot(n, u[0])) + h[1] * std::fabs(dot(n, u[1])) + h[2] * std::fabs(dot(n, u[2]));
      g = std::max(g, std::fabs(dot(n, c - a)) - r);
    }
    return g;
  }

  // triangle_gap, plus the nine axes across the box's axes and the triangle's edges: with them the
  // separating-axis test of box and triangle is complete (a contact test's last filter).
  double triangle_gap_full(Vec3 a, Vec3 b, Vec3 cc) const {
    double g = triangle_gap(a, b, cc);
    const Vec3 pa = a - c, pb = b - c, pc = cc - c;
    const Vec3 e[3] = {b - a, cc - b, a - cc};
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 3; ++j) {
        const Vec3 ax = cross(u[k], e[j]);
        const double len = norm(ax);
        if (!(len > 1e-12 * norm(e[j]))) continue;  // an edge along the box's axis: covered above
        const double qa = dot(ax, pa), qb = dot(ax, pb), qc = dot(ax, pc);
        const double lo = std::min({qa, qb, qc}), hi = std::max({qa, qb, qc});
        const double r = h[0] * std::fabs(dot(ax, u[0])) + h[1] * std::fabs(dot(ax, u[1])) + h[2] * std::fabs(dot(ax, u[2]));
        g = std::max(g, std::max(lo - r, -r - hi) / len);
      }
    return g;
  }

  // Along the world (mesh-frame) axes and the box's axes.
  double node_gap(const Aabb& box) const {
    const double g2 = gap2(box, aabb);
    double g = g2 > 0.0 ? std::sqrt(g2) : -kInf;
    const Vec3 mid = 0.5 * (box.lo + box.hi), half = 0.5 * (box.hi - box.lo);
    for (int k = 0; k < 3; ++k) {
      const double e = half.x * std::fabs(u[k].x) + half.y * std::fabs(u[k].y) + half.z * std::fabs(u[k].z);
      g = std::max(g, std::fabs(dot(u[k], mid - c)) - h[k] - e);
    }
    return g;
  }
};

// A half-space {x : n . x <= h} (mesh frame) holding all of A: from a separated result, whose
// witness on A supports A in the direction of the other witness. Gaps of triangles and boxes to
// it bound their distances to A from below.
struct SupportPlane {
  Vec3 n;
  double h = kInf;  // inf: none yet
  double triangle_gap(Vec3 a, Vec3 b, Vec3 c) const {
    return h == kInf ? -kInf : std::min({dot(n, a), dot(n, b), dot(n, c)}) - h;
  }
  double node_gap(const Aabb& box) const {
    if (h == kInf) return -kInf;
    const Vec3 mid = 0.5 * (box.lo + box.hi), half = 0.5 * (box.hi - box.lo);
    return dot(n, mid) - half.x * std::fabs(n.x) - half.y * std::fabs(n.y) - half.z * std::fabs(n.z) - h;
  }
  // From world witnesses pa (on A) and pb of a separated result, in the frame of mesh pose T.
  void set(Vec3 pa, Vec3 pb, const Pose& T) {
    const Vec3 d = pb - pa;
    const double len = norm(d);
    if (!(len > 0.0)) return;
    n = T.rotate_inv((1.0 / len) * d);
    h = dot(n, T.rotate_inv(pa - T.translation()));
  }
};

// A point of A's core in the mesh's frame: inside A.
Vec3 local_point(const PosedBody& A, const Pose& T) { return T.rotate_inv(A.support({1.0, 0.0, 0.0}) - T.translation()); }

// The least distance of A to the mesh's triangles (signed: a penetrated triangle's depth is
// negative; unsigned: the first overlap ends the search), or kAbove once above `cutoff`.
DistanceResult surface_distance(const PosedBody& A, const TriangleMesh& mesh, const Pose& T, bool signed_distance,
                                double cutoff, PairScratch& m) {
  const LocalBox box(A, T);
  SupportPlane plane;
  TriangleBody& tb = triangle_body();
  const PosedBody tri{&tb.set, 0, &T, -1};
  const std::vector<MeshNode>& nodes = mesh.nodes();
  DistanceResult best{DistanceStatus::kAbove, kInf, {}, {}};
  double above = kInf;  // the least lower bound of what was skipped as beyond the cutoff
  auto limit = [&] { return std::min(best.distance, cutoff); };
  auto node_lower = [&](int i) {
    const Aabb& b = nodes[static_cast<size_t>(i)].box;
    return std::max(box.node_gap(b), plane.node_gap(b)) - kBoundSlack;
  };
  int32_t stack[kMeshStack];
  double stack_lb[kMeshStack];
  int sp = 0;
  stack[sp] = 0, stack_lb[sp++] = node_lower(0);
  while (sp > 0) {
    --sp;
    const MeshNode& n = nodes[static_cast<size_t>(stack[sp])];
    const double lb = stack_lb[sp];
    if (lb >= limit()) {
      above = std::min(above, lb);
      continue;
    }
    if (n.count == 0) {
      const double l0 = node_lower(n.first), l1 = node_lower(n.first + 1);
      const bool first_nearer = l0 <= l1;  // the nearer child is popped first
      stack[sp] = n.first + (first_nearer ? 1 : 0), stack_lb[sp++] = first_nearer ? l1 : l0;
      stack[sp] = n.first + (first_nearer ? 0 : 1), stack_lb[sp++] = first_nearer ? l0 : l1;
      continue;
    }
    for (int f = n.first; f < n.first + n.count; ++f) {
      Vec3 a, b, c;
      mesh.triangle(f, a, b, c);
      const double lim = limit();
      const double tl = std::max(box.triangle_gap(a, b, c), plane.triangle_gap(a, b, c)) - kBoundSlack;
      if (tl >= lim) {
        above = std::min(above, tl);
        continue;
      }
      tb.load(a, b, c);
      const DistanceResult r = convex_distance(A, tri, signed_distance, lim, m);
      if (r.status == DistanceStatus::kAbove) {
        above = std::min(above, r.distance);
        continue;
      }
      if (r.distance < best.distance) {
        best = r;
        if (r.distance > 0.0) plane.set(r.pa, r.pb, T);
      }
      if (!signed_distance && r.distance <= 0.0) return best;
    }
  }
  if (best.distance <= cutoff) {
    if (best.distance <= 0.0) {  // a radius may make a penetration of a separated core
      best.status = DistanceStatus::kOverlap;
      if (!signed_distance) best.distance = 0.0;
    }
    best.lower = best.distance;
    return best;
  }
  return {DistanceStatus::kAbove, std::max(above, cutoff), {}, {}};
}

// Two meshes' hierarchies in A's frame: A's node boxes stay axis-aligned there, B's become
// oriented boxes under the relative pose; B's triangles are brought into A's frame leaf by leaf.
struct MeshPair {
  const TriangleMesh& a;
  const TriangleMesh& b;
  Pose rel;  // B's frame -> A's: inv(T_A) T_B
  double rot[9], abs_r[9];  // its rotation (row-major) and |rotation| + slack

  MeshPair(const PosedBody& A, const PosedBody& B)
      : a(A.set->mesh(A.index)), b(B.set->mesh(B.index)) {
    const Pose& TA = *A.pose;
    const Pose& TB = *B.pose;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) rel.m[4 * i + j] = TA.m[i] * TB.m[j] + TA.m[4 + i] * TB.m[4 + j] + TA.m[8 + i] * TB.m[8 + j];
    const Vec3 t = TA.rotate_inv(TB.translation() - TA.translation());
    rel.m[3] = t.x, rel.m[7] = t.y, rel.m[11] = t.z;
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) {
        rot[3 * r + k] = rel.m[4 * r + k];
        abs_r[3 * r + k] = std::fabs(rot[3 * r + k]) + 1e-12;  // slack: near-parallel axes stay sound
      }
  }

  // Lower bound [m] of the distance between what nodes i (of A) and j (of B) hold: the 15
  // separating axes of A's box (axis-aligned here) and B's (oriented by rel), returned early once
  // above `stop`. The rotation's absolute values are taken once per query (abs_r).
  double node_gap(int i, int j, double stop) const {
    const Aabb& ba = a.nodes()[static_cast<size_t>(i)].box;
    const Aabb& bb = b.nodes()[static_cast<size_t>(j)].box;
    const Vec3 ha = 0.5 * (ba.hi - ba.lo), hb = 0.5 * (bb.hi - bb.lo);
    const Vec3 t = rel.apply(0.5 * (bb.lo + bb.hi)) - 0.5 * (ba.lo + ba.hi);
    const double A[3] = {ha.x, ha.y, ha.z}, B[3] = {hb.x, hb.y, hb.z}, T[3] = {t.x, t.y, t.z};
    double g = -kInf;
    for (int r = 0; r < 3; ++r) {  // A's axes
      const double gap = std::fabs(T[r]) - A[r] - (B[0] * abs_r[3 * r] + B[1] * abs_r[3 * r + 1] + B[2] * abs_r[3 * r + 2]);
      if (gap > g && (g = gap) > stop) return g - kBoundSlack;
    }
    double tb[3];
    for (int k = 0; k < 3; ++k) {  // B's axes (columns of R)
      tb[k] = T[0] * rot[k] + T[1] * rot[3 + k] + T[2] * rot[6 + k];
      const double gap = std::fabs(tb[k]) - (A[0] * abs_r[k] + A[1] * abs_r[3 + k] + A[2] * abs_r[6 + k]) - B[k];
      if (gap > g && (g = gap) > stop) return g - kBoundSlack;
    }
    // A's axis r across B's axis k, unnormalised (length <= 1): a positive gap along it is a
    // lower bound of the true one, with no square root; a negative one adds nothing.
    for (int r = 0; r < 3; ++r) {
      const int r1 = (r + 1) % 3, r2 = (r + 2) % 3;
      for (int k = 0; k < 3; ++k) {
        const int k1 = (k + 1) % 3, k2 = (k + 2) % 3;
        const double ra = A[r1] * abs_r[3 * r2 + k] + A[r2] * abs_r[3 * r1 + k];
        const double rb = B[k1] * abs_r[3 * r + k2] + B[k2] * abs_r[3 * r + k1];
        const double proj = std::fabs(T[r2] * rot[3 * r1 + k] - T[r1] * rot[3 * r2 + k]);
        const double gap = proj - ra - rb;
        if (gap > 0.0 && gap > g && (g = gap) > stop) return g - kBoundSlack;
      }
    }
    return g - kBoundSlack;
  }

  // Descend A's node rather than B's: B's is a leaf, or A's is not and is the larger box.
  bool split_a(int i, int j) const {
    const MeshNode& na = a.nodes()[static_cast<size_t>(i)];
    const MeshNode& nb = b.nodes()[static_cast<size_t>(j)];
    if (nb.count > 0) return true;
    if (na.count > 0) return false;
    const Vec3 ea = na.box.hi - na.box.lo, eb = nb.box.hi - nb.box.lo;
    return dot(ea, ea) >= dot(eb, eb);
  }

  // B's triangles of leaf j in A's frame, with their boxes; returns how many.
  int load_b(int j, Vec3 (*tri)[3], Aabb* box) const {
    const MeshNode& n = b.nodes()[static_cast<size_t>(j)];
    for (int k = 0; k < n.count; ++k) {
      b.triangle(n.first + k, tri[k][0], tri[k][1], tri[k][2]);
      for (Vec3& v : tri[k]) v = rel.apply(v);
      box[k] = triangle_box(tri[k][0], tri[k][1], tri[k][2]);
    }
    return n.count;
  }

  static Aabb triangle_box(Vec3 p, Vec3 q, Vec3 r) {
    return {{std::min({p.x, q.x, r.x}), std::min({p.y, q.y, r.y}), std::min({p.z, q.z, r.z})},
            {std::max({p.x, q.x, r.x}), std::max({p.y, q.y, r.y}), std::max({p.z, q.z, r.z})}};
  }
};

// A lower bound [m] of the distance between triangles a and b: the gap along the first of the
// separating axes of two triangles (their normals, then the nine edge crosses; exact for overlap,
// a bound for distance) along which it exceeds `stop`, else -inf (no axis proves more).
double triangles_gap(const Vec3 (&a)[3], const Vec3 (&b)[3], double stop) {
  double g = -kInf;
  auto exceeds = [&](Vec3 n) {
    const double len2 = dot(n, n);
    if (!(len2 > 1e-30)) return false;  // parallel edges or a degenerate triangle: other axes cover it
    const double a0 = dot(n, a[0]), a1 = dot(n, a[1]), a2 = dot(n, a[2]);
    const double b0 = dot(n, b[0]), b1 = dot(n, b[1]), b2 = dot(n, b[2]);
    const double gap = std::max(std::min({b0, b1, b2}) - std::max({a0, a1, a2}),
                                std::min({a0, a1, a2}) - std::max({b0, b1, b2}));
    // gap / |n| > stop, squared where both sides are >= 0 (no root unless it is taken)
    if (stop >= 0.0 ? !(gap > 0.0 && gap * gap > stop * stop * len2) : !(gap > stop * std::sqrt(len2))) return false;
    g = gap / std::sqrt(len2);
    return true;
  };
  const Vec3 ea[3] = {a[1] - a[0], a[2] - a[1], a[0] - a[2]};
  const Vec3 eb[3] = {b[1] - b[0], b[2] - b[1], b[0] - b[2]};
  if (exceeds(cross(ea[0], ea[1])) || exceeds(cross(eb[0], eb[1]))) return g;
  for (const Vec3& u : ea)
    for (const Vec3& v : eb)
      if (exceeds(cross(u, v))) return g;
  return g;
}

// Is one mesh wholly inside the other, solid one? Called once no triangles touch: then a single
// vertex of each (one a face uses) tells.
bool mesh_inside_mesh(const PosedBody& A, const PosedBody& B) {
  const TriangleMesh& a = A.set->mesh(A.index);
  const TriangleMesh& b = B.set->mesh(B.index);
  auto in = [](const TriangleMesh& outer, const Pose& To, const TriangleMesh& inner, const Pose& Ti) {
    if (!outer.solid()) return false;
    const Vec3 w = Ti.apply(inner.vertices()[static_cast<size_t>(inner.faces()[0][0])]);
    return outer.contains(To.rotate_inv(w - To.translation()));
  };
  return in(b, *B.pose, a, *A.pose) || in(a, *A.pose, b, *B.pose);
}

// The least distance between the triangles of meshes A and B (signed: a penetrating pair's depth
// is negative; unsigned: the first overlap ends the search), or kAbove once above `cutoff`. Node
// pairs are descended depth first, the nearer pair first; triangle pairs run GJK (EPA for overlap)
// with both triangles in A's frame, posed at A's pose, so the witnesses come out in the world.
DistanceResult surfaces_distance(const PosedBody& A, const PosedBody& B, bool signed_distance, double cutoff,
                                 PairScratch& m) {
  const MeshPair mp(A, B);
  TriangleBody& ta = triangle_body(0);
  TriangleBody& tb = triangle_body(1);
  const PosedBody tri_a{&ta.set, 0, A.pose, -1}, tri_b{&tb.set, 0, A.pose, -1};
  DistanceResult best{DistanceStatus::kAbove, kInf, {}, {}};
  double above = kInf;
  auto limit = [&] { return std::min(best.distance, cutoff); };
  struct Entry {
    int32_t i, j;
    double lb;
  };
  Entry stack[2 * kMeshStack + 2];
  int sp = 0;
  stack[sp++] = {0, 0, mp.node_gap(0, 0, kInf)};
  Vec3 btri[kMeshLeaf][3] = {};
  Aabb bbox[kMeshLeaf];
  while (sp > 0) {
    const Entry e = stack[--sp];
    if (e.lb >= limit()) {
      above = std::min(above, e.lb);
      continue;
    }
    const MeshNode& na = mp.a.nodes()[static_cast<size_t>(e.i)];
    const MeshNode& nb = mp.b.nodes()[static_cast<size_t>(e.j)];
    if (na.count == 0 || nb.count == 0) {
      const bool sa = mp.split_a(e.i, e.j);
      Entry c0 = sa ? Entry{na.first, e.j, 0.0} : Entry{e.i, nb.first, 0.0};
      Entry c1 = sa ? Entry{na.first + 1, e.j, 0.0} : Entry{e.i, nb.first + 1, 0.0};
      const double lim = limit();
      c0.lb = mp.node_gap(c0.i, c0.j, lim), c1.lb = mp.node_gap(c1.i, c1.j, lim);
      if (c0.lb > c1.lb) std::swap(c0, c1);  // the nearer pair is popped first
      stack[sp++] = c1;
      stack[sp++] = c0;
      continue;
    }
    const int nbt = mp.load_b(e.j, btri, bbox);
    for (int fa = na.first; fa < na.first + na.count; ++fa) {
      Vec3 at[3];
      mp.a.triangle(fa, at[0], at[1], at[2]);
      const Vec3 &a0 = at[0], &a1 = at[1], &a2 = at[2];
      const Aabb abox = MeshPair::triangle_box(a0, a1, a2);
      for (int k = 0; k < nbt; ++k) {
        const double lim = limit();
        const double g2 = gap2(abox, bbox[k]);
        double lb = g2 > 0.0 ? std::sqrt(g2) - kBoundSlack : -kInf;
        if (lb < lim) lb = std::max(lb, triangles_gap(at, btri[k], lim + kBoundSlack) - kBoundSlack);
        if (lb >= lim) {
          above = std::min(above, lb);
          continue;
        }
        ta.load(a0, a1, a2);
        tb.load(btri[k][0], btri[k][1], btri[k][2]);
        const DistanceResult r = convex_distance(tri_a, tri_b, signed_distance, lim, m);
        if (r.status == DistanceStatus::kAbove) {
          above = std::min(above, r.distance);
          continue;
        }
        if (r.distance < best.distance) best = r;
        if (!signed_distance && r.distance <= 0.0) return best;
      }
    }
  }
  if (best.distance <= cutoff) {
    if (best.distance <= 0.0) {
      best.status = DistanceStatus::kOverlap;
      if (!signed_distance) best.distance = 0.0;
    }
    best.lower = best.distance;
    return best;
  }
  return {DistanceStatus::kAbove, std::max(above, cutoff), {}, {}};
}

}  // namespace

bool mesh_mesh_intersect(const PosedBody& A, const PosedBody& B, double margin, PairScratch& m) {
  const MeshPair mp(A, B);
  const double thr = margin + kContactTol + kBoundSlack;
  TriangleBody& ta = triangle_body(0);
  TriangleBody& tb = triangle_body(1);
  const PosedBody tri_a{&ta.set, 0, A.pose, -1}, tri_b{&tb.set, 0, A.pose, -1};
  int32_t stack[2 * (2 * kMeshStack + 2)];
  int sp = 0;
  stack[sp++] = 0, stack[sp++] = 0;
  Vec3 btri[kMeshLeaf][3] = {};
  Aabb bbox[kMeshLeaf];
  bool touches = false;
  while (sp > 0 && !touches) {
    const int32_t j = stack[--sp], i = stack[--sp];
    if (mp.node_gap(i, j, thr) > thr) continue;
    const MeshNode& na = mp.a.nodes()[static_cast<size_t>(i)];
    const MeshNode& nb = mp.b.nodes()[static_cast<size_t>(j)];
    if (na.count == 0 || nb.count == 0) {
      if (mp.split_a(i, j)) {
        stack[sp++] = na.first, stack[sp++] = j, stack[sp++] = na.first + 1, stack[sp++] = j;
      } else {
        stack[sp++] = i, stack[sp++] = nb.first, stack[sp++] = i, stack[sp++] = nb.first + 1;
      }
      continue;
    }
    const int nbt = mp.load_b(j, btri, bbox);
    for (int fa = na.first; fa < na.first + na.count && !touches; ++fa) {
      Vec3 at[3];
      mp.a.triangle(fa, at[0], at[1], at[2]);
      const Vec3 &a0 = at[0], &a1 = at[1], &a2 = at[2];
      const Aabb abox = MeshPair::triangle_box(a0, a1, a2);
      for (int k = 0; k < nbt; ++k) {
        const double g2 = gap2(abox, bbox[k]);
        if (g2 > 0.0 && std::sqrt(g2) > thr) continue;
        if (triangles_gap(at, btri[k], thr) > thr) continue;  // a separating axis: no GJK needed
        ta.load(a0, a1, a2);
        tb.load(btri[k][0], btri[k][1], btri[k][2]);
        if (convex_intersect(tri_a, tri_b, margin, m)) {
          touches = true;
          break;
        }
      }
    }
  }
  if (touches) return true;
  if (!mesh_inside_mesh(A, B)) return false;
  if (margin >= 0.0) return true;
  return mesh_mesh_distance(A, B, true, kInf, m).distance <= margin + kContactTol;
}

DistanceResult mesh_mesh_distance(const PosedBody& A, const PosedBody& B, bool signed_distance, double cutoff,
                                  PairScratch& m) {
  DistanceResult r = surfaces_distance(A, B, signed_distance, cutoff, m);
  if (r.status == DistanceStatus::kOverlap || !mesh_inside_mesh(A, B)) return r;
  // One wholly inside the other: minus the distance between the surfaces.
  if (r.status == DistanceStatus::kAbove) r = surfaces_distance(A, B, true, kInf, m);
  const double d = signed_distance ? -r.distance : 0.0;
  return {DistanceStatus::kOverlap, d, r.pa, r.pb, d};
}

bool mesh_intersect(const PosedBody& A, const PosedBody& M, double margin, PairScratch& m) {
  const TriangleMesh& mesh = M.set->mesh(M.index);
  const Pose& T = *M.pose;
  const LocalBox box(A, T);
  const double thr = margin + kContactTol + kBoundSlack;
  TriangleBody& tb = triangle_body();
  const PosedBody tri{&tb.set, 0, &T, -1};
  const bool touches = mesh.visit([&](const Aabb& node) { return box.node_gap(node) <= thr; },
                                  [&](int, Vec3 a, Vec3 b, Vec3 c) {
    if (box.triangle_gap_full(a, b, c) > thr) return false;
    tb.load(a, b, c);
    return convex_intersect(A, tri, margin, m);
  });
  if (touches) return true;
  // No triangle within the margin: A lies wholly inside or wholly outside.
  if (!mesh.solid() || !mesh.contains(local_point(A, T))) return false;
  if (margin >= 0.0) return true;
  return mesh_distance(A, M, true, kInf, m).distance <= margin + kContactTol;
}

DistanceResult mesh_distance(const PosedBody& A, const PosedBody& M, bool signed_distance, double cutoff, PairScratch& m) {
  const TriangleMesh& mesh = M.set->mesh(M.index);
  const Pose& T = *M.pose;
  DistanceResult r = surface_distance(A, mesh, T, signed_distance, cutoff, m);
  if (r.status == DistanceStatus::kOverlap || !mesh.solid() || !mesh.contains(local_point(A, T))) return r;
  // Wholly inside: minus the distance to the surface.
  if (r.status == DistanceStatus::kAbove) r = surface_distance(A, mesh, T, true, kInf, m);
  const double d = signed_distance ? -r.distance : 0.0;
  return {DistanceStatus::kOverlap, d, r.pa, r.pb, d};
}

}  // namespace fieldplan
