// Sphere covers of robot bodies: a few spheres whose union contains the body, made once when the
// world is built and checked before the exact (GJK) tests.
//
// A body whose one element is a point set (a link's hull) is cut into k slabs across the longest
// axis of its box; the part of the hull inside a slab is a polytope whose vertices are hull
// vertices inside the slab or points where a hull edge crosses a slab plane, and every hull edge
// joins two hull vertices, so the sphere through the farthest of those candidates (every vertex
// pair straddling the plane is tried) contains that part. Any other body gets its bounding sphere.
// Radii add the body's core radius and a rounding allowance. So a cover sphere farther than d
// from something leaves the body farther than d from it too: a cover can prove pairs apart, never
// put them in contact.
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/convex.hpp"

namespace fieldplan {

// The covers of all bodies of a set: body b owns spheres [begin[b], begin[b + 1]), centres in the
// body frame [m].
struct SphereCovers {
  std::vector<int32_t> begin;
  std::vector<Vec3> centre;
  std::vector<double> radius;
  int count(int b) const { return begin[b + 1] - begin[b]; }
};

// At most kMaxCoverSpheres per body.
constexpr int kMaxCoverSpheres = 4;

SphereCovers build_sphere_covers(const BodySet& bodies);

}  // namespace fieldplan
