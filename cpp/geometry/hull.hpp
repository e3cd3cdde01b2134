// The convex hull of a 3-D point set by quickhull (Barber, Dobkin & Huhdanpaa 1996). A point
// within the tolerance of a face counts as on it (not a vertex). Each hull is checked before it is
// returned: a closed surface, every input point within the tolerance below every face. Near
// coplanar points can defeat the construction; it is then made again with a larger tolerance, and
// reported as failed past a last one (the caller then uses another method).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "util/math.hpp"

namespace fieldplan {

enum class HullStatus : int32_t { kSolid = 0, kFlat = 1, kFailed = 2 };

struct Hull3 {
  HullStatus status = HullStatus::kFailed;  // kFlat: the points span less than 3-D within the tolerance
  std::vector<int32_t> vertices;            // input indices of the hull's vertices, ascending
  std::vector<std::array<int32_t, 3>> triangles;  // input indices, counter-clockwise from outside
  double tolerance = 0.0;                   // [m] the one the returned hull holds the points to
};

// `tolerance` [m] > 0 is the first one tried; at most `max_tolerance` is accepted.
Hull3 convex_hull(const std::vector<Vec3>& points, double tolerance, double max_tolerance);

}  // namespace fieldplan
