// A triangle mesh with a bounding-volume hierarchy over its triangles, in its own frame.
//
// The hierarchy is built once and never changes: a mesh obstacle that moves is posed, not
// rebuilt (the queries bring the other body into the mesh's frame). Faces are stored in the
// hierarchy's leaf order, so the tree needs no index array of its own: its memory is its nodes
// (56 bytes per node, about one node per two triangles). A closed (watertight) mesh may be a
// solid: then a point is inside it when a ray from it crosses the surface an odd number of times.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "geometry/aabb.hpp"
#include "util/math.hpp"

namespace fieldplan {

// Triangles per leaf of a mesh's hierarchy.
constexpr int kMeshLeaf = 4;
// Entries of a descent's stack: depth first keeps one pending sibling per level, far beyond any depth.
constexpr int kMeshStack = 128;

// One node: its box and either two children (count == 0: nodes first and first + 1) or the
// triangles faces[first, first + count).
struct MeshNode {
  Aabb box;
  int32_t first = 0, count = 0;
};

class TriangleMesh {
 public:
  // vertices (V, 3) [m] and faces (F, 3) of vertex indices, F >= 1; `solid`: the inside counts
  // (meant for closed meshes). Throws std::invalid_argument on an index out of range or a
  // non-finite vertex.
  TriangleMesh(std::vector<Vec3> vertices, std::vector<std::array<int32_t, 3>> faces, bool solid);

  const std::vector<Vec3>& vertices() const { return vertices_; }
  // Faces in the hierarchy's leaf order (a permutation of the given ones).
  const std::vector<std::array<int32_t, 3>>& faces() const { return faces_; }
  const std::vector<MeshNode>& nodes() const { return nodes_; }
  bool solid() const { return solid_; }
  const Aabb& bounds() const { return nodes_[0].box; }

  // Bytes of the hierarchy (nodes) and of the mesh's own arrays (vertices, faces).
  size_t hierarchy_bytes() const { return nodes_.capacity() * sizeof(MeshNode); }
  size_t mesh_bytes() const {
    return vertices_.capacity() * sizeof(Vec3) + faces_.capacity() * sizeof(std::array<int32_t, 3>);
  }

  // Corners of triangle f (leaf order).
  void triangle(int f, Vec3& a, Vec3& b, Vec3& c) const {
    const std::array<int32_t, 3>& t = faces_[static_cast<size_t>(f)];
    a = vertices_[static_cast<size_t>(t[0])], b = vertices_[static_cast<size_t>(t[1])], c = vertices_[static_cast<size_t>(t[2])];
  }

  // Depth first over the nodes whose box `enter(box)` accepts, leaf(f, a, b, c) on each triangle
  // under them (its index in leaf order and corners); a leaf returning true ends the walk, and
  // then visit returns true.
  template <class Enter, class Leaf>
  bool visit(Enter enter, Leaf leaf) const {
    int32_t stack[kMeshStack];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
      const MeshNode& n = nodes_[static_cast<size_t>(stack[--sp])];
      if (!enter(n.box)) continue;
      if (n.count == 0) {
        stack[sp++] = n.first;
        stack[sp++] = n.first + 1;
        continue;
      }
      for (int f = n.first; f < n.first + n.count; ++f) {
        Vec3 a, b, c;
        triangle(f, a, b, c);
        if (leaf(f, a, b, c)) return true;
      }
    }
    return false;
  }

  // Does a ray from p (mesh frame) cross the surface an odd number of times? Rays that graze an
  // edge or a vertex are cast again along other directions, so the answer is the parity of a
  // generic ray. Meaningful for closed meshes; points on the surface may go either way.
  bool contains(Vec3 p) const;

 private:
  void build();
  // Crossings of the ray p + t d (t > 0) with the surface; -1 when it grazes an edge or a vertex.
  int crossings(Vec3 p, Vec3 d) const;

  std::vector<Vec3> vertices_;
  std::vector<std::array<int32_t, 3>> faces_;
  std::vector<MeshNode> nodes_;
  bool solid_ = false;
};

}  // namespace fieldplan
