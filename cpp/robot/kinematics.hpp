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

#include "util/math.hpp"
#include "util/trig.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace fieldplan {

enum JointKind : int32_t { kFixed = 0, kRevolute = 1, kPrismatic = 2 };

// The 12 entries of origin o moved along unit axis a by v (prismatic joint).
inline void prismatic_local(const Pose& o, Vec3 a, double v, double* l) {
  for (int e = 0; e < 12; ++e) l[e] = o.m[e];
  l[3] = o.m[3] + o.m[0] * (a.x * v) + o.m[1] * (a.y * v) + o.m[2] * (a.z * v);
  l[7] = o.m[7] + o.m[4] * (a.x * v) + o.m[5] * (a.y * v) + o.m[6] * (a.z * v);
  l[11] = o.m[11] + o.m[8] * (a.x * v) + o.m[9] * (a.y * v) + o.m[10] * (a.z * v);
}

// The 12 entries of origin o rotated about unit axis a by the angle of sine s, cosine c.
inline void revolute_local(const Pose& o, Vec3 a, double s, double c, double* l) {
  for (int e = 0; e < 12; ++e) l[e] = o.m[e];
  if (a.x == 0.0 && a.y == 0.0) {  // most URDF axes: (0, 0, +-1) only mixes columns 0 and 1
    const double sz = a.z * s;
    for (int r = 0; r < 3; ++r) {
      const double o0 = o.m[4 * r], o1 = o.m[4 * r + 1];
      l[4 * r] = o0 * c + o1 * sz;
      l[4 * r + 1] = o1 * c - o0 * sz;
    }
    return;
  }
  // Rodrigues: R = c I + s [a]x + (1 - c) a a^T
  const double t = 1.0 - c;
  const double R[9] = {t * a.x * a.x + c,       t * a.x * a.y - s * a.z, t * a.x * a.z + s * a.y,
                       t * a.x * a.y + s * a.z, t * a.y * a.y + c,       t * a.y * a.z - s * a.x,
                       t * a.x * a.z - s * a.y, t * a.y * a.z + s * a.x, t * a.z * a.z + c};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) l[4 * r + k] = o.m[4 * r] * R[k] + o.m[4 * r + 1] * R[3 + k] + o.m[4 * r + 2] * R[6 + k];
}

// Poses of L configurations at once, entry-major: m[e][j] is entry e of configuration j.
template <int L>
struct PoseLanes {
  double m[12][L];
  Pose lane(int j) const {
    Pose p;
    for (int e = 0; e < 12; ++e) p.m[e] = m[e][j];
    return p;
  }
};

// Configurations a batch query poses together.
constexpr int kLanes = 8;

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

  // World poses of `count` (1..L) configurations, rows of Q (stride n_dof), into T (n_links); the
  // lanes past count repeat the last configuration. One configuration gets the same bits whatever
  // the lanes beside it, (the loops over lanes vectorise).
  void forward_lanes(const double* Q, int count, PoseLanes<kLanes>* T) const;
  void forward_lanes(const double* q, int count, PoseLanes<1>* T) const;

  // Positions (K, 3) and Jacobians (K, 3, n_dof) d pos / d q (world frame) of
  // points pts (K, 3) fixed in links[k], from the link poses T (n_links).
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

// Configuration `lane` of link poses T (n_links) as (n_links, 4, 4) row-major matrices in out.
// `stream` writes with non-temporal stores (out 16-byte aligned): for outputs far larger than the
// caches, which are then not filled with them; call stream_fence() before they are read.
inline void write_matrices(const PoseLanes<kLanes>* T, int n_links, int lane, double* out, bool stream) {
  for (int i = 0; i < n_links; ++i) {
    double m[12];
    for (int e = 0; e < 12; ++e) m[e] = T[i].m[e][lane];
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
