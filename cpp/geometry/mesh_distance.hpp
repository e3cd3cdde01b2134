// Pair queries of a convex body and a triangle mesh (a body with BodySet::mesh_of != nullptr).
//
// The mesh's hierarchy is descended with the convex body's box brought into the mesh's frame;
// each triangle a box test cannot rule out is a convex body of three points (GJK, and EPA for
// overlap). The surface distance is the least over the triangles (negative: the deepest
// penetration of one triangle). A solid mesh adds its inside: a body touching no triangle with a
// point inside the mesh lies wholly inside, so it collides, and its signed distance is minus its
// distance to the surface (its witnesses the closest points, on the body and on the surface).
#pragma once

#include "geometry/convex_distance.hpp"

namespace fieldplan {

// Is distance(A, M) <= margin + kContactTol? A convex, M a mesh body.
bool mesh_intersect(const PosedBody& A, const PosedBody& M, double margin, PairScratch& m);

// Signed (or, unsigned: 0 on overlap) distance of convex A and mesh body M, as convex_distance:
// kAbove once it is proven above `cutoff` [m]. Distances are exact (no loose stop).
DistanceResult mesh_distance(const PosedBody& A, const PosedBody& M, bool signed_distance, double cutoff, PairScratch& m);

}  // namespace fieldplan
