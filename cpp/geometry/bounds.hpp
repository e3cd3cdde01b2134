// Cheap lower bounds of the distance of two bodies: bounding spheres, oriented boxes
// (separating axes), and a box against a sphere.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "geometry/aabb.hpp"
#include "geometry/convex.hpp"

namespace fieldplan {

// Added before a bound may cull a pair [m]: covers rounding in the bound.
constexpr double kBoundSlack = 1e-9;

// A body's box in the world: axes = columns of R (row-major), centre c, half sizes h.
struct WorldBox {
  double R[9];
  Vec3 c, h;
};

inline WorldBox world_box(const OrientedBox& b, const Pose& T) {
  WorldBox w;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      w.R[3 * r + k] = T.m[4 * r] * b.R[k] + T.m[4 * r + 1] * b.R[3 + k] + T.m[4 * r + 2] * b.R[6 + k];
  w.c = T.apply(b.centre);
  w.h = b.half;
  return w;
}

// Axis-aligned bounds of a world box.
inline Aabb aabb_of(const WorldBox& w) {
  const double* R = w.R;
  const Vec3 e = {std::fabs(R[0]) * w.h.x + std::fabs(R[1]) * w.h.y + std::fabs(R[2]) * w.h.z,
                  std::fabs(R[3]) * w.h.x + std::fabs(R[4]) * w.h.y + std::fabs(R[5]) * w.h.z,
                  std::fabs(R[6]) * w.h.x + std::fabs(R[7]) * w.h.y + std::fabs(R[8]) * w.h.z};
  return {w.c - e, w.c + e};
}

inline Aabb aabb_of_sphere(Vec3 c, double r) { return {c - Vec3{r, r, r}, c + Vec3{r, r, r}}; }

// Squared gap between two axis-aligned boxes (0 when they overlap).
inline double gap2(const Aabb& a, const Aabb& b) {
  const double dx = std::max(0.0, std::max(a.lo.x - b.hi.x, b.lo.x - a.hi.x));
  const double dy = std::max(0.0, std::max(a.lo.y - b.hi.y, b.lo.y - a.hi.y));
  const double dz = std::max(0.0, std::max(a.lo.z - b.hi.z, b.lo.z - a.hi.z));
  return dx * dx + dy * dy + dz * dz;
}

// Boxes sqrt(g2) apart hold only bodies farther apart than thr (which may be < 0); overlapping
// boxes (g2 = 0) bound nothing for penetrating bodies.
inline bool far_apart(double g2, double thr) { return g2 > 0.0 && (thr <= 0.0 || g2 > thr * thr); }

// Lower bound [m] of the signed distance of bodies inside their bounding spheres.
inline double sphere_gap(Vec3 ca, double ra, Vec3 cb, double rb) { return norm(ca - cb) - ra - rb; }

// Are bounding spheres more than `limit` apart?
inline bool spheres_apart(Vec3 ca, double ra, Vec3 cb, double rb, double limit) {
  const double r = ra + rb + limit;
  return norm2(ca - cb) > r * r;
}

// Lower bound [m] of the signed distance of a body inside box a and one inside the sphere (c, r):
// the box's signed distance to the centre, minus the radius.
inline double box_sphere_gap(const WorldBox& a, Vec3 c, double r) {
  const Vec3 d = c - a.c;
  const double h[3] = {a.h.x, a.h.y, a.h.z};
  double dd = 0.0;
  double most = -std::numeric_limits<double>::infinity();  // inside: minus the depth below the nearest face
  for (int k = 0; k < 3; ++k) {  // branch-free: the sign of t is unpredictable in a broad phase
    const double t = std::fabs(d.x * a.R[k] + d.y * a.R[3 + k] + d.z * a.R[6 + k]) - h[k];
    const double out = std::max(t, 0.0);
    dd += out * out;
    most = std::max(most, t);
  }
  if (dd > 0.0) return std::sqrt(dd) - r;
  return most - r;
}

// Lower bound of the distance of bodies inside boxes a and b from the 15 separating axes; returns
// as soon as the bound exceeds `stop`.
inline double box_gap(const WorldBox& a, const WorldBox& b, double stop) {
  const Vec3 t = b.c - a.c;
  double Rm[9], Ra[9], ta[3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      const double v = a.R[i] * b.R[j] + a.R[3 + i] * b.R[3 + j] + a.R[6 + i] * b.R[6 + j];
      Rm[3 * i + j] = v;
      Ra[3 * i + j] = std::fabs(v) + 1e-12;
    }
  const double ha[3] = {a.h.x, a.h.y, a.h.z}, hb[3] = {b.h.x, b.h.y, b.h.z};
  double g = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    ta[i] = t.x * a.R[i] + t.y * a.R[3 + i] + t.z * a.R[6 + i];
    const double gap = std::fabs(ta[i]) - ha[i] - (hb[0] * Ra[3 * i] + hb[1] * Ra[3 * i + 1] + hb[2] * Ra[3 * i + 2]);
    if (gap > g && (g = gap) > stop) return g;
  }
  for (int j = 0; j < 3; ++j) {
    const double tj = t.x * b.R[j] + t.y * b.R[3 + j] + t.z * b.R[6 + j];
    const double gap = std::fabs(tj) - (ha[0] * Ra[j] + ha[1] * Ra[3 + j] + ha[2] * Ra[6 + j]) - hb[j];
    if (gap > g && (g = gap) > stop) return g;
  }
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const double r = Rm[3 * i + j];
      const double ln2 = 1.0 - r * r;
      if (ln2 < 1e-10) continue;  // parallel axes: covered by the face axes
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = ha[i1] * Ra[3 * i2 + j] + ha[i2] * Ra[3 * i1 + j];
      const double rb = hb[j1] * Ra[3 * i + j2] + hb[j2] * Ra[3 * i + j1];
      const double proj = std::fabs(ta[i2] * Rm[3 * i1 + j] - ta[i1] * Rm[3 * i2 + j]);
      const double gap = (proj - ra - rb) / std::sqrt(ln2);
      if (gap > g && (g = gap) > stop) return g;
    }
  }
  return g;
}

}  // namespace fieldplan
