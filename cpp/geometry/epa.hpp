// EPA: penetration depth of two overlapping cores, from GJK's final simplex.
//
// The polytope inside C = A - B is grown towards the face nearest the origin
// until its gap is below kEpaEpsAbs + kEpaEpsRel * depth, or until it is full
// (kEpaMaxVertices; only curved shapes in deep contact get near it).
#pragma once

#include <cmath>
#include <limits>

#include "geometry/gjk.hpp"

namespace fieldplan {

constexpr double kEpaEpsAbs = 1e-12;
constexpr double kEpaEpsRel = 1e-10;
constexpr int kEpaMaxVertices = 256;
constexpr int kEpaMaxFaces = 2 * kEpaMaxVertices + 16;
constexpr double kEpaDegenerate = 1e-12;

struct EpaResult {
  double depth;  // >= 0
  Vec3 normal;   // outward normal of C at its boundary point nearest the origin (A moves by -depth n to separate)
  Vec3 pa, pb;   // core witnesses
};

// Working memory of one EPA run (about 60 KB: kept per thread, not on the stack).
struct EpaScratch {
  Vec3 V[kEpaMaxVertices], VA[kEpaMaxVertices], VB[kEpaMaxVertices];
  int F[kEpaMaxFaces][3];
  Vec3 FN[kEpaMaxFaces];
  double FD[kEpaMaxFaces];
  char visible[kEpaMaxFaces];
  int stack[kEpaMaxFaces];
  int horizon[3 * kEpaMaxFaces][2];
  int candidates[kEpaMaxFaces];

