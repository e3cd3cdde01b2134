#include "robot/kinematics.hpp"

#include <algorithm>

#include "util/clones.hpp"

namespace fieldplan {
namespace {

// Column k of out = P * local, the local column being per lane (lk[row][lane]) or constant
// (ck[row]); the sums run in the order of compose().
template <int L>
inline void column_lanes(const PoseLanes<L>& __restrict P, const double (*__restrict lk)[L], int k,
                         PoseLanes<L>& __restrict out) {
  for (int r = 0; r < 3; ++r)
    for (int j = 0; j < L; ++j)
      out.m[4 * r + k][j] = P.m[4 * r][j] * lk[0][j] + P.m[4 * r + 1][j] * lk[1][j] + P.m[4 * r + 2][j] * lk[2][j];
}

template <int L>
inline void column_const(const PoseLanes<L>& __restrict P, const double* ck, int k, PoseLanes<L>& __restrict out) {
  const double c0 = ck[0], c1 = ck[1], c2 = ck[2];
  for (int r = 0; r < 3; ++r)
    for (int j = 0; j < L; ++j)
      out.m[4 * r + k][j] = P.m[4 * r][j] * c0 + P.m[4 * r + 1][j] * c1 + P.m[4 * r + 2][j] * c2;
}

// The translation column also adds the parent's translation (last, as compose() does).
template <int L>
inline void add_translation(const PoseLanes<L>& __restrict P, PoseLanes<L>& __restrict out) {
  for (int r = 0; r < 3; ++r)
    for (int j = 0; j < L; ++j) out.m[4 * r + 3][j] = out.m[4 * r + 3][j] + P.m[4 * r + 3][j];
}

template <int L>
inline __attribute__((always_inline)) void forward_impl(const KinematicTree& k, const double* Q, int count,
                                                        PoseLanes<L>* T) {
  const int n = k.n_dof;
  alignas(32) double v[L], s[L], c[L];
  alignas(32) double cols[4][3][L] = {};  // per-lane columns of the local pose
  for (int idx = 0; idx < k.n_links; ++idx) {
    const int i = k.order[idx];
    const Pose& o = k.origin[i];
    const Vec3 a = k.axis[i];
    PoseLanes<L>& out = T[i];
    const int p = k.parent[i];
    // constant columns of the local pose (those the joint leaves as in the origin)
    const double oc[4][3] = {{o.m[0], o.m[4], o.m[8]}, {o.m[1], o.m[5], o.m[9]}, {o.m[2], o.m[6], o.m[10]},
                             {o.m[3], o.m[7], o.m[11]}};
    bool varies[4] = {false, false, false, false};
    if (k.kind[i] != kFixed) {
      const int qi = k.qidx[i];
      for (int j = 0; j < L; ++j) v[j] = k.mult[i] * Q[std::min(j, count - 1) * n + qi] + k.offset[i];
    }
    if (k.kind[i] == kPrismatic) {
      varies[3] = true;
      for (int j = 0; j < L; ++j) {
        cols[3][0][j] = o.m[3] + o.m[0] * (a.x * v[j]) + o.m[1] * (a.y * v[j]) + o.m[2] * (a.z * v[j]);
        cols[3][1][j] = o.m[7] + o.m[4] * (a.x * v[j]) + o.m[5] * (a.y * v[j]) + o.m[6] * (a.z * v[j]);
        cols[3][2][j] = o.m[11] + o.m[8] * (a.x * v[j]) + o.m[9] * (a.y * v[j]) + o.m[10] * (a.z * v[j]);
      }
    } else if (k.kind[i] == kRevolute) {
      for (int j = 0; j < L; ++j) sincos_reduced(v[j], s[j], c[j]);
      for (int j = 0; j < L; ++j)
        if (!(std::fabs(v[j]) < kSincosReduced)) s[j] = std::sin(v[j]), c[j] = std::cos(v[j]);
      if (a.x == 0.0 && a.y == 0.0) {  // as revolute_local's shortcut
        varies[0] = varies[1] = true;
        for (int r = 0; r < 3; ++r) {
          const double o0 = o.m[4 * r], o1 = o.m[4 * r + 1];
          for (int j = 0; j < L; ++j) {
            const double sz = a.z * s[j];
            cols[0][r][j] = o0 * c[j] + o1 * sz;
            cols[1][r][j] = o1 * c[j] - o0 * sz;
          }
        }
      } else {
        varies[0] = varies[1] = varies[2] = true;
        double row[12];
        for (int j = 0; j < L; ++j) {
          revolute_local(o, a, s[j], c[j], row);
          for (int r = 0; r < 3; ++r)
            for (int kk = 0; kk < 3; ++kk) cols[kk][r][j] = row[4 * r + kk];
        }
      }
    }
    if (p < 0) {  // the root: its local pose is its world pose
      for (int kk = 0; kk < 4; ++kk)
        for (int r = 0; r < 3; ++r) {
          if (varies[kk])
            for (int j = 0; j < L; ++j) out.m[4 * r + kk][j] = cols[kk][r][j];
          else
            for (int j = 0; j < L; ++j) out.m[4 * r + kk][j] = oc[kk][r];
        }
      continue;
    }
    const PoseLanes<L>& P = T[p];
    for (int kk = 0; kk < 4; ++kk) {
      if (varies[kk])
        column_lanes(P, cols[kk], kk, out);
      else
        column_const(P, oc[kk], kk, out);
    }
    add_translation(P, out);
  }
}

FIELDPLAN_CLONES
void forward_batch(const KinematicTree& k, const double* Q, int count, PoseLanes<kLanes>* T) {
  forward_impl<kLanes>(k, Q, count, T);
}

}  // namespace

void KinematicTree::forward_lanes(const double* Q, int count, PoseLanes<kLanes>* T) const { forward_batch(*this, Q, count, T); }

void KinematicTree::forward_lanes(const double* q, int count, PoseLanes<1>* T) const { forward_impl<1>(*this, q, count, T); }

}  // namespace fieldplan
