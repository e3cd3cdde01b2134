// GJK on the cores of two posed bodies (the Minkowski difference C = A - B).
//
// The loop stops when the duality gap |v| - v.w/|v| (an upper bound of the
// distance error) is below kGjkEpsAbs + kGjkEpsRel |v|, as soon as a lower
// bound exceeds `above` (kAbove), or as soon as the distance is proven at
// most `below` (kBelow; below < 0 disables it). A caller that needs only a
// lower bound may stop it earlier (see LooseStop).
#pragma once

#include <cmath>
#include <limits>

#include "geometry/warm_start.hpp"

namespace fieldplan {

constexpr double kGjkEpsAbs = 1e-12;
constexpr double kGjkEpsRel = 1e-10;
constexpr int kGjkMaxIterations = 128;
constexpr double kGjkZero = 1e-12;  // a core distance below this counts as touching (EPA decides)

// Support of A in d and of B in -d: the Minkowski difference's support, split.
struct SupportPair {
  Vec3 a, b;
  Vec3 w() const { return a - b; }
};
inline SupportPair support_pair(const PosedBody& A, const PosedBody& B, Vec3 d) { return {A.support(d), B.support(-d)}; }

// Supports of one body along a GJK run. A single hull answers the first kTableSupports from its
// table, the later ones by a climb from its last support vertex: the first directions of a run
// turn far from one another (the centres' difference, then the first support points'), and a
// climb across such a turn is long where the table mostly answers at once; later the direction
// changes little and a climb often ends where it starts.
struct HintedSupport {
  static constexpr int kTableSupports = 3;
  const PosedBody& body;
  int element;    // the body's hull element, -1: the body's own support
  int last = -1;  // the last support vertex
  int from_table = kTableSupports;  // supports still to take from the table
  explicit HintedSupport(const PosedBody& b) : body(b), element(b.set->bodies[b.index].lone_hull) {}
  Vec3 operator()(Vec3 d) {
    if (element < 0) return body.support(d);
    const Pose& T = *body.pose;
    const int hint = from_table-- > 0 ? -1 : last;
    last = body.set->hull_support_vertex(body.set->elements[element], T.rotate_inv(d), hint);
    return T.apply(body.set->vertices[last]);
  }
};

enum class GjkStatus { kSeparated, kOverlap, kBelow, kAbove };

// An early stop for callers that need only a lower bound of the distance: GJK also stops once the
// lower bound exceeds `offset` and the duality gap is at most `rel` x (|v| - `offset`), the bound
// then within `rel` of what the distance exceeds `offset` by (rel = 0: never). A distance at most
// `offset` is always found exactly.
struct LooseStop {
  double rel = 0.0, offset = 0.0;
};

struct GjkResult {
  GjkStatus status;
  double value;  // kSeparated: core distance (an upper bound of it after a loose stop); kBelow: an
                 // upper bound; kAbove: a lower bound
  Vec3 pa, pb;   // core witnesses of the closest simplex point (kSeparated, kBelow, kOverlap; for
                 // an enclosing tetrahedron, of its vertex 0)
  double lower = value;  // kSeparated: a lower bound of the core distance (value unless stopped loose)
};

namespace gjk_detail {

struct Closest {
  int mask;  // bit i: vertex i is in the support set
  double l[3];
  Vec3 v;
};

// Closest point to the origin on segment ab.
inline Closest segment(Vec3 a, Vec3 b) {
  const Vec3 u = b - a;
  double t = -dot(a, u);
  if (t <= 0.0) return {1, {1.0, 0.0, 0.0}, a};
  const double den = norm2(u);
  if (t >= den) return {2, {0.0, 1.0, 0.0}, b};
  t = t / den;
  return {3, {1.0 - t, t, 0.0}, a + t * u};
}

// Closest point to the origin on triangle abc (Voronoi regions); a zero-area
// triangle falls back to the best of its edges.
inline Closest triangle(Vec3 a, Vec3 b, Vec3 c) {
  const Vec3 ab = b - a, ac = c - a;
  const double d1 = -dot(ab, a), d2 = -dot(ac, a);
  if (d1 <= 0.0 && d2 <= 0.0) return {1, {1.0, 0.0, 0.0}, a};
  const double d3 = -dot(ab, b), d4 = -dot(ac, b);
  if (d3 >= 0.0 && d4 <= d3) return {2, {0.0, 1.0, 0.0}, b};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double t = d1 / (d1 - d3);
    return {3, {1.0 - t, t, 0.0}, a + t * ab};
  }
  const double d5 = -dot(ab, c), d6 = -dot(ac, c);
  if (d6 >= 0.0 && d5 <= d6) return {4, {0.0, 0.0, 1.0}, c};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double t = d2 / (d2 - d6);
    return {5, {1.0 - t, 0.0, t}, a + t * ac};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {6, {0.0, 1.0 - t, t}, b + t * (c - b)};
  }
  const Vec3 n = cross(ab, ac);
  const double nn = norm2(n);
  const double den = va + vb + vc;
  const double scale = norm2(ab) * norm2(ac);
  if (nn <= 1e-24 * scale || den <= 0.0) {
    const Closest e1 = segment(a, b), e2 = segment(a, c), e3 = segment(b, c);
    const double q1 = norm2(e1.v), q2 = norm2(e2.v), q3 = norm2(e3.v);
    if (q1 <= q2 && q1 <= q3) return {e1.mask, {e1.l[0], e1.l[1], 0.0}, e1.v};
    if (q2 <= q3) return {(e2.mask & 1) | ((e2.mask & 2) << 1), {e2.l[0], 0.0, e2.l[1]}, e2.v};
    return {e3.mask << 1, {0.0, e3.l[0], e3.l[1]}, e3.v};
  }
  const double lb = vb / den, lc = vc / den;
  const double t = dot(n, a) / nn;
  return {7, {1.0 - lb - lc, lb, lc}, t * n};
}

