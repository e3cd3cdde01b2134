// Convex bodies and their support functions.
//
// A body is the convex hull of the union of its elements, each placed in the
// body frame by `T`. Primitives keep their exact support functions; point
// sets are stored as hull vertices (in the body frame) with their edge graph
// and, when large enough, a support table (see support_table.hpp). A body made
// only of spheres and capsules of one radius r is stored as its core (the hull
// of the centres and segments) plus `core_radius` = r. A body may instead be a triangle mesh
// (`mesh` >= 0, shared, never copied): an obstacle's has no elements, its bounds those of the mesh;
// a robot link's keeps its hull as its elements (see attach_mesh). The pair queries (distance.hpp)
// treat a mesh body as its triangles, against another mesh body too. A robot link's body may
// instead be a union of convex pieces (`pieces` >= 0, a set of its own, shared: a convex
// decomposition of a non-convex link); its elements hold the pieces (their hull, say) and serve as
// its bounds, and the pair queries take the least over the pieces (see attach_pieces).
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "util/math.hpp"
#include "geometry/support_table.hpp"
#include "geometry/triangle_mesh.hpp"

namespace fieldplan {

enum ElementKind : int32_t { kPoints = 0, kSphere = 1, kBox = 2, kCylinder = 3, kCapsule = 4 };

// Element flags, as reported to the caller.
enum ElementFlag : int32_t { kBruteForce = 1, kFlat = 2, kJoggled = 4 };

struct Element {
  int32_t kind = kPoints;
  int32_t flags = 0;
  Pose T;                                // body frame <- element frame (identity for point sets)
  double params[3] = {0.0, 0.0, 0.0};    // sphere (r), box (half sizes), cylinder/capsule (r, half length)
  double radius_add = 0.0;               // radius the support adds (spheres, capsules outside a core)
  int32_t vert_begin = 0, vert_end = 0;  // hull vertices [begin, end) of a point set
  int32_t table = -1;                    // full support-table row (hulls of more than kCompactMaxVertices)
  int32_t compact_table = -1;            // or two-byte row (smaller hulls); neither: scan the vertices
  bool tabled() const { return table >= 0 || compact_table >= 0; }
};

// An oriented box: axes are the columns of R (row-major), centre and half sizes along them.
struct OrientedBox {
  double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  Vec3 centre;
  Vec3 half;
};

struct Body {
  int32_t elem_begin = 0, elem_end = 0;
  Vec3 centre;               // bounding sphere, body frame [m]
  double radius = 0.0;       // encloses every element exactly
  double core_radius = 0.0;  // radius factored out of a body of equal-radius spheres/capsules
  OrientedBox box;           // body frame, encloses the body (radius included)
  int32_t lone_hull = -1;    // its element when the body is one point set with a support table
  int32_t mesh = -1;         // its triangle mesh in BodySet::meshes (-1: a convex body)
  int32_t pieces = -1;       // its convex pieces in BodySet::piece_sets (-1: none)
};

class BodySet {
 public:
  std::vector<Body> bodies;
  std::vector<Element> elements;
  std::vector<Vec3> vertices;
  // Hull edge graph over `vertices`, CSR, global indices; each vertex's list is padded to a multiple
  // of kNeighbourBlock by repeating its first neighbour, so climbs run whole blocks (a repeat never
  // beats the best) and their loops end where the predictor expects.
  std::vector<int32_t> adj_start, adj;
  static constexpr int kNeighbourBlock = 8;
  std::vector<int32_t> tables;           // full support-table rows, kDirections entries each
  std::vector<uint16_t> compact_tables;  // two-byte rows of the smaller hulls (compact_support_table)
  std::vector<std::shared_ptr<const TriangleMesh>> meshes;  // of the mesh bodies
  std::vector<std::shared_ptr<const BodySet>> piece_sets;   // of the bodies made of pieces

