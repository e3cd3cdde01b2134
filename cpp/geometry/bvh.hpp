// A bounding-volume tree over static bodies (obstacles, point-cloud spheres).
//
// Nodes are in heap order (children of node i: 2i + 1, 2i + 2); the items under
// node i are item[first[i] .. last[i]); a node of at most kTreeLeaf items is a
// leaf. Every node of more items is split into halves: at the median of its
// items' centres along their widest axis, or, in large sets, into halves of the
// items' order along a Z-order curve through their centres. Boxes bound the
// items' bounding spheres.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <numeric>
#include <vector>

#include "geometry/bounds.hpp"

namespace fieldplan {

constexpr int kTreeLeaf = 8;
// Sets of up to this many bodies are split at medians, larger ones along a Z-order curve.
constexpr int kMedianSplitsUpTo = 1024;
// Entries of a descent's stack: depth first keeps at most one pending sibling per level.
constexpr int kTreeStack = 128;

class ObstacleTree {
 public:
  std::vector<Aabb> box;              // per node (empty slot: lo = +inf, hi = -inf)
  std::vector<double> speed;          // per node: the largest speed bound [m/s] of its items
  std::vector<int32_t> first, last;   // per node
  std::vector<int32_t> item;          // body of each item position
  std::vector<int32_t> position;      // item position of each body

  bool empty() const { return box.empty(); }
  bool is_leaf(int i) const { return last[i] - first[i] <= kTreeLeaf; }

