#include "collision/sphere_cover.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fieldplan {
namespace {

// Spheres covering the hull of vertices v (body frame) cut across unit axis u into slabs; the
// radii exclude the core radius.
void cover_hull(const std::vector<Vec3>& v, Vec3 u, int slabs, std::vector<Vec3>& centre,
                std::vector<double>& radius) {
  const size_t V = v.size();
  std::vector<double> s(V);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  double lo = kInf, hi = -kInf;
  for (size_t i = 0; i < V; ++i) {
    s[i] = dot(v[i], u);
    lo = std::min(lo, s[i]);
    hi = std::max(hi, s[i]);
  }
  std::vector<Vec3> cand;
  for (int k = 0; k < slabs; ++k) {
    const double s0 = k == 0 ? -kInf : lo + (hi - lo) * k / slabs;
    const double s1 = k == slabs - 1 ? kInf : lo + (hi - lo) * (k + 1) / slabs;
    cand.clear();
    for (size_t i = 0; i < V; ++i)
      if (s[i] >= s0 && s[i] <= s1) cand.push_back(v[i]);
    for (double plane : {s0, s1}) {  // where segments between vertices on either side cross it
      if (!std::isfinite(plane)) continue;
      for (size_t i = 0; i < V; ++i) {
        if (!(s[i] < plane)) continue;
        for (size_t j = 0; j < V; ++j) {
          if (!(s[j] > plane)) continue;
          const double t = (plane - s[i]) / (s[j] - s[i]);
          cand.push_back(v[i] + t * (v[j] - v[i]));
        }
      }
    }
    if (cand.empty()) continue;
    Vec3 a = cand[0], b = cand[0];  // the centre: the middle of the candidates' bounds
    for (const Vec3& p : cand) {
      a = {std::min(a.x, p.x), std::min(a.y, p.y), std::min(a.z, p.z)};
      b = {std::max(b.x, p.x), std::max(b.y, p.y), std::max(b.z, p.z)};
    }
    const Vec3 c = 0.5 * (a + b);
    double r2 = 0.0;
    for (const Vec3& p : cand) r2 = std::max(r2, norm2(p - c));
    centre.push_back(c);
    radius.push_back(std::sqrt(r2));
  }
}

}  // namespace

SphereCovers build_sphere_covers(const BodySet& set) {
  SphereCovers out;
  out.begin.push_back(0);
  std::vector<Vec3> v, centre;
  std::vector<double> radius;
  for (const Body& body : set.bodies) {
    centre.clear();
    radius.clear();
    const Element* e = body.elem_end - body.elem_begin == 1 ? &set.elements[body.elem_begin] : nullptr;
    const bool hull = e && e->kind == kPoints && e->radius_add == 0.0 && e->vert_end - e->vert_begin >= 4;
    if (hull) {
      v.assign(set.vertices.begin() + e->vert_begin, set.vertices.begin() + e->vert_end);
      for (Vec3& p : v) p = e->T.apply(p);  // point sets are in the body frame already (identity)
      // the box's longest axis; twice as many slabs as it is longer than the next one, up to the cap
      const double h[3] = {body.box.half.x, body.box.half.y, body.box.half.z};
      int a0 = 0;
      for (int k = 1; k < 3; ++k)
        if (h[k] > h[a0]) a0 = k;
      const double mid = std::max({a0 == 0 ? 0.0 : h[0], a0 == 1 ? 0.0 : h[1], a0 == 2 ? 0.0 : h[2]});
      const int slabs = std::clamp(static_cast<int>(std::lround(2.0 * h[a0] / std::max(mid, 1e-12))), 1, kMaxCoverSpheres);
      const Vec3 u = {body.box.R[a0], body.box.R[3 + a0], body.box.R[6 + a0]};
      cover_hull(v, u, slabs, centre, radius);
    }
    if (centre.empty()) {  // the bounding sphere (core radius included)
      centre.push_back(body.centre);
      radius.push_back(body.radius - body.core_radius);
    }
    for (size_t k = 0; k < centre.size(); ++k) {
      out.centre.push_back(centre[k]);
      // the core radius, and an allowance for rounding in the candidates and in the tests
      const double r = radius[k] + body.core_radius;
      out.radius.push_back(r + 1e-9 + 1e-9 * r);
    }
    out.begin.push_back(static_cast<int32_t>(out.centre.size()));
  }
  return out;
}

}  // namespace fieldplan
