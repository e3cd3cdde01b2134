// Forward kinematics and point Jacobians over a flattened joint tree.
//
// Links are indexed 0..L-1; `order` lists them parents first. Link i hangs
// off `parent[i]` (-1 for the root) through a joint whose frame is
// `origin[i]` in the parent frame at q = 0 and which moves along/about the
// unit `axis[i]` (joint frame = child link frame) by the joint value
// `mult[i] * q[qidx[i]] + offset[i]` (mimic joints resolved to their leader).
#pragma once

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "math.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace fieldplan {

enum JointKind : int32_t { kFixed = 0, kRevolute = 1, kPrismatic = 2 };

// (sin x, cos x) to about 1 ulp: Cody-Waite reduction to [-pi/4, pi/4] and
// Taylor polynomials, branch-free for |x| < 1e6 (libm beyond).
inline void sincos(double x, double& s, double& c) {
  constexpr double kPio2Hi = 1.57079632673412561417e+00;  // first 33 bits of pi/2
  constexpr double kPio2Lo = 6.07710050650619224932e-11;  // pi/2 - kPio2Hi
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  if (!(std::fabs(x) < 1.0e6)) {  // keeps n * kPio2Hi exact below
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  const double n = std::floor(x * kTwoOverPi + 0.5);
  const double r = (x - n * kPio2Hi) - n * kPio2Lo;
  const double z = r * r;
  const double sp =
      r + r * z *
              (-1.0 / 6.0 +
               z * (1.0 / 120.0 +
                    z * (-1.0 / 5040.0 +
                         z * (1.0 / 362880.0 +
                              z * (-1.0 / 39916800.0 +
                                   z * (1.0 / 6227020800.0 +
                                        z * (-1.0 / 1307674368000.0 + z * (1.0 / 355687428096000.0))))))));
  const double cp =
      1.0 - 0.5 * z +
      z * z *
          (1.0 / 24.0 +
           z * (-1.0 / 720.0 +
                z * (1.0 / 40320.0 +
                     z * (-1.0 / 3628800.0 +
                          z * (1.0 / 479001600.0 + z * (-1.0 / 87178291200.0 + z * (1.0 / 20922789888000.0)))))));
  const double quadrant = n - 4.0 * std::floor(n * 0.25);  // 0..3
  const bool odd = quadrant == 1.0 || quadrant == 3.0;
  double ss = odd ? cp : sp;
  double cc = odd ? sp : cp;
  if (quadrant >= 2.0) ss = -ss;
  if (quadrant == 1.0 || quadrant == 2.0) cc = -cc;
  s = ss;
  c = cc;
}

struct KinematicTree {
  int n_links = 0;
  int n_dof = 0;
  std::vector<int32_t> order, parent, kind, qidx;
  std::vector<Pose> origin;
  std::vector<Vec3> axis;
  std::vector<double> mult, offset;

  // Throws std::invalid_argument when the arrays do not describe a tree.
  void validate() const {
    const auto L = static_cast<size_t>(n_links);
    if (order.size() != L || parent.size() != L || kind.size() != L || qidx.size() != L ||
        origin.size() != L || axis.size() != L || mult.size() != L || offset.size() != L)
      throw std::invalid_argument("kinematic tree arrays differ in length");
    std::vector<char> seen(L, 0);
    for (size_t k = 0; k < L; ++k) {
      const int i = order[k];
      if (i < 0 || i >= n_links || seen[i]) throw std::invalid_argument("order is not a permutation of the links");
      const int p = parent[i];
      if (p >= n_links || (p >= 0 && !seen[p]))
        throw std::invalid_argument("link " + std::to_string(i) + " comes before its parent in order");
      if (kind[i] != kFixed && (qidx[i] < 0 || qidx[i] >= n_dof))
        throw std::invalid_argument("link " + std::to_string(i) + " has a joint index outside q");
      if (kind[i] < kFixed || kind[i] > kPrismatic) throw std::invalid_argument("unknown joint kind");
      seen[i] = 1;
    }
  }

  // The joint's motion composed onto its origin: T_parent_link of link i at joint value v.
  Pose local(int i, const double* q) const {
    const Pose& o = origin[i];
    if (kind[i] == kFixed) return o;
    const double v = mult[i] * q[qidx[i]] + offset[i];
    Pose l = o;
    const Vec3 a = axis[i];
    if (kind[i] == kPrismatic) {
      l.m[3] = o.m[3] + o.m[0] * (a.x * v) + o.m[1] * (a.y * v) + o.m[2] * (a.z * v);
      l.m[7] = o.m[7] + o.m[4] * (a.x * v) + o.m[5] * (a.y * v) + o.m[6] * (a.z * v);
      l.m[11] = o.m[11] + o.m[8] * (a.x * v) + o.m[9] * (a.y * v) + o.m[10] * (a.z * v);
      return l;
    }
    double s, c;
    sincos(v, s, c);
    if (a.x == 0.0 && a.y == 0.0) {  // most URDF axes: (0, 0, +-1) only mixes columns 0 and 1
      s *= a.z;
      for (int r = 0; r < 3; ++r) {
        const double o0 = o.m[4 * r], o1 = o.m[4 * r + 1];
        l.m[4 * r] = o0 * c + o1 * s;
        l.m[4 * r + 1] = o1 * c - o0 * s;
      }
      return l;
    }
    // Rodrigues: R = c I + s [a]x + (1 - c) a a^T
    const double t = 1.0 - c;
    const double R[9] = {t * a.x * a.x + c,       t * a.x * a.y - s * a.z, t * a.x * a.z + s * a.y,
                         t * a.x * a.y + s * a.z, t * a.y * a.y + c,       t * a.y * a.z - s * a.x,
                         t * a.x * a.z - s * a.y, t * a.y * a.z + s * a.x, t * a.z * a.z + c};
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k)
        l.m[4 * r + k] = o.m[4 * r] * R[k] + o.m[4 * r + 1] * R[3 + k] + o.m[4 * r + 2] * R[6 + k];
    return l;
  }

  // World poses T_world_link of every link at q (n_dof) into T (n_links).
  void forward(const double* q, Pose* T) const {
    for (int k = 0; k < n_links; ++k) {
      const int i = order[k];
      const int p = parent[i];
      T[i] = p >= 0 ? compose(T[p], local(i, q)) : local(i, q);
    }
  }

  // Positions (K, 3) and Jacobians (K, 3, n_dof) d pos / d q (world frame) of
  // points pts (K, 3) fixed in links[k], from the poses T of forward().
  void point_jacobians(const Pose* T, const int32_t* links, const double* pts, int K, double* pos,
                       double* jac) const {
    for (int k = 0; k < K; ++k) {
      const int lk = links[k];
      const Vec3 w = T[lk].apply({pts[3 * k], pts[3 * k + 1], pts[3 * k + 2]});
      pos[3 * k] = w.x;
      pos[3 * k + 1] = w.y;
      pos[3 * k + 2] = w.z;
      double* J = jac + static_cast<size_t>(k) * 3 * n_dof;
      for (int e = 0; e < 3 * n_dof; ++e) J[e] = 0.0;
      for (int j = lk; j >= 0; j = parent[j]) {
        if (kind[j] == kFixed) continue;
        const Vec3 a = T[j].rotate(axis[j]);  // the joint's motion leaves its axis fixed in the child frame
        const double m = mult[j];
        const int col = qidx[j];
        Vec3 v = a;
        if (kind[j] == kRevolute) v = cross(a, w - T[j].translation());
        J[col] += m * v.x;
        J[n_dof + col] += m * v.y;
        J[2 * n_dof + col] += m * v.z;
      }
    }
  }
};

// The world poses of q as (n_links, 4, 4) row-major matrices in out, computed in T (n_links).
// `stream` writes with non-temporal stores (out 16-byte aligned): for outputs far larger than
// the caches, which are then not filled with them; call stream_fence() before reading them.
inline void forward_matrices(const KinematicTree& k, const double* q, Pose* T, double* out, bool stream) {
  k.forward(q, T);
  for (int i = 0; i < k.n_links; ++i) {
    const double* m = T[i].m;
    double* o = out + 16 * static_cast<size_t>(i);
#if defined(__SSE2__)
    if (stream) {
      for (int r = 0; r < 12; r += 2) _mm_stream_pd(o + r, _mm_set_pd(m[r + 1], m[r]));
      _mm_stream_pd(o + 12, _mm_set_pd(0.0, 0.0));
      _mm_stream_pd(o + 14, _mm_set_pd(1.0, 0.0));
      continue;
    }
#endif
    for (int r = 0; r < 12; ++r) o[r] = m[r];
    o[12] = o[13] = o[14] = 0.0;
    o[15] = 1.0;
  }
}

inline void stream_fence() {
#if defined(__SSE2__)
  _mm_sfence();
#endif
}

}  // namespace fieldplan