  // The triangle mesh of body b, nullptr for a convex body.
  const TriangleMesh* mesh_of(int b) const {
    const int32_t k = bodies[static_cast<size_t>(b)].mesh;
    return k < 0 ? nullptr : meshes[static_cast<size_t>(k)].get();
  }
  // The triangle mesh of body b, which must be a mesh body (mesh >= 0).
  const TriangleMesh& mesh(int b) const {
    return *meshes[static_cast<size_t>(bodies[static_cast<size_t>(b)].mesh)];
  }

  // The convex pieces of body b (one body each, in b's frame); b must have pieces (pieces >= 0).
  const BodySet& pieces_of(int b) const {
    return *piece_sets[static_cast<size_t>(bodies[static_cast<size_t>(b)].pieces)];
  }

  int size() const { return static_cast<int>(bodies.size()); }

  // No bodies; the storage is kept for the next fill.
  void clear() {
    bodies.clear(), elements.clear(), vertices.clear(), adj.clear(), tables.clear(), compact_tables.clear();
    meshes.clear(), piece_sets.clear();
    adj_start.assign(1, 0);
  }

  // Support point (body-frame direction) of a point-set element; `brute` scans every vertex.
  Vec3 points_support(const Element& e, Vec3 d, bool brute = false) const {
    const Vec3* v = vertices.data();
    if (brute || !e.tabled()) {
      int best = e.vert_begin;
      double bv = dot(v[best], d);
      for (int i = e.vert_begin + 1; i < e.vert_end; ++i) {
        const double val = dot(v[i], d);
        if (val > bv) {
          bv = val;
          best = i;
        }
      }
      return v[best];
    }
    return v[hull_support_vertex(e, d, -1)];
  }

  // Support vertex (global index) of tabled point-set element e in body-frame direction d: the
  // table's answer, or a hill climb over the edge graph from the table's start or, when it is
  // >= 0, from vertex `from` (a recent support, a few steps away). On a convex hull a vertex no
  // neighbour beats is the support.
  int hull_support_vertex(const Element& e, Vec3 d, int from) const {
    const Vec3* v = vertices.data();
    if (from < 0) {
      const size_t cell = static_cast<size_t>(direction_cell(d));
      const TableEntry t = e.compact_table >= 0
                               ? compact_entry(compact_tables[static_cast<size_t>(e.compact_table) * kDirections + cell])
                               : table_entry(tables[static_cast<size_t>(e.table) * kDirections + cell]);
      from = e.vert_begin + t.u;
      if (t.w == TableEntry::kUnique) return from;
      if (t.w != TableEntry::kClimb) {  // one of two candidates
        const int other = e.vert_begin + t.w;
        return dot(v[other], d) > dot(v[from], d) ? other : from;
      }
    }
    int cur = from;
    double bv = dot(v[cur], d);
    for (;;) {
      int next = -1;
      for (int j = adj_start[cur]; j < adj_start[cur + 1]; j += kNeighbourBlock) {
        for (int k = 0; k < kNeighbourBlock; ++k) {
          const int nb = adj[j + k];
          const double val = dot(v[nb], d);
          if (val > bv) {
            bv = val;
            next = nb;
          }
        }
      }
      if (next < 0) return cur;
      cur = next;
    }
  }

  // Support point of element e in its own frame (a core's radius excluded).
  Vec3 element_support(const Element& e, Vec3 d, bool brute = false) const {
    const double* p = e.params;
    switch (e.kind) {
      case kPoints:
        return points_support(e, d, brute);
      case kBox:
        return {d.x >= 0.0 ? p[0] : -p[0], d.y >= 0.0 ? p[1] : -p[1], d.z >= 0.0 ? p[2] : -p[2]};
      case kCylinder: {
        const double rn = std::sqrt(d.x * d.x + d.y * d.y);
        const double z = d.z >= 0.0 ? p[1] : -p[1];
        if (rn > 0.0) return {p[0] * d.x / rn, p[0] * d.y / rn, z};
        return {0.0, 0.0, z};
      }
      default: {  // sphere, capsule
        const double r = e.radius_add;
        const double z = e.kind == kCapsule ? (d.z >= 0.0 ? p[1] : -p[1]) : 0.0;
        if (r > 0.0) {
          const double n = norm(d);
          if (n > 0.0) return {r * d.x / n, r * d.y / n, z + r * d.z / n};
        }
        return {0.0, 0.0, z};
      }
    }
  }

