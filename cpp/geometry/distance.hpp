// Pair queries on two posed bodies, convex or triangle meshes: contact test and signed distance
// with witness points (see convex_distance.hpp and mesh_distance.hpp for each kind).
#pragma once

#include <algorithm>
#include <limits>
#include <utility>

#include "geometry/convex_distance.hpp"
#include "geometry/mesh_distance.hpp"

namespace fieldplan {

// Is the body a triangle mesh?
inline bool is_mesh(const PosedBody& b) { return b.set->bodies[b.index].mesh >= 0; }

// Does the body consist of convex pieces (BodySet::pieces_of)?
inline bool has_pieces(const PosedBody& b) { return b.set->bodies[b.index].pieces >= 0; }

// Is distance(A, B) <= margin + kContactTol? Meshes count as their triangles, two meshes too; a
// body of pieces as their union.
inline bool intersect(const PosedBody& A, const PosedBody& B, double margin, PairScratch& m) {
  if (has_pieces(A) || has_pieces(B)) {
    const bool split_a = has_pieces(A);
    const PosedBody& W = split_a ? A : B;
    const BodySet& P = W.set->pieces_of(W.index);
    for (int p = 0; p < P.size(); ++p) {
      const PosedBody piece{&P, p, W.pose, -1};
      if (split_a ? intersect(piece, B, margin, m) : intersect(A, piece, margin, m)) return true;
    }
    return false;
  }
  if (is_mesh(B)) return is_mesh(A) ? mesh_mesh_intersect(A, B, margin, m) : mesh_intersect(A, B, margin, m);
  if (is_mesh(A)) return mesh_intersect(B, A, margin, m);
  return convex_intersect(A, B, margin, m);
}

// Signed (or, unsigned: 0 on overlap) distance of A and B with witnesses (pa on A, pb on B); gives
// up with kAbove once proven above `cutoff` [m]; `loose` as convex_distance's (meshes and pieces:
// exact). A body of pieces: the least over its pieces (overlapping: the deepest piece's depth), the
// witness on the piece that gives it.
inline DistanceResult distance(const PosedBody& A, const PosedBody& B, bool signed_distance, double cutoff,
                               PairScratch& m, LooseStop loose = {}) {
  if (has_pieces(A) || has_pieces(B)) {
    const bool split_a = has_pieces(A);
    const PosedBody& W = split_a ? A : B;
    const BodySet& P = W.set->pieces_of(W.index);
    DistanceResult best{DistanceStatus::kAbove, std::numeric_limits<double>::infinity(), {}, {}};
    for (int p = 0; p < P.size(); ++p) {
      const PosedBody piece{&P, p, W.pose, -1};
      const double lim = best.status == DistanceStatus::kAbove ? cutoff : std::min(cutoff, best.distance);
      const DistanceResult r = split_a ? distance(piece, B, signed_distance, lim, m) : distance(A, piece, signed_distance, lim, m);
      if (r.status == DistanceStatus::kAbove) {
        if (best.status == DistanceStatus::kAbove) best.distance = std::min(best.distance, r.distance);
        continue;
      }
      if (best.status == DistanceStatus::kAbove || r.distance < best.distance) best = r;
      if (!signed_distance && r.status == DistanceStatus::kOverlap) break;
    }
    if (best.status == DistanceStatus::kAbove) best.distance = best.lower = std::max(best.distance, cutoff);
    return best;
  }
  if (is_mesh(B)) {
    if (is_mesh(A)) return mesh_mesh_distance(A, B, signed_distance, cutoff, m);
    return mesh_distance(A, B, signed_distance, cutoff, m);
  }
  if (is_mesh(A)) {
    DistanceResult r = mesh_distance(B, A, signed_distance, cutoff, m);
    std::swap(r.pa, r.pb);
    return r;
  }
  return convex_distance(A, B, signed_distance, cutoff, m, loose);
}

}  // namespace fieldplan
