#include "geometry/triangle_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Aabb empty_box() { return {{kInf, kInf, kInf}, {-kInf, -kInf, -kInf}}; }

void grow(Aabb& b, Vec3 p) {
  b.lo = {std::min(b.lo.x, p.x), std::min(b.lo.y, p.y), std::min(b.lo.z, p.z)};
  b.hi = {std::max(b.hi.x, p.x), std::max(b.hi.y, p.y), std::max(b.hi.z, p.z)};
}

void grow(Aabb& b, const Aabb& o) {
  grow(b, o.lo);
  grow(b, o.hi);
}

// Does the ray p + t d (t >= 0, inv = 1 / d componentwise) meet box b?
bool ray_meets(const Aabb& b, Vec3 p, Vec3 inv) {
  double t0 = 0.0, t1 = kInf;
  const double lo[3] = {b.lo.x, b.lo.y, b.lo.z}, hi[3] = {b.hi.x, b.hi.y, b.hi.z};
  const double o[3] = {p.x, p.y, p.z}, iv[3] = {inv.x, inv.y, inv.z};
  for (int k = 0; k < 3; ++k) {
    double a = (lo[k] - o[k]) * iv[k], c = (hi[k] - o[k]) * iv[k];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
  }
  return t0 <= t1 * (1.0 + 1e-12) + 1e-12;  // a little slack: a graze is found at the triangle
}

}  // namespace

TriangleMesh::TriangleMesh(std::vector<Vec3> vertices, std::vector<std::array<int32_t, 3>> faces, bool solid)
    : vertices_(std::move(vertices)), faces_(std::move(faces)), solid_(solid) {
  if (faces_.empty()) throw std::invalid_argument("a triangle mesh needs at least one face");
  const int64_t V = static_cast<int64_t>(vertices_.size());
  for (size_t v = 0; v < vertices_.size(); ++v) {
    const Vec3 p = vertices_[v];
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)))
      throw std::invalid_argument("vertex " + std::to_string(v) + " is not finite");
  }
  for (size_t f = 0; f < faces_.size(); ++f)
    for (int32_t i : faces_[f])
      if (i < 0 || i >= V) throw std::invalid_argument("face " + std::to_string(f) + " names vertex " + std::to_string(i) +
                                                       " of " + std::to_string(V));
  build();
}

namespace {

// Spreads the low 21 bits of x to every third bit (a Morton code's one axis).
uint64_t spread_bits(uint64_t x) {
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}

}  // namespace

void TriangleMesh::build() {
  const int F = static_cast<int>(faces_.size());
  std::vector<Aabb> tri_box(F);
  Aabb cb = empty_box();  // of the centroids
  for (int f = 0; f < F; ++f) {
    Vec3 a, b, c;
    triangle(f, a, b, c);
    Aabb box = empty_box();
    grow(box, a), grow(box, b), grow(box, c);
    tri_box[f] = box;
    grow(cb, 0.5 * (box.lo + box.hi));
  }
  // Triangles in the order of a Z-order (Morton) curve through their box centres, 21 bits per
  // axis: halving a run of that order halves a compact region of space, so the tree needs one
  // sort instead of one partition per node (a 100k-triangle mesh builds in milliseconds).
  const Vec3 ext = cb.hi - cb.lo;
  const double per_cell = 2097151.0 / std::max({ext.x, ext.y, ext.z, 1e-300});
  auto cell = [&](double v, double v0) { return static_cast<uint64_t>(std::min(2097151.0, std::max(0.0, (v - v0) * per_cell))); };
  std::vector<std::pair<uint64_t, int32_t>> keyed(F);
  for (int f = 0; f < F; ++f) {
    const Vec3 c = 0.5 * (tri_box[f].lo + tri_box[f].hi);
    keyed[f] = {spread_bits(cell(c.x, cb.lo.x)) | spread_bits(cell(c.y, cb.lo.y)) << 1 | spread_bits(cell(c.z, cb.lo.z)) << 2, f};
  }
  std::sort(keyed.begin(), keyed.end());
  // Ranges are halved breadth first at a multiple of kMeshLeaf (full leaves: about F / 2 nodes);
  // children are made after their parent, so a backward pass fits every box.
  nodes_.clear();
  nodes_.reserve(static_cast<size_t>(2 * ((F + kMeshLeaf - 1) / kMeshLeaf)));
  nodes_.push_back({empty_box(), 0, F});
  for (size_t i = 0; i < nodes_.size(); ++i) {
    const int begin = nodes_[i].first, n = nodes_[i].count;
    if (n <= kMeshLeaf) continue;
    const int leaves = (n + kMeshLeaf - 1) / kMeshLeaf;
    const int mid = begin + (leaves / 2) * kMeshLeaf;
    const int32_t child = static_cast<int32_t>(nodes_.size());
    nodes_[i].first = child;
    nodes_[i].count = 0;
    nodes_.push_back({empty_box(), begin, mid - begin});
    nodes_.push_back({empty_box(), mid, begin + n - mid});
  }
  for (size_t i = nodes_.size(); i-- > 0;) {
    MeshNode& nd = nodes_[i];
    nd.box = empty_box();
    if (nd.count > 0) {
      for (int k = nd.first; k < nd.first + nd.count; ++k) grow(nd.box, tri_box[keyed[k].second]);
    } else {
      grow(nd.box, nodes_[nd.first].box);
      grow(nd.box, nodes_[nd.first + 1].box);
    }
  }
  std::vector<std::array<int32_t, 3>> sorted(F);
  for (int k = 0; k < F; ++k) sorted[k] = faces_[keyed[k].second];
  faces_.swap(sorted);
}

