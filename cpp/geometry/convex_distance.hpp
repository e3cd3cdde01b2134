// Pair queries on two posed convex bodies: contact test and signed distance with witness points.
//
// Signed distance is negative for overlap, its magnitude then the penetration
// depth. Witnesses pa, pb are world points with pa - pb = d n_BA; for overlap
// they are the deepest points of each body. Bodies with a core radius are
// handled as core + ball, the radius subtracted in closed form.
#pragma once

#include <cmath>
#include <limits>

#include "geometry/epa.hpp"
#include "geometry/gjk.hpp"

namespace fieldplan {

// A pair is in contact when its distance is at most margin + kContactTol [m].
constexpr double kContactTol = 1e-9;

// Per-thread working memory of the pair queries.
struct PairScratch {
  Simplex simplex;
  EpaScratch epa;
  WarmStarts* warm = nullptr;  // GJK warm starts while a caller has switched them on
};

// Is distance(A, B) <= margin + kContactTol?
inline bool convex_intersect(const PosedBody& A, const PosedBody& B, double margin, PairScratch& m) {
  const double thr = margin + kContactTol + A.core_radius() + B.core_radius();
  const GjkResult r = gjk(A, B, thr, thr, m.simplex, {}, m.warm);
  if (r.status == GjkStatus::kAbove) return false;
  if (r.status == GjkStatus::kSeparated) return r.value <= thr;
  return true;
}

enum class DistanceStatus { kSeparated, kOverlap, kAbove };

struct DistanceResult {
  DistanceStatus status;
  double distance;  // kAbove: a lower bound beyond the cutoff
  Vec3 pa, pb;      // world witnesses (zero for kAbove)
  double lower = distance;  // a lower bound of the distance (below `distance` after a loose stop)
};

// Witness points closer than this [m] count as touching.
constexpr double kTouchTol = 1e-9;

// The unit direction along which moving body b (witness pb) away from body a (witness pa)
// increases their signed distance d: towards pb when apart, the other way when overlapping;
// for touching witnesses, from `inside_a` (a point inside a) to pb. Zero when undefined.
inline Vec3 separation_direction(Vec3 pa, Vec3 pb, double d, Vec3 inside_a) {
  const Vec3 diff = pb - pa;
  const double len = norm(diff);
  if (len > kTouchTol) return ((d < 0.0 ? -1.0 : 1.0) / len) * diff;
  const Vec3 v = pb - inside_a;
  const double lv = norm(v);
  return lv > 0.0 ? (1.0 / lv) * v : Vec3{};
}

// Signed (or, unsigned: 0 on overlap) distance of A and B; gives up with kAbove once the
// distance is proven above `cutoff` [m] (inf: never). `loose`: stop with a lower bound when it is
// within loose.rel of what the distance exceeds loose.offset [m] by (see LooseStop).
inline DistanceResult convex_distance(const PosedBody& A, const PosedBody& B, bool signed_distance, double cutoff,
                                      PairScratch& m, LooseStop loose = {}) {
  const double ra = A.core_radius(), rb = B.core_radius();
  loose.offset += ra + rb;
  const GjkResult g = gjk(A, B, -1.0, cutoff + ra + rb, m.simplex, loose, m.warm);
  if (g.status == GjkStatus::kAbove) return {DistanceStatus::kAbove, g.value - ra - rb, {}, {}};
  Vec3 pa = g.pa, pb = g.pb;
  if (g.status == GjkStatus::kSeparated) {
    if (ra + rb > 0.0) {
      Vec3 d = pa - pb;
      const double dn = norm(d);
      if (dn > 0.0) d = {d.x / dn, d.y / dn, d.z / dn};
      pa = pa - ra * d;
      pb = pb + rb * d;
    }
    return {DistanceStatus::kSeparated, g.value - ra - rb, pa, pb, g.lower - ra - rb};
  }
  if (!signed_distance) return {DistanceStatus::kOverlap, 0.0, pa, pb};
  const EpaResult e = epa(A, B, m.simplex, pa, pb, m.epa);
  const Vec3 n = e.normal;
  const double depth = e.depth;
  pa = e.pa;
  pb = e.pb;
  // EPA's barycentric witnesses may lie below a curved surface (a chord of support points): a
  // witness off its body's support plane is replaced by the support point, and the other one
  // follows at the penetration vector.
  const SupportPair s = support_pair(A, B, n);
  const double ea = dot(n, s.a - pa);
  const double eb = -dot(n, s.b - pb);
  const double tol = 1e-10 + 1e-8 * depth;
  if (ea > tol && eb > tol) {
    pa = s.a;
    pb = s.b;
  } else if (ea > tol) {
    pa = s.a;
    pb = s.a - depth * n;
  } else if (eb > tol) {
    pb = s.b;
    pa = s.b + depth * n;
  }
  // n_BA = -n: pa = pa_core - ra n_BA, pb = pb_core + rb n_BA
  return {DistanceStatus::kOverlap, -depth - ra - rb, pa + ra * n, pb - rb * n};
}

}  // namespace fieldplan
