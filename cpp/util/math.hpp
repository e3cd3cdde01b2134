// Small fixed-size vector and rigid-transform algebra (double precision).
#pragma once

#include <algorithm>
#include <cmath>

namespace fieldplan {

struct Vec3 {
  double x = 0.0, y = 0.0, z = 0.0;
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double norm2(Vec3 a) { return dot(a, a); }
inline double norm(Vec3 a) { return std::sqrt(norm2(a)); }
inline Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// A rigid transform as the top three rows of a 4x4 matrix, row-major: [R | t].
struct Pose {
  double m[12] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};

  // R p + t: a point of this frame in the parent frame.
  Vec3 apply(Vec3 p) const {
    return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3],
            m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
            m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
  }
  // R d: a direction of this frame in the parent frame.
  Vec3 rotate(Vec3 d) const {
    return {m[0] * d.x + m[1] * d.y + m[2] * d.z, m[4] * d.x + m[5] * d.y + m[6] * d.z,
            m[8] * d.x + m[9] * d.y + m[10] * d.z};
  }
  // R^T d: a parent-frame direction in this frame.
  Vec3 rotate_inv(Vec3 d) const {
    return {m[0] * d.x + m[4] * d.y + m[8] * d.z, m[1] * d.x + m[5] * d.y + m[9] * d.z,
            m[2] * d.x + m[6] * d.y + m[10] * d.z};
  }
  Vec3 translation() const { return {m[3], m[7], m[11]}; }
  Vec3 column(int k) const { return {m[k], m[4 + k], m[8 + k]}; }
};

// a * b (apply b, then a).
inline Pose compose(const Pose& a, const Pose& b) {
  Pose out;
  for (int r = 0; r < 3; ++r) {
    const double a0 = a.m[4 * r], a1 = a.m[4 * r + 1], a2 = a.m[4 * r + 2], a3 = a.m[4 * r + 3];
    out.m[4 * r] = a0 * b.m[0] + a1 * b.m[4] + a2 * b.m[8];
    out.m[4 * r + 1] = a0 * b.m[1] + a1 * b.m[5] + a2 * b.m[9];
    out.m[4 * r + 2] = a0 * b.m[2] + a1 * b.m[6] + a2 * b.m[10];
    out.m[4 * r + 3] = a0 * b.m[3] + a1 * b.m[7] + a2 * b.m[11] + a3;
  }
  return out;
}

// Pose from a row-major 4x4 (or 3x4) matrix; only the top three rows are read.
inline Pose pose_from_rows(const double* rows) {
  Pose p;
  for (int i = 0; i < 12; ++i) p.m[i] = rows[i];
  return p;
}

// The rotation vector (axis times angle [rad], angle in [0, pi]) of the rotation that takes the
// orientation of `from` to that of `to`, in the parent frame: log(R_to R_from^T).
inline Vec3 rotation_between(const Pose& from, const Pose& to) {
  double R[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      R[3 * r + c] = to.m[4 * r] * from.m[4 * c] + to.m[4 * r + 1] * from.m[4 * c + 1] + to.m[4 * r + 2] * from.m[4 * c + 2];
  // unit quaternion (w, v) of R, from its largest component (stable for every angle)
  const double tr = R[0] + R[4] + R[8];
  double w, x, y, z;
  if (tr >= R[0] && tr >= R[4] && tr >= R[8]) {
    w = 0.5 * std::sqrt(std::max(0.0, 1.0 + tr));
    const double f = 0.25 / w;
    x = (R[7] - R[5]) * f, y = (R[2] - R[6]) * f, z = (R[3] - R[1]) * f;
  } else if (R[0] >= R[4] && R[0] >= R[8]) {
    x = 0.5 * std::sqrt(std::max(0.0, 1.0 + R[0] - R[4] - R[8]));
    const double f = 0.25 / x;
    w = (R[7] - R[5]) * f, y = (R[1] + R[3]) * f, z = (R[2] + R[6]) * f;
  } else if (R[4] >= R[8]) {
    y = 0.5 * std::sqrt(std::max(0.0, 1.0 - R[0] + R[4] - R[8]));
    const double f = 0.25 / y;
    w = (R[2] - R[6]) * f, x = (R[1] + R[3]) * f, z = (R[5] + R[7]) * f;
  } else {
    z = 0.5 * std::sqrt(std::max(0.0, 1.0 - R[0] - R[4] + R[8]));
    const double f = 0.25 / z;
    w = (R[3] - R[1]) * f, x = (R[2] + R[6]) * f, y = (R[5] + R[7]) * f;
  }
  if (w < 0.0) w = -w, x = -x, y = -y, z = -z;
  const double s = std::sqrt(x * x + y * y + z * z);
  if (s < 1e-300) return {2.0 * x, 2.0 * y, 2.0 * z};
  const double k = 2.0 * std::atan2(s, w) / s;
  return {k * x, k * y, k * z};
}

}  // namespace fieldplan
