// Pair queries on two posed bodies, convex or triangle meshes: contact test and signed distance
// with witness points (see convex_distance.hpp and mesh_distance.hpp for each kind).
#pragma once

#include <utility>

#include "geometry/convex_distance.hpp"
#include "geometry/mesh_distance.hpp"

namespace fieldplan {

// Is the body a triangle mesh?
inline bool is_mesh(const PosedBody& b) { return b.set->bodies[b.index].mesh >= 0; }

// Is distance(A, B) <= margin + kContactTol? Of two meshes, A counts as its elements (a robot
// link's hull: a bound of its mesh).
inline bool intersect(const PosedBody& A, const PosedBody& B, double margin, PairScratch& m) {
  if (is_mesh(B)) return mesh_intersect(A, B, margin, m);
  if (is_mesh(A)) return mesh_intersect(B, A, margin, m);
  return convex_intersect(A, B, margin, m);
}

// Signed (or, unsigned: 0 on overlap) distance of A and B with witnesses (pa on A, pb on B); gives
// up with kAbove once proven above `cutoff` [m]; `loose` as convex_distance's (meshes: exact). Of
// two meshes, A counts as its elements.
inline DistanceResult distance(const PosedBody& A, const PosedBody& B, bool signed_distance, double cutoff,
                               PairScratch& m, LooseStop loose = {}) {
  if (is_mesh(B)) return mesh_distance(A, B, signed_distance, cutoff, m);  // A, even a mesh: as its elements
  if (is_mesh(A)) {
    DistanceResult r = mesh_distance(B, A, signed_distance, cutoff, m);
    std::swap(r.pa, r.pb);
    return r;
  }
  return convex_distance(A, B, signed_distance, cutoff, m, loose);
}

}  // namespace fieldplan
