#include "geometry/convex.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string>

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kBoxSlack = 1e-12;  // added to box half sizes: rounding in the extents

bool is_round(int kind) { return kind == kSphere || kind == kCapsule; }

// Axis-aligned extent of element e in the body frame.
void element_extent(const BodySet& s, const Element& e, Vec3& lo, Vec3& hi) {
  const Vec3 t = e.T.translation();
  const double r = e.params[0], h = e.params[1];
  Vec3 ext;
  switch (e.kind) {
    case kPoints:
      for (int i = e.vert_begin; i < e.vert_end; ++i) {
        const Vec3 p = s.vertices[i];
        lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
        hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
      }
      return;
    case kSphere:
      ext = {r, r, r};
      break;
    case kBox: {
      const double* m = e.T.m;
      const double* p = e.params;
      ext = {std::fabs(m[0]) * p[0] + std::fabs(m[1]) * p[1] + std::fabs(m[2]) * p[2],
             std::fabs(m[4]) * p[0] + std::fabs(m[5]) * p[1] + std::fabs(m[6]) * p[2],
             std::fabs(m[8]) * p[0] + std::fabs(m[9]) * p[1] + std::fabs(m[10]) * p[2]};
      break;
    }
    case kCylinder: {
      const Vec3 a = e.T.column(2);
      auto side = [&](double ak) { return h * std::fabs(ak) + r * std::sqrt(std::max(0.0, 1.0 - ak * ak)); };
      ext = {side(a.x), side(a.y), side(a.z)};
      break;
    }
    default: {  // capsule
      const Vec3 a = e.T.column(2);
      ext = {h * std::fabs(a.x) + r, h * std::fabs(a.y) + r, h * std::fabs(a.z) + r};
    }
  }
  lo = {std::min(lo.x, t.x - ext.x), std::min(lo.y, t.y - ext.y), std::min(lo.z, t.z - ext.z)};
  hi = {std::max(hi.x, t.x + ext.x), std::max(hi.y, t.y + ext.y), std::max(hi.z, t.z + ext.z)};
}

// Exact largest distance from point c (body frame) to element e.
double element_max_distance(const BodySet& s, const Element& e, Vec3 c) {
  const Vec3 t = e.T.translation();
  const double r = e.params[0], h = e.params[1];
  double best = 0.0;
  switch (e.kind) {
    case kPoints:
      for (int i = e.vert_begin; i < e.vert_end; ++i) best = std::max(best, norm(s.vertices[i] - c));
      return best;
    case kSphere:
      return norm(t - c) + r;
    case kBox:
      for (int k = 0; k < 8; ++k) {
        const Vec3 local = {(k & 4) ? e.params[0] : -e.params[0], (k & 2) ? e.params[1] : -e.params[1],
                            (k & 1) ? e.params[2] : -e.params[2]};
        best = std::max(best, norm(e.T.apply(local) - c));
      }
      return best;
    default: {
      const Vec3 a = e.T.column(2);
      for (double sgn : {-1.0, 1.0}) {
        const Vec3 q = t + (sgn * h) * a;
        if (e.kind == kCapsule) {
          best = std::max(best, norm(c - q) + r);
        } else {
          const Vec3 w = c - q;
          const double ax = dot(w, a);
          const double rad = norm(w - ax * a);
          best = std::max(best, std::hypot(ax, rad + r));
        }
      }
      return best;
    }
  }
}