int TriangleMesh::crossings(Vec3 p, Vec3 d) const {
  const Vec3 inv = {1.0 / d.x, 1.0 / d.y, 1.0 / d.z};
  int count = 0;
  const bool grazed = visit([&](const Aabb& box) { return ray_meets(box, p, inv); },
                            [&](int, Vec3 a, Vec3 b, Vec3 c) {
    // Moller-Trumbore, with a tolerance that calls near-edge and near-plane hits grazes.
    const Vec3 e1 = b - a, e2 = c - a;
    const Vec3 h = cross(d, e2);
    const double det = dot(e1, h);
    const double scale = norm(e1) * norm(e2);
    if (!(scale > 0.0)) return false;  // a degenerate triangle has no area to cross
    const Vec3 s = p - a;
    if (std::fabs(det) <= 1e-12 * scale) {  // the ray runs parallel to the plane: a graze in it
      const Vec3 nrm = cross(e1, e2);
      return std::fabs(dot(s, nrm)) <= 1e-12 * scale * (norm(s) + 1.0);
    }
    const double u = dot(s, h) / det;
    const Vec3 qv = cross(s, e1);
    const double v = dot(d, qv) / det;
    const double t = dot(e2, qv) / det;
    constexpr double eps = 1e-9;
    if (u < -eps || v < -eps || u + v > 1.0 + eps || t < -eps) return false;
    if (u < eps || v < eps || u + v > 1.0 - eps || t < eps) return true;  // an edge, a vertex or p itself
    ++count;
    return false;
  });
  return grazed ? -1 : count;
}

bool TriangleMesh::contains(Vec3 p) const {
  const Aabb& b = bounds();
  if (p.x < b.lo.x || p.y < b.lo.y || p.z < b.lo.z || p.x > b.hi.x || p.y > b.hi.y || p.z > b.hi.z) return false;
  // Directions with no simple ratio between their components: a ray along one rarely meets an
  // edge of a mesh made on a grid.
  static const Vec3 kDirections[] = {
      {0.5773502691896258, 0.5773502691896257, 0.5773502691896259}, {0.2672612419124244, -0.5345224838248488, 0.8017837257372732},
      {-0.8728715609439696, 0.2182178902359924, 0.4364357804719848}, {0.1230914909793327, 0.9847319278346618, -0.1230914909793327},
      {-0.3015113445777636, -0.3015113445777636, -0.9045340337332909}, {0.7071067811865475, -0.0995037190209989, 0.7001400420140049},
  };
  // Each direction either way, the shortest way out of the bounds first: a short ray meets
  // fewer of the hierarchy's boxes (the parity is the same along every ray that does not graze).
  std::pair<double, Vec3> rays[12];
  int n = 0;
  for (const Vec3& d0 : kDirections)
    for (double sign : {1.0, -1.0}) {
      const Vec3 d = (sign / norm(d0)) * d0;
      const double dd[3] = {d.x, d.y, d.z}, pp[3] = {p.x, p.y, p.z}, lo[3] = {b.lo.x, b.lo.y, b.lo.z},
                   hi[3] = {b.hi.x, b.hi.y, b.hi.z};
      double t = kInf;
      for (int k = 0; k < 3; ++k)
        if (dd[k] != 0.0) t = std::min(t, ((dd[k] > 0.0 ? hi[k] : lo[k]) - pp[k]) / dd[k]);
      rays[n++] = {t, d};
    }
  for (int i = 1; i < n; ++i)  // insertion sort of 12 (std::sort here trips GCC 12's -Warray-bounds)
    for (int j = i; j > 0 && rays[j].first < rays[j - 1].first; --j) std::swap(rays[j], rays[j - 1]);
  for (int i = 0; i < n; ++i) {
    const int c = crossings(p, rays[i].second);
    if (c >= 0) return (c & 1) != 0;
  }
  // Every direction grazed: p lies on the surface (or on a fold of it). On counts as inside.
  return true;
}

}  // namespace fieldplan