struct TetraBest {
  double q = std::numeric_limits<double>::infinity();
  int mask = 0;
  double lambda[4] = {0, 0, 0, 0};
  Vec3 v;
};

// Face (i, j, k) of the tetrahedron s.w, opposite vertex o: true when the origin is outside it;
// then the face's closest point replaces `best` when nearer.
inline bool tetra_face(const Simplex& s, int i, int j, int k, int o, TetraBest& best) {
  const Vec3 a = s.w[i], b = s.w[j], c = s.w[k], op = s.w[o];
  const Vec3 n = cross(b - a, c - a);
  const double sp = -dot(n, a);
  const double sd = dot(n, op - a);
  const double nn = norm2(n);
  const double ll = norm2(op - a);
  const bool degenerate = sd * sd <= 1e-20 * nn * ll;
  if (!(degenerate || sp * sd < 0.0)) return false;
  const Closest t = triangle(a, b, c);
  const double q = norm2(t.v);
  if (q < best.q) {
    best.q = q;
    best.mask = 0;
    for (double& l : best.lambda) l = 0.0;
    const int idx[3] = {i, j, k};
    for (int m = 0; m < 3; ++m)
      if (t.mask & (1 << m)) {
        best.mask |= 1 << idx[m];
        best.lambda[idx[m]] = t.l[m];
      }
    best.v = t.v;
  }
  return true;
}

// The closest point of simplex s to the origin: its support set (mask over s's vertices), their
// weights and the point. `inside`: the origin is inside the tetrahedron (no point is set).
struct SimplexClosest {
  bool inside = false;
  int mask = 0;
  double lambda[4] = {1.0, 0.0, 0.0, 0.0};
  Vec3 v;
};

inline SimplexClosest closest(const Simplex& s) {
  SimplexClosest c;
  if (s.n == 1) {
    c.mask = 1, c.v = s.w[0];
  } else if (s.n == 2) {
    const Closest e = segment(s.w[0], s.w[1]);
    c.mask = e.mask, c.lambda[0] = e.l[0], c.lambda[1] = e.l[1], c.v = e.v;
  } else if (s.n == 3) {
    const Closest t = triangle(s.w[0], s.w[1], s.w[2]);
    c.mask = t.mask, c.lambda[0] = t.l[0], c.lambda[1] = t.l[1], c.lambda[2] = t.l[2], c.v = t.v;
  } else {
    // The newest vertex is 3 and the old triangle 012 held the last closest point, so the origin
    // is on vertex 3's side of it unless the step made no progress: 012 is tested only when no
    // face through vertex 3 has the origin outside. (A seeded simplex may break this order; the
    // point found is still one of the simplex, and the loop goes on from it.)
    TetraBest best;
    bool outside = false;
    outside |= tetra_face(s, 0, 3, 1, 2, best);
    outside |= tetra_face(s, 0, 2, 3, 1, best);
    outside |= tetra_face(s, 1, 3, 2, 0, best);
    if (!outside) outside = tetra_face(s, 0, 1, 2, 3, best);
    c.inside = !outside;
    c.mask = best.mask;
    for (int i = 0; i < 4; ++i) c.lambda[i] = best.lambda[i];
    c.v = best.v;
  }
  return c;
}