  void add(int i, const SupportPair& p) {
    VA[i] = p.a;
    VB[i] = p.b;
    V[i] = p.a - p.b;
  }
  void face(int f, int i, int j, int k) {
    F[f][0] = i, F[f][1] = j, F[f][2] = k;
    const Vec3 n = cross(V[j] - V[i], V[k] - V[i]);
    const double nn = norm(n);
    if (nn <= 1e-300) {
      FN[f] = {};
      FD[f] = std::numeric_limits<double>::infinity();
      return;
    }
    FN[f] = {n.x / nn, n.y / nn, n.z / nn};
    FD[f] = std::max(0.0, dot(FN[f], V[i]));
  }
  void face_oriented(int f, int i, int j, int k, Vec3 centroid) {
    face(f, i, j, k);
    if (dot(FN[f], V[i] - centroid) < 0.0) face(f, i, k, j);
  }
};

// Penetration of the cores of A and B. `s` is GJK's simplex on overlap (1 to 4 vertices); `ga`,
// `gb` the witnesses to return when C is flat (depth 0).
inline EpaResult epa(const PosedBody& A, const PosedBody& B, const Simplex& s, Vec3 ga, Vec3 gb, EpaScratch& m) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int i = 0; i < s.n; ++i) m.add(i, {s.a[i], s.b[i]});
  int nv = s.n;
  if (nv == 1) {
    bool found = false;
    for (int k = 0; k < 6 && !found; ++k) {
      const double sg = k % 2 == 0 ? 1.0 : -1.0;
      const Vec3 d = {k / 2 == 0 ? sg : 0.0, k / 2 == 1 ? sg : 0.0, k / 2 == 2 ? sg : 0.0};
      const SupportPair p = support_pair(A, B, d);
      if (norm2(p.w() - m.V[0]) > kEpaDegenerate * kEpaDegenerate) {
        m.add(1, p);
        found = true;
      }
    }
    if (!found) return {0.0, {0.0, 0.0, 1.0}, ga, gb};
    nv = 2;
  }
  if (nv == 2) {
    Vec3 l = m.V[1] - m.V[0];
    l = (1.0 / norm(l)) * l;
    Vec3 u = std::fabs(l.x) < 0.57735 ? Vec3{0.0, l.z, -l.y} : Vec3{-l.z, 0.0, l.x};
    u = (1.0 / norm(u)) * u;
    const Vec3 u2 = cross(l, u);
    bool found = false;
    for (int k = 0; k < 6 && !found; ++k) {
      const double ang = k * (M_PI / 3.0);
      const Vec3 d = std::cos(ang) * u + std::sin(ang) * u2;
      const SupportPair p = support_pair(A, B, d);
      Vec3 e = p.w() - m.V[0];
      e = e - dot(e, l) * l;
      if (norm2(e) > kEpaDegenerate * kEpaDegenerate) {
        m.add(2, p);
        found = true;
      }
    }
    if (!found) return {0.0, u, ga, gb};
    nv = 3;
  }
  int nf;
  if (nv == 3) {
    Vec3 n = cross(m.V[1] - m.V[0], m.V[2] - m.V[0]);
    n = (1.0 / norm(n)) * n;
    const SupportPair p = support_pair(A, B, n);
    const SupportPair q = support_pair(A, B, -n);
    if (dot(n, p.w() - m.V[0]) <= kEpaDegenerate) return {0.0, n, ga, gb};
    if (-dot(n, q.w() - m.V[0]) <= kEpaDegenerate) return {0.0, -n, ga, gb};
    m.add(3, p);
    m.add(4, q);
    nv = 5;
    const Vec3 c = (1.0 / 5.0) * ((((m.V[0] + m.V[1]) + m.V[2]) + m.V[3]) + m.V[4]);
    m.face_oriented(0, 0, 1, 3, c);
    m.face_oriented(1, 1, 2, 3, c);
    m.face_oriented(2, 2, 0, 3, c);
    m.face_oriented(3, 0, 1, 4, c);
    m.face_oriented(4, 1, 2, 4, c);
    m.face_oriented(5, 2, 0, 4, c);
    nf = 6;
  } else {
    const Vec3 c = 0.25 * (((m.V[0] + m.V[1]) + m.V[2]) + m.V[3]);
    m.face_oriented(0, 0, 1, 2, c);
    m.face_oriented(1, 0, 1, 3, c);
    m.face_oriented(2, 0, 2, 3, c);
    m.face_oriented(3, 1, 2, 3, c);
    nf = 4;
  }
  // best face so far: the least face distance never decreases in exact arithmetic; if rounding
  // makes it drop, the earlier face is kept
  double best_d = -1.0;
  int best[3] = {0, 0, 0};
  Vec3 best_n;
  for (int it = 0; it < kEpaMaxVertices; ++it) {
    int f = 0;
    for (int g = 1; g < nf; ++g)
      if (m.FD[g] < m.FD[f]) f = g;
    const double d = m.FD[f];
    if (d == kInf || d < best_d - 1e-14 * (1.0 + best_d)) break;
    best_d = d;
    best[0] = m.F[f][0], best[1] = m.F[f][1], best[2] = m.F[f][2];
    const Vec3 n = m.FN[f];
    best_n = n;
    const SupportPair p = support_pair(A, B, n);
    const Vec3 w = p.w();
    if (dot(w, n) - d <= kEpaEpsAbs + kEpaEpsRel * d || nv >= kEpaMaxVertices) break;
    // faces visible from w: a flood fill from f over shared edges, so that the removed region is
    // connected and its boundary one loop. The faces w is in front of (and f) are listed first: a
    // neighbour found among them is visible, one not among them is behind the horizon.
    int nc = 0;
    for (int g = 0; g < nf; ++g) {
      m.visible[g] = 0;
      if (dot(m.FN[g], w - m.V[m.F[g][0]]) > 0.0 || g == f) m.candidates[nc++] = g;
    }
    m.visible[f] = 1;
    m.stack[0] = f;
    int top = 1, nh = 0;
    while (top > 0) {
      const int g = m.stack[--top];
      for (int q = 0; q < 3; ++q) {
        const int i0 = m.F[g][q], i1 = m.F[g][(q + 1) % 3];
        int h = -1;  // the neighbour across edge (i0, i1) holds the edge (i1, i0)
        for (int c = 0; c < nc && h < 0; ++c) {
          const int* e = m.F[m.candidates[c]];
          if ((e[0] == i1 && e[1] == i0) || (e[1] == i1 && e[2] == i0) || (e[2] == i1 && e[0] == i0))
            h = m.candidates[c];
        }
        if (h >= 0) {
          if (!m.visible[h]) {
            m.visible[h] = 1;
            m.stack[top++] = h;
          }
          continue;
        }
        m.horizon[nh][0] = i0;
        m.horizon[nh][1] = i1;
        ++nh;
      }
    }
    int k = 0;  // compact the surviving faces
    for (int g = 0; g < nf; ++g) {
      if (m.visible[g]) continue;
      if (k != g) {
        m.F[k][0] = m.F[g][0], m.F[k][1] = m.F[g][1], m.F[k][2] = m.F[g][2];
        m.FN[k] = m.FN[g];
        m.FD[k] = m.FD[g];
      }
      ++k;
    }
    if (k + nh > kEpaMaxFaces) break;
    m.add(nv, p);
    for (int q = 0; q < nh; ++q) m.face(k + q, m.horizon[q][0], m.horizon[q][1], nv);
    ++nv;
    nf = k + nh;
    if (nf == 0) break;
  }
  if (best_d < 0.0) return {0.0, {0.0, 0.0, 1.0}, ga, gb};
  // barycentric coordinates of d n in the best face
  const Vec3 p = best_d * best_n;
  const Vec3 v0 = m.V[best[0]];
  const Vec3 e0 = m.V[best[1]] - v0, e1 = m.V[best[2]] - v0, e2 = p - v0;
  const double d00 = dot(e0, e0), d01 = dot(e0, e1), d11 = dot(e1, e1), d20 = dot(e2, e0), d21 = dot(e2, e1);
  const double den = d00 * d11 - d01 * d01;
  double lv = 1.0 / 3.0, lw = 1.0 / 3.0;
  if (den > 0.0) {
    lv = (d11 * d20 - d01 * d21) / den;
    lw = (d00 * d21 - d01 * d20) / den;
  }
  const double lu = 1.0 - lv - lw;
  const Vec3 qa = (lu * m.VA[best[0]] + lv * m.VA[best[1]]) + lw * m.VA[best[2]];
  const Vec3 qb = (lu * m.VB[best[0]] + lv * m.VB[best[1]]) + lw * m.VB[best[2]];
  return {best_d, best_n, qa, qb};
}

}  // namespace fieldplan
