// An axis-aligned box: the bounds tree nodes and meshes share.
#pragma once

#include "util/math.hpp"

namespace fieldplan {

struct Aabb {
  Vec3 lo, hi;
};

}  // namespace fieldplan
