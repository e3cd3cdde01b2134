// Jacobians of points and frames fixed on a link of a posed robot, and damped least squares.
#pragma once

#include <cmath>
#include <vector>

#include "collision/queries.hpp"

namespace fieldplan {

// out[i] += scale * u . d p / d q_i for the world point p fixed on link l (at the poses of pw):
// J(p)^T u, the joint-space image of a direction at that point.
inline void add_jacobian_transpose(const KinematicTree& k, const PosedWorld& pw, int l, Vec3 p, Vec3 u, double scale,
                                   double* out) {
  for (int j = l; j >= 0; j = k.parent[j]) {
    if (k.kind[j] == kFixed) continue;
    const Pose T = pw.link_pose(j);
    const Vec3 a = T.rotate(k.axis[j]);
    const Vec3 v = k.kind[j] == kRevolute ? cross(a, p - T.translation()) : a;
    out[k.qidx[j]] += scale * k.mult[j] * dot(u, v);
  }
}

// The (6, n_dof) row-major Jacobian of link l's frame at world point p (fixed on l): rows 0-2 the
// point's linear velocity [m/s per unit q'], rows 3-5 the link's angular velocity [rad/s].
inline void frame_jacobian(const KinematicTree& k, const PosedWorld& pw, int l, Vec3 p, double* J) {
  const int n = k.n_dof;
  for (int e = 0; e < 6 * n; ++e) J[e] = 0.0;
  for (int j = l; j >= 0; j = k.parent[j]) {
    if (k.kind[j] == kFixed) continue;
    const Pose T = pw.link_pose(j);
    const Vec3 a = T.rotate(k.axis[j]);
    const double m = k.mult[j];
    const int c = k.qidx[j];
    const Vec3 v = k.kind[j] == kRevolute ? cross(a, p - T.translation()) : a;
    const Vec3 w = k.kind[j] == kRevolute ? a : Vec3{};
    const double col[6] = {v.x, v.y, v.z, w.x, w.y, w.z};
    for (int r = 0; r < 6; ++r) J[r * n + c] += m * col[r];
  }
}

// out (n) = J^T (J J^T + lambda^2 I)^-1 x for J (rows, n) row-major, rows <= 6: the damped
// least-squares joint motion that best produces task motion x (rows). Returns false when the
// system is singular (lambda 0 and J rank-deficient); out is then zero.
inline bool damped_least_squares(const double* J, int rows, int n, double lambda, const double* x, double* out) {
  double A[36], y[6];
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c <= r; ++c) {
      double s = r == c ? lambda * lambda : 0.0;
      for (int i = 0; i < n; ++i) s += J[r * n + i] * J[c * n + i];
      A[r * rows + c] = s;
    }
  for (int c = 0; c < rows; ++c) {  // Cholesky, lower triangle in place
    double d = A[c * rows + c];
    for (int i = 0; i < c; ++i) d -= A[c * rows + i] * A[c * rows + i];
    if (!(d > 0.0)) {
      for (int i = 0; i < n; ++i) out[i] = 0.0;
      return false;
    }
    d = std::sqrt(d);
    A[c * rows + c] = d;
    for (int r = c + 1; r < rows; ++r) {
      double s = A[r * rows + c];
      for (int i = 0; i < c; ++i) s -= A[r * rows + i] * A[c * rows + i];
      A[r * rows + c] = s / d;
    }
  }
  for (int r = 0; r < rows; ++r) {  // L z = x, then L^T y = z
    double s = x[r];
    for (int i = 0; i < r; ++i) s -= A[r * rows + i] * y[i];
    y[r] = s / A[r * rows + r];
  }
  for (int r = rows - 1; r >= 0; --r) {
    double s = y[r];
    for (int i = r + 1; i < rows; ++i) s -= A[i * rows + r] * y[i];
    y[r] = s / A[r * rows + r];
  }
  for (int i = 0; i < n; ++i) {
    double s = 0.0;
    for (int r = 0; r < rows; ++r) s += J[r * n + i] * y[r];
    out[i] = s;
  }
  return true;
}

}  // namespace fieldplan