  // Over bodies with bounding spheres (centre, radius) and speed bounds `item_speed`.
  void build(const std::vector<Vec3>& centre, const std::vector<double>& radius, const std::vector<double>& item_speed) {
    const int S = static_cast<int>(centre.size());
    box.clear(), speed.clear(), first.clear(), last.clear();
    item.resize(S);
    if (S == 0) return;
    // Median splits along the widest axis make the better tree, Z-order halves the faster build
    // (linear instead of S log S): a large set is mostly a point cloud, replaced at every tick.
    const bool z_order = S > kMedianSplitsUpTo;
    std::iota(item.begin(), item.end(), 0);
    if (z_order) order_along_z_curve(centre);
    std::vector<Range>& all = ranges_;  // kept: a cloud is rebuilt every tick
    all.assign(1, {0, 0, S});
    for (size_t k = 0; k < all.size(); ++k) {  // breadth first: `all` grows behind k
      const Range r = all[k];
      if (r.end - r.begin <= kTreeLeaf) continue;
      const int mid = (r.begin + r.end) / 2;
      if (!z_order) median_split(r.begin, mid, r.end, centre);
      all.push_back({2 * r.id + 1, r.begin, mid});
      all.push_back({2 * r.id + 2, mid, r.end});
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
    speed.assign(n_nodes, 0.0);
    for (int i = n_nodes - 1; i >= 0; --i) {
      fit(i, centre, radius);
      if (last[i] <= first[i]) continue;
      if (is_leaf(i)) {
        for (int k = first[i]; k < last[i]; ++k) speed[i] = std::max(speed[i], item_speed[item[k]]);
      } else {
        speed[i] = std::max(speed[2 * i + 1], speed[2 * i + 2]);
      }
    }
  }

  // Moves of the spheres of bodies [begin, end): the boxes of the leaves holding them and of their
  // ancestors.
  void refit(int begin, int end, const std::vector<Vec3>& centre, const std::vector<double>& radius) {
    for (int b = begin; b < end; ++b) {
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
  // Items [begin, end) reordered so that [begin, mid) hold the smaller centres along their widest
  // axis (ties by body index) and [mid, end) the others.
  void median_split(int begin, int mid, int end, const std::vector<Vec3>& centre) {
    const Aabb bounds = centre_bounds(begin, end, centre);
    const Vec3 ext = bounds.hi - bounds.lo;
    const int axis = (ext.x >= ext.y && ext.x >= ext.z) ? 0 : (ext.y >= ext.z ? 1 : 2);
    auto key = [&](int32_t b) { return axis == 0 ? centre[b].x : axis == 1 ? centre[b].y : centre[b].z; };
    std::nth_element(item.begin() + begin, item.begin() + mid, item.begin() + end,
                     [&](int32_t a, int32_t b) { return key(a) < key(b) || (key(a) == key(b) && a < b); });
  }

  // Bounds of the centres of items [begin, end).
  Aabb centre_bounds(int begin, int end, const std::vector<Vec3>& centre) const {
    Vec3 lo = centre[item[begin]], hi = lo;
    for (int k = begin; k < end; ++k) {
      const Vec3 c = centre[item[k]];
      lo = {std::min(lo.x, c.x), std::min(lo.y, c.y), std::min(lo.z, c.z)};
      hi = {std::max(hi.x, c.x), std::max(hi.y, c.y), std::max(hi.z, c.z)};
    }
    return {lo, hi};
  }

  // Items (in body order) reordered along a Morton (Z-order) curve over the centres' bounding
  // box, kCellBits per axis; equal cells keep body order. Halving a run of this order halves a
  // compact region of space, so the tree needs no sort per node: radix sort, linear in S.
  void order_along_z_curve(const std::vector<Vec3>& centre) {
    // 256 cells along the widest extent: a leaf's few bodies rarely share a cell, and the code
    // sorts in two passes of 12 bits whose counters stay in the L1 cache.
    constexpr int kCellBits = 8, kDigitBits = 12, kDigits = 1 << kDigitBits;
    constexpr uint32_t kLastCell = (1u << kCellBits) - 1;
    const size_t S = centre.size();
    const Aabb bounds = centre_bounds(0, static_cast<int>(S), centre);
    const Vec3 lo = bounds.lo, ext = bounds.hi - bounds.lo;
    const double per_cell = (kLastCell + 1.0) / std::max({ext.x, ext.y, ext.z, 1e-300});
    auto cell = [&](double v, double v0) {  // cubic cells over the widest extent
      return static_cast<uint32_t>(std::min(double{kLastCell}, std::max(0.0, (v - v0) * per_cell)));
    };
    auto spread = [](uint32_t v) {  // bit i to bit 3i (i < 8)
      v = (v | (v << 8)) & 0x0000F00Fu;
      v = (v | (v << 4)) & 0x000C30C3u;
      return (v | (v << 2)) & 0x00249249u;
    };
    std::vector<uint32_t>& code = code_, &code_tmp = code_tmp_;  // kept: a cloud is rebuilt every tick
    std::vector<int32_t>& tmp = item_tmp_;
    code.resize(S), code_tmp.resize(S), tmp.resize(S);
    for (size_t k = 0; k < S; ++k) {
      const Vec3& c = centre[k];
      code[k] = spread(cell(c.x, lo.x)) << 2 | spread(cell(c.y, lo.y)) << 1 | spread(cell(c.z, lo.z));
    }
    static_assert(2 * kDigitBits >= 3 * kCellBits, "two digits hold the code");
    std::vector<int32_t>& count = count_;
    for (int shift = 0; shift < 2 * kDigitBits; shift += kDigitBits) {  // stable LSD radix sort
      count.assign(kDigits + 1, 0);
      for (size_t k = 0; k < S; ++k) ++count[((code[k] >> shift) & (kDigits - 1)) + 1];
      for (int d = 0; d < kDigits; ++d) count[d + 1] += count[d];
      for (size_t k = 0; k < S; ++k) {
        const int32_t at = count[(code[k] >> shift) & (kDigits - 1)]++;
        tmp[at] = item[k];
        code_tmp[at] = code[k];
      }
      item.swap(tmp);
      code.swap(code_tmp);
    }
  }

  struct Range {
    int id, begin, end;
  };
  std::vector<Range> ranges_;              // build scratch: every node's item range
  std::vector<uint32_t> code_, code_tmp_;  // Z-order build scratch
  std::vector<int32_t> item_tmp_, count_;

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