  // World support point of body b's core at pose T in world direction d.
  Vec3 support(int b, const Pose& T, Vec3 d, bool brute = false) const {
    const Body& body = bodies[b];
    const Vec3 bd = T.rotate_inv(d);
    if (body.elem_end - body.elem_begin == 1) {
      const Element& e = elements[body.elem_begin];
      if (e.kind == kPoints) return T.apply(points_support(e, bd, brute));  // already in the body frame
      return T.apply(e.T.apply(element_support(e, e.T.rotate_inv(bd), brute)));
    }
    Vec3 best_point;
    double best = -std::numeric_limits<double>::infinity();
    for (int k = body.elem_begin; k < body.elem_end; ++k) {
      const Element& e = elements[k];
      const Vec3 r = e.T.apply(element_support(e, e.T.rotate_inv(bd), brute));
      const double val = dot(r, bd);
      if (val > best) {
        best = val;
        best_point = r;
      }
    }
    return T.apply(best_point);
  }

  // World support point of the whole body (core radius included).
  Vec3 support_with_radius(int b, const Pose& T, Vec3 d, bool brute = false) const {
    Vec3 p = support(b, T, d, brute);
    const double r = bodies[b].core_radius;
    const double n = norm(d);
    if (n > 0.0 && r > 0.0) p = p + (r / n) * d;
    return p;
  }

  Vec3 world_centre(int b, const Pose& T) const { return T.apply(bodies[b].centre); }
};

// What the caller hands over for one body set (see build_bodies()).
struct BodySetInput {
  std::vector<int32_t> body_elem_start;  // (B + 1,)
  std::vector<int32_t> kind, flags;      // (E,)
  std::vector<Pose> T;                   // (E,) element poses (identity expected for point sets)
  std::vector<double> params;            // (E, 3)
  std::vector<int32_t> vert_start;       // (E + 1,) into vertices
  std::vector<Vec3> vertices;            // hull vertices of point sets, body frame
  std::vector<int32_t> adj_start, adj;   // hull edge graph, CSR over vertices, global indices
};

// Bodies from reduced elements: support tables, bounding spheres, cores and boxes.
// Throws std::invalid_argument on inconsistent input.
BodySet build_bodies(const BodySetInput& in);

// Appends n bodies to `s`, each one sphere of `radius` at centres[i].
void append_spheres(BodySet& s, const std::vector<Vec3>& centres, double radius);

// Appends a body that is `mesh` (shared, not copied) to `s`.
void append_mesh(BodySet& s, std::shared_ptr<const TriangleMesh> mesh);

// Convex body b of `s` is checked as the triangles of `mesh` (its frame) against convex bodies;
// its elements stay and must hold the mesh (its hull, say): its bounds and its support function
// (the broad phase and the motion bounds use them).
void attach_mesh(BodySet& s, int b, std::shared_ptr<const TriangleMesh> mesh);

// Body b of `s` is checked as the union of the convex bodies of `pieces` (its frame; each convex,
// none a mesh or made of pieces itself); its elements stay and must hold every piece (their hull,
// say): its bounds and its support function. Throws std::invalid_argument otherwise.
void attach_pieces(BodySet& s, int b, std::shared_ptr<const BodySet> pieces);

// Appends the bodies of `part` to `s`.
void append_bodies(BodySet& s, const BodySet& part);

// The bodies of `parts` in order, as one set.
BodySet concat_bodies(const std::vector<const BodySet*>& parts);

}  // namespace fieldplan
