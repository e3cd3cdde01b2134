// Pair queries of a convex body and a triangle mesh (a body with BodySet::mesh_of != nullptr), and
// of two triangle meshes.
//
// The mesh's hierarchy is descended with the convex body's box brought into the mesh's frame;
// each triangle a box test cannot rule out is a convex body of three points (GJK, and EPA for
// overlap). The surface distance is the least over the triangles (negative: the deepest
// penetration of one triangle). A solid mesh adds its inside: a body touching no triangle with a
// point inside the mesh lies wholly inside, so it collides, and its signed distance is minus its
// distance to the surface (its witnesses the closest points, on the body and on the surface).
//
// Two meshes: both hierarchies are descended together (node boxes compared in the first mesh's
// frame on their 15 separating axes), each triangle pair a box test cannot rule out a pair of
// three-point convex bodies. The solid rule holds for each side: once no triangles touch, a mesh
// with a point inside the other, solid, one lies wholly inside it.
#pragma once

#include "geometry/convex_distance.hpp"

namespace fieldplan {

// Is distance(A, M) <= margin + kContactTol? A convex, M a mesh body.
bool mesh_intersect(const PosedBody& A, const PosedBody& M, double margin, PairScratch& m);

// Signed (or, unsigned: 0 on overlap) distance of convex A and mesh body M, as convex_distance:
// kAbove once it is proven above `cutoff` [m]. Distances are exact (no loose stop).
DistanceResult mesh_distance(const PosedBody& A, const PosedBody& M, bool signed_distance, double cutoff, PairScratch& m);

// Is distance(A, B) <= margin + kContactTol? A and B both mesh bodies, each as its triangles.
bool mesh_mesh_intersect(const PosedBody& A, const PosedBody& B, double margin, PairScratch& m);

// Signed (or unsigned) distance of mesh bodies A and B, each as its triangles, as mesh_distance:
// negative for penetrating triangles (the deepest pair) or, one wholly inside the other solid one,
// minus the distance between their surfaces.
DistanceResult mesh_mesh_distance(const PosedBody& A, const PosedBody& B, bool signed_distance, double cutoff,
                                  PairScratch& m);

}  // namespace fieldplan