// Keeps only the support set of c in s (compacted in place, lambdas set).
inline void keep_support_set(Simplex& s, const SimplexClosest& c) {
  int k = 0;
  for (int i = 0; i < s.n; ++i) {
    if (!(c.mask & (1 << i))) continue;
    if (k != i) {
      s.w[k] = s.w[i];
      s.a[k] = s.a[i];
      s.b[k] = s.b[i];
    }
    s.lambda[k] = c.lambda[i];
    ++k;
  }
  s.n = k;
}

// Witnesses of the closest point of simplex s: the lambda-weighted support points of A and B.
inline void witnesses(const Simplex& s, Vec3& pa, Vec3& pb) {
  pa = {}, pb = {};
  for (int i = 0; i < s.n; ++i) {
    pa = pa + s.lambda[i] * s.a[i];
    pb = pb + s.lambda[i] * s.b[i];
  }
}

// The GJK loop from simplex s: empty (a cold start) or seeded (reduced before the first support);
// s receives the final simplex. Witnesses are formed from s only where the loop returns.
inline GjkResult iterate(const PosedBody& A, const PosedBody& B, double below, double above, Simplex& s,
                         LooseStop loose) {
  Vec3 v = A.centre() - B.centre();
  if (norm2(v) < 1e-30) v = {1.0, 0.0, 0.0};
  double best_vv = std::numeric_limits<double>::infinity(), lower = 0.0;
  Vec3 pa, pb;
  bool seeded = s.n > 0;
  HintedSupport support_a(A), support_b(B);
  for (int it = 0; it < kGjkMaxIterations; ++it) {
    if (!seeded) {
      const SupportPair sp = {support_a(-v), support_b(v)};
      const Vec3 w = sp.w();
      if (s.n > 0) {
        const double vv = norm2(v), vw = dot(v, w), vn = std::sqrt(vv);
        if (vw > above * vn) return {GjkStatus::kAbove, vw / vn, {}, {}};  // lower bound vw/|v| > above
        if (vv - vw <= vn * (kGjkEpsAbs + kGjkEpsRel * vn)) break;
        lower = std::max(lower, vw / vn);
        if (lower > loose.offset && vn - lower <= loose.rel * (vn - loose.offset)) {
          witnesses(s, pa, pb);
          return {GjkStatus::kSeparated, vn, pa, pb, lower};
        }
        bool duplicate = false;
        for (int i = 0; i < s.n; ++i) duplicate |= norm2(w - s.w[i]) <= 1e-30;
        if (duplicate) break;
      }
      s.w[s.n] = w;
      s.a[s.n] = sp.a;
      s.b[s.n] = sp.b;
      ++s.n;
    }
    seeded = false;
    const SimplexClosest c = closest(s);
    if (c.inside) return {GjkStatus::kOverlap, 0.0, s.a[0], s.b[0]};
    const double nvv = norm2(c.v);
    if (nvv >= best_vv) {  // no progress (the numerical floor): the last simplex stands
      --s.n;
      break;
    }
    keep_support_set(s, c);
    best_vv = nvv;
    v = c.v;
    if (below >= 0.0 && nvv <= below * below) {
      witnesses(s, pa, pb);
      return {GjkStatus::kBelow, std::sqrt(nvv), pa, pb};
    }
    if (nvv <= kGjkZero * kGjkZero) {
      witnesses(s, pa, pb);
      return {GjkStatus::kOverlap, 0.0, pa, pb};
    }
  }
  witnesses(s, pa, pb);
  return {GjkStatus::kSeparated, std::sqrt(best_vv), pa, pb};
}

}  // namespace gjk_detail

// GJK between the cores of A and B; `s` receives the final simplex (the input of EPA on overlap).
// With `warm`, the pair starts from its last simplex there and leaves its final one.
inline GjkResult gjk(const PosedBody& A, const PosedBody& B, double below, double above, Simplex& s,
                     LooseStop loose = {}, WarmStarts* warm = nullptr) {
  s.n = 0;
  if (warm == nullptr) return gjk_detail::iterate(A, B, below, above, s, loose);
  warm->seed(A, B, s);
  const GjkResult r = gjk_detail::iterate(A, B, below, above, s, loose);
  warm->keep(A, B, s);
  return r;
}

}  // namespace fieldplan
