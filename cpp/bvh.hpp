// A bounding-volume tree over static bodies (obstacles, point-cloud spheres).
//
// Nodes are in heap order (children of node i: 2i + 1, 2i + 2); the items under
// node i are item[first[i] .. last[i]); a node of at most kTreeLeaf items is a
// leaf. Every node of more items is split at the median of its items' centres
// along their widest axis. Boxes bound the items' bounding spheres.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <numeric>
#include <vector>

#include "bounds.hpp"

namespace fieldplan {

constexpr int kTreeLeaf = 8;
// Entries of a descent's stack: depth first keeps at most one pending sibling per level.
constexpr int kTreeStack = 128;

class ObstacleTree {
 public:
  std::vector<Aabb> box;              // per node (empty slot: lo = +inf, hi = -inf)
  std::vector<int32_t> first, last;   // per node
  std::vector<int32_t> item;          // body of each item position
  std::vector<int32_t> position;      // item position of each body

  bool empty() const { return box.empty(); }
  bool is_leaf(int i) const { return last[i] - first[i] <= kTreeLeaf; }

  void build(const std::vector<Vec3>& centre, const std::vector<double>& radius) {
    const int S = static_cast<int>(centre.size());
    item.resize(S);
    std::iota(item.begin(), item.end(), 0);
    box.clear(), first.clear(), last.clear();
    if (S == 0) return;
    struct Range {
      int id, begin, end;
    };
    std::vector<Range> level = {{0, 0, S}}, next;
    std::vector<Range> all;
    while (!level.empty()) {
      next.clear();
      for (const Range& r : level) {
        all.push_back(r);
        if (r.end - r.begin <= kTreeLeaf) continue;
        Vec3 lo = centre[item[r.begin]], hi = lo;
        for (int k = r.begin; k < r.end; ++k) {
          const Vec3 c = centre[item[k]];
          lo = {std::min(lo.x, c.x), std::min(lo.y, c.y), std::min(lo.z, c.z)};
          hi = {std::max(hi.x, c.x), std::max(hi.y, c.y), std::max(hi.z, c.z)};
        }
        const Vec3 ext = hi - lo;
        const int axis = (ext.x >= ext.y && ext.x >= ext.z) ? 0 : (ext.y >= ext.z ? 1 : 2);
        auto key = [&](int32_t b) { return axis == 0 ? centre[b].x : axis == 1 ? centre[b].y : centre[b].z; };
        std::stable_sort(item.begin() + r.begin, item.begin() + r.end,
                         [&](int32_t a, int32_t b) { return key(a) < key(b); });
        const int mid = (r.begin + r.end) / 2;
        next.push_back({2 * r.id + 1, r.begin, mid});
        next.push_back({2 * r.id + 2, mid, r.end});
      }
      level.swap(next);
    }
    int n_nodes = 0;
    for (const Range& r : all) n_nodes = std::max(n_nodes, r.id + 1);
    constexpr double kInf = std::numeric_limits<double>::infinity();
    box.assign(n_nodes, Aabb{{kInf, kInf, kInf}, {-kInf, -kInf, -kInf}});
    first.assign(n_nodes, 0);
    last.assign(n_nodes, 0);
    for (const Range& r : all) first[r.id] = r.begin, last[r.id] = r.end;
    position.assign(S, 0);
    for (int k = 0; k < S; ++k) position[item[k]] = k;
    for (int i = n_nodes - 1; i >= 0; --i) fit(i, centre, radius);
  }

  // Moves of the bodies' spheres: the boxes of the leaves holding them and of their ancestors.
  void refit(const std::vector<int32_t>& bodies, const std::vector<Vec3>& centre, const std::vector<double>& radius) {
    for (int32_t b : bodies) {
      const int p = position[b];
      int i = 0;
      while (!is_leaf(i)) i = p < (first[i] + last[i]) / 2 ? 2 * i + 1 : 2 * i + 2;
      for (;;) {
        fit(i, centre, radius);
        if (i == 0) break;
        i = (i - 1) / 2;
      }
    }
  }

 private:
  // Box of node i from its items (a leaf) or its children.
  void fit(int i, const std::vector<Vec3>& centre, const std::vector<double>& radius) {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    if (last[i] <= first[i]) return;
    Aabb b{{kInf, kInf, kInf}, {-kInf, -kInf, -kInf}};
    auto grow = [&b](const Aabb& o) {
      b.lo = {std::min(b.lo.x, o.lo.x), std::min(b.lo.y, o.lo.y), std::min(b.lo.z, o.lo.z)};
      b.hi = {std::max(b.hi.x, o.hi.x), std::max(b.hi.y, o.hi.y), std::max(b.hi.z, o.hi.z)};
    };
    if (is_leaf(i)) {
      for (int k = first[i]; k < last[i]; ++k) grow(aabb_of_sphere(centre[item[k]], radius[item[k]]));
    } else {
      grow(box[2 * i + 1]);
      grow(box[2 * i + 2]);
    }
    box[i] = b;
  }
};

}  // namespace fieldplan
