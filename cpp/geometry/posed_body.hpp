// A body of a BodySet at a world pose, and a simplex of points of the difference of two.
#pragma once

#include "geometry/convex.hpp"

namespace fieldplan {

// One posed body: the set holding it, its index there, its world pose and an id unique among the
// bodies queried together, which names its pairs for warm starts (-1: none; see warm_start.hpp).
struct PosedBody {
  const BodySet* set;
  int index;
  const Pose* pose;
  int id = -1;
  Vec3 support(Vec3 d) const { return set->support(index, *pose, d); }
  Vec3 centre() const { return set->world_centre(index, *pose); }
  double core_radius() const { return set->bodies[index].core_radius; }
};

// Up to four points w = a - b of the Minkowski difference C = A - B, with their A and B points.
struct Simplex {
  Vec3 w[4], a[4], b[4];
  double lambda[4] = {0, 0, 0, 0};  // barycentric weights of the closest point (see gjk.hpp)
  int n = 0;
};

}  // namespace fieldplan