// Eigenvectors (columns of V, row-major) of the symmetric 3x3 matrix A, by cyclic Jacobi rotations.
void symmetric_eigenvectors(double A[9], double V[9]) {
  for (int i = 0; i < 9; ++i) V[i] = (i % 4 == 0) ? 1.0 : 0.0;
  for (int sweep = 0; sweep < 50; ++sweep) {
    const double off = A[1] * A[1] + A[2] * A[2] + A[5] * A[5];
    const double diag = A[0] * A[0] + A[4] * A[4] + A[8] * A[8];
    if (off <= 1e-30 * diag || off == 0.0) return;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        const double apq = A[3 * p + q];
        if (apq == 0.0) continue;
        const double theta = (A[3 * q + q] - A[3 * p + p]) / (2.0 * apq);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (int k = 0; k < 3; ++k) {  // A <- A J
          const double akp = A[3 * k + p], akq = A[3 * k + q];
          A[3 * k + p] = c * akp - s * akq;
          A[3 * k + q] = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {  // A <- J^T A
          const double apk = A[3 * p + k], aqk = A[3 * q + k];
          A[3 * p + k] = c * apk - s * aqk;
          A[3 * q + k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {  // V <- V J
          const double vkp = V[3 * k + p], vkq = V[3 * k + q];
          V[3 * k + p] = c * vkp - s * vkq;
          V[3 * k + q] = s * vkp + c * vkq;
        }
      }
  }
}

// Box of body b (body frame) from its support function: the body-frame axes or the principal axes
// of support points in many directions, whichever gives the smaller box.
OrientedBox support_box(const BodySet& s, int b) {
  const Body& body = s.bodies[b];
  const Pose identity;
  if (body.elem_end - body.elem_begin == 1 && s.elements[body.elem_begin].kind != kPoints) {
    const Element& e = s.elements[body.elem_begin];
    const double r = e.params[0], h = e.params[1];
    OrientedBox box;
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) box.R[3 * i + k] = e.T.m[4 * i + k];
    box.centre = e.T.translation();
    switch (e.kind) {
      case kBox: box.half = {e.params[0], e.params[1], e.params[2]}; break;
      case kCylinder: box.half = {r, r, h}; break;
      case kCapsule: box.half = {r, r, h + r}; break;
      default: box.half = {r, r, r};
    }
    box.half = box.half + Vec3{kBoxSlack, kBoxSlack, kBoxSlack};
    return box;
  }
  constexpr int K = 200;  // Fibonacci directions
  Vec3 pts[K];
  Vec3 mean;
  for (int i = 0; i < K; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / K;
    const double rr = std::sqrt(1.0 - z * z);
    const double phi = M_PI * (1.0 + std::sqrt(5.0)) * (i + 0.5);
    pts[i] = s.support_with_radius(b, identity, {rr * std::cos(phi), rr * std::sin(phi), z});
    mean = mean + pts[i];
  }
  mean = (1.0 / K) * mean;
  double C[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  for (const Vec3& p : pts) {
    const Vec3 c = p - mean;
    const double cc[3] = {c.x, c.y, c.z};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) C[3 * i + k] += cc[i] * cc[k];
  }
  double pca[9];
  symmetric_eigenvectors(C, pca);
  const double det = pca[0] * (pca[4] * pca[8] - pca[5] * pca[7]) - pca[1] * (pca[3] * pca[8] - pca[5] * pca[6]) +
                     pca[2] * (pca[3] * pca[7] - pca[4] * pca[6]);
  if (det < 0.0)
    for (int i = 0; i < 3; ++i) pca[3 * i + 2] = -pca[3 * i + 2];
  OrientedBox best;
  double best_volume = kInf;
  const double eye[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  for (const double* R : {eye, static_cast<const double*>(pca)}) {
    double lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      const Vec3 ax = {R[k], R[3 + k], R[6 + k]};
      hi[k] = dot(s.support_with_radius(b, identity, ax), ax);
      lo[k] = dot(s.support_with_radius(b, identity, -ax), ax);
    }
    const Vec3 half = {0.5 * (hi[0] - lo[0]) + kBoxSlack, 0.5 * (hi[1] - lo[1]) + kBoxSlack,
                       0.5 * (hi[2] - lo[2]) + kBoxSlack};
    const double volume = half.x * half.y * half.z;
    if (volume < best_volume) {
      best_volume = volume;
      const Vec3 mid = {0.5 * (hi[0] + lo[0]), 0.5 * (hi[1] + lo[1]), 0.5 * (hi[2] + lo[2])};
      for (int i = 0; i < 9; ++i) best.R[i] = R[i];
      best.centre = {R[0] * mid.x + R[1] * mid.y + R[2] * mid.z, R[3] * mid.x + R[4] * mid.y + R[5] * mid.z,
                     R[6] * mid.x + R[7] * mid.y + R[8] * mid.z};
      best.half = half;
    }
  }
  return best;
}

// Bounding sphere, core radius and box of body b, once its elements are in place.
void finish_body(BodySet& s, int b) {
  Body& body = s.bodies[b];
  Vec3 lo = {kInf, kInf, kInf}, hi = {-kInf, -kInf, -kInf};
  std::set<double> radii;
  bool only_round = true;
  for (int k = body.elem_begin; k < body.elem_end; ++k) {
    Element& e = s.elements[k];
    e.radius_add = is_round(e.kind) ? e.params[0] : 0.0;
    element_extent(s, e, lo, hi);
    if (is_round(e.kind))
      radii.insert(e.params[0]);
    else
      only_round = false;
  }
  body.centre = 0.5 * (lo + hi);
  body.radius = 0.0;
  for (int k = body.elem_begin; k < body.elem_end; ++k)
    body.radius = std::max(body.radius, element_max_distance(s, s.elements[k], body.centre));
  body.core_radius = 0.0;
  if (only_round && radii.size() == 1) {  // (hull of the centres and segments) + ball(r)
    body.core_radius = *radii.begin();
    for (int k = body.elem_begin; k < body.elem_end; ++k) s.elements[k].radius_add = 0.0;
  }
  body.box = support_box(s, b);
  const Element& first = s.elements[body.elem_begin];
  const bool lone_hull = body.elem_end - body.elem_begin == 1 && first.kind == kPoints && first.tabled();
  body.lone_hull = lone_hull ? body.elem_begin : -1;
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

}  // namespace

BodySet build_bodies(const BodySetInput& in) {
  const size_t E = in.kind.size();
  require(!in.body_elem_start.empty() && in.body_elem_start.front() == 0 &&
              static_cast<size_t>(in.body_elem_start.back()) == E,
          "body element ranges do not cover the elements");
  require(in.flags.size() == E && in.T.size() == E && in.params.size() == 3 * E && in.vert_start.size() == E + 1,
          "element arrays differ in length");
  require(in.vert_start.front() == 0 && static_cast<size_t>(in.vert_start.back()) == in.vertices.size(),
          "vertex ranges do not cover the vertices");
  require(in.adj_start.size() == in.vertices.size() + 1 && in.adj_start.front() == 0 &&
              static_cast<size_t>(in.adj_start.back()) == in.adj.size(),
          "adjacency ranges do not cover the adjacency");
  for (size_t i = 1; i < in.adj_start.size(); ++i) require(in.adj_start[i] >= in.adj_start[i - 1], "adjacency ranges decrease");
  for (int32_t a : in.adj) require(a >= 0 && static_cast<size_t>(a) < in.vertices.size(), "adjacency index out of range");
  BodySet s;
  s.clear();
  s.vertices = in.vertices;
  for (size_t i = 0; i + 1 < in.adj_start.size(); ++i) {
    const int begin = in.adj_start[i], end = in.adj_start[i + 1];
    for (int j = begin; j < end; ++j) s.adj.push_back(in.adj[j]);
    for (int j = end; (j - begin) % BodySet::kNeighbourBlock != 0; ++j) s.adj.push_back(in.adj[begin]);
    s.adj_start.push_back(static_cast<int32_t>(s.adj.size()));
  }
  s.elements.resize(E);
  for (size_t k = 0; k < E; ++k) {
    Element& e = s.elements[k];
    e.kind = in.kind[k];
    require(e.kind >= kPoints && e.kind <= kCapsule, "unknown element kind");
    e.flags = in.flags[k];
    e.T = in.T[k];
    for (int i = 0; i < 3; ++i) e.params[i] = in.params[3 * k + i];
    e.vert_begin = in.vert_start[k];
    e.vert_end = in.vert_start[k + 1];
    require(e.vert_end >= e.vert_begin, "vertex ranges decrease");
    if (e.kind == kPoints) {
      require(e.vert_end > e.vert_begin, "a point set without vertices");
      for (int i = e.vert_begin; i < e.vert_end; ++i)
        for (int j = in.adj_start[i]; j < in.adj_start[i + 1]; ++j)
          require(in.adj[j] >= e.vert_begin && in.adj[j] < e.vert_end, "an edge leaves its hull");
      if (!(e.flags & kBruteForce)) {
        require(e.vert_end - e.vert_begin >= 2, "a hull of one vertex needs no table");
        const std::vector<Vec3> hull(s.vertices.begin() + e.vert_begin, s.vertices.begin() + e.vert_end);
        std::vector<int32_t> start, adj;  // the hull's edge graph in local indices
        for (int i = e.vert_begin; i <= e.vert_end; ++i) start.push_back(in.adj_start[i] - in.adj_start[e.vert_begin]);
        for (int j = in.adj_start[e.vert_begin]; j < in.adj_start[e.vert_end]; ++j) adj.push_back(in.adj[j] - e.vert_begin);
        for (size_t i = 0; i + 1 < start.size(); ++i)
          require(start[i + 1] > start[i], "a hull vertex without edges (its support would not be found)");
        const std::vector<int32_t> row = support_table(hull, start, adj);
        if (e.vert_end - e.vert_begin <= kCompactMaxVertices) {
          e.compact_table = static_cast<int32_t>(s.compact_tables.size() / kDirections);
          const std::vector<uint16_t> compact = compact_support_table(row);
          s.compact_tables.insert(s.compact_tables.end(), compact.begin(), compact.end());
        } else {
          e.table = static_cast<int32_t>(s.tables.size() / kDirections);
          s.tables.insert(s.tables.end(), row.begin(), row.end());
        }
      }
    }
  }
  const size_t B = in.body_elem_start.size() - 1;
  s.bodies.resize(B);
  for (size_t b = 0; b < B; ++b) {
    s.bodies[b].elem_begin = in.body_elem_start[b];
    s.bodies[b].elem_end = in.body_elem_start[b + 1];
    require(s.bodies[b].elem_end > s.bodies[b].elem_begin, "body " + std::to_string(b) + " has no elements");
    finish_body(s, static_cast<int>(b));
  }
  return s;
}

void append_spheres(BodySet& s, const std::vector<Vec3>& centres, double radius) {
  s.elements.reserve(s.elements.size() + centres.size());
  s.bodies.reserve(s.bodies.size() + centres.size());
  Element e;
  e.kind = kSphere;
  e.params[0] = radius;
  Body body;
  body.radius = body.core_radius = radius;
  body.box.half = {radius + kBoxSlack, radius + kBoxSlack, radius + kBoxSlack};
  for (const Vec3& c : centres) {
    e.T.m[3] = c.x, e.T.m[7] = c.y, e.T.m[11] = c.z;
    body.elem_begin = static_cast<int32_t>(s.elements.size());
    body.elem_end = body.elem_begin + 1;
    body.centre = body.box.centre = c;
    s.elements.push_back(e);
    s.bodies.push_back(body);
  }
}

void append_mesh(BodySet& s, std::shared_ptr<const TriangleMesh> mesh) {
  Body body;
  const Aabb& b = mesh->bounds();
  body.elem_begin = body.elem_end = static_cast<int32_t>(s.elements.size());
  body.centre = 0.5 * (b.lo + b.hi);
  double r2 = 0.0;
  for (const Vec3& v : mesh->vertices()) r2 = std::max(r2, norm2(v - body.centre));
  body.radius = std::sqrt(r2) + kBoxSlack;
  body.box.centre = body.centre;
  body.box.half = 0.5 * (b.hi - b.lo) + Vec3{kBoxSlack, kBoxSlack, kBoxSlack};
  body.mesh = static_cast<int32_t>(s.meshes.size());
  s.meshes.push_back(std::move(mesh));
  s.bodies.push_back(body);
}

void attach_mesh(BodySet& s, int b, std::shared_ptr<const TriangleMesh> mesh) {
  if (b < 0 || b >= s.size()) throw std::invalid_argument("no body " + std::to_string(b));
  Body& body = s.bodies[static_cast<size_t>(b)];
  if (body.elem_end == body.elem_begin) throw std::invalid_argument("a mesh attaches to a body with elements");
  if (body.mesh >= 0) throw std::invalid_argument("body " + std::to_string(b) + " already has a mesh");
  body.mesh = static_cast<int32_t>(s.meshes.size());
  s.meshes.push_back(std::move(mesh));
}

void attach_pieces(BodySet& s, int b, std::shared_ptr<const BodySet> pieces) {
  if (b < 0 || b >= s.size()) throw std::invalid_argument("no body " + std::to_string(b));
  Body& body = s.bodies[static_cast<size_t>(b)];
  if (body.elem_end == body.elem_begin) throw std::invalid_argument("pieces attach to a body with elements");
  if (body.mesh >= 0 || body.pieces >= 0)
    throw std::invalid_argument("body " + std::to_string(b) + " already has a mesh or pieces");
  if (pieces->size() == 0) throw std::invalid_argument("body " + std::to_string(b) + " gets no pieces");
  for (const Body& p : pieces->bodies)
    if (p.mesh >= 0 || p.pieces >= 0 || p.elem_end == p.elem_begin)
      throw std::invalid_argument("a piece must be a convex body");
  body.pieces = static_cast<int32_t>(s.piece_sets.size());
  s.piece_sets.push_back(std::move(pieces));
}

void append_bodies(BodySet& s, const BodySet& part) {
  const int32_t e0 = static_cast<int32_t>(s.elements.size());
  const int32_t v0 = static_cast<int32_t>(s.vertices.size());
  const int32_t a0 = static_cast<int32_t>(s.adj.size());
  const int32_t t0 = static_cast<int32_t>(s.tables.size() / kDirections);
  const int32_t c0 = static_cast<int32_t>(s.compact_tables.size() / kDirections);
  const int32_t m0 = static_cast<int32_t>(s.meshes.size());
  const int32_t p0 = static_cast<int32_t>(s.piece_sets.size());
  const size_t b0 = s.bodies.size(), el0 = s.elements.size();
  s.meshes.insert(s.meshes.end(), part.meshes.begin(), part.meshes.end());
  s.piece_sets.insert(s.piece_sets.end(), part.piece_sets.begin(), part.piece_sets.end());
  s.bodies.insert(s.bodies.end(), part.bodies.begin(), part.bodies.end());
  for (size_t b = b0; b < s.bodies.size(); ++b) {
    Body& body = s.bodies[b];
    body.elem_begin += e0, body.elem_end += e0;
    if (body.lone_hull >= 0) body.lone_hull += e0;
    if (body.mesh >= 0) body.mesh += m0;
    if (body.pieces >= 0) body.pieces += p0;
  }
  s.elements.insert(s.elements.end(), part.elements.begin(), part.elements.end());
  for (size_t k = el0; k < s.elements.size(); ++k) {
    Element& e = s.elements[k];
    e.vert_begin += v0;
    e.vert_end += v0;
    if (e.table >= 0) e.table += t0;
    if (e.compact_table >= 0) e.compact_table += c0;
  }
  s.vertices.insert(s.vertices.end(), part.vertices.begin(), part.vertices.end());
  for (size_t i = 1; i < part.adj_start.size(); ++i) s.adj_start.push_back(part.adj_start[i] + a0);
  for (int32_t a : part.adj) s.adj.push_back(a + v0);
  s.tables.insert(s.tables.end(), part.tables.begin(), part.tables.end());
  s.compact_tables.insert(s.compact_tables.end(), part.compact_tables.begin(), part.compact_tables.end());
}

BodySet concat_bodies(const std::vector<const BodySet*>& parts) {
  BodySet s;
  s.clear();
  for (const BodySet* p : parts) append_bodies(s, *p);
  return s;
}

}  // namespace fieldplan
