#include "geometry/hull.hpp"

#include <algorithm>
#include <cmath>

namespace fieldplan {
namespace {

constexpr double kToleranceGrowth = 10.0;

struct Face {
  std::array<int32_t, 3> v;      // counter-clockwise from outside
  std::array<int32_t, 3> next;   // the face across edge (v[k], v[k + 1])
  Vec3 normal;                   // unit, outward
  double offset = 0.0;           // normal . x on the face
  std::vector<int32_t> outside;  // points above it by more than the tolerance
  bool alive = true;
  int64_t mark = -1;  // the round that found it visible
};

class Quickhull {
 public:
  Quickhull(const std::vector<Vec3>& p, double tolerance) : p_(p), tol_(tolerance), seen_(p.size(), -1) {}

  // false: some point's visible faces did not form a disc (near-coplanar faces)
  bool run(Hull3& out) {
    if (!simplex()) {
      out.status = HullStatus::kFlat;
      return true;
    }
    std::vector<int32_t> todo;
    for (size_t f = 0; f < faces_.size(); ++f)
      if (!faces_[f].outside.empty()) todo.push_back(static_cast<int32_t>(f));
    for (int64_t round = 0; !todo.empty(); ++round) {
      const int32_t f = todo.back();
      todo.pop_back();
      if (!faces_[f].alive || faces_[f].outside.empty()) continue;
      if (!add_point(f, round, todo)) return false;
    }
    std::vector<char> used(p_.size(), 0);
    for (const Face& f : faces_) {
      if (!f.alive) continue;
      out.triangles.push_back(f.v);
      for (int32_t i : f.v) used[i] = 1;
    }
    for (size_t i = 0; i < p_.size(); ++i)
      if (used[i]) out.vertices.push_back(static_cast<int32_t>(i));
    out.status = HullStatus::kSolid;
    out.tolerance = tol_;
    return holds(out);
  }

 private:
  double height(const Face& f, int32_t i) const { return dot(f.normal, p_[i]) - f.offset; }

  int32_t add_face(int32_t a, int32_t b, int32_t c) {
    Face f;
    f.v = {a, b, c};
    f.next = {-1, -1, -1};
    const Vec3 n = cross(p_[b] - p_[a], p_[c] - p_[a]);
    f.normal = (1.0 / norm(n)) * n;
    f.offset = dot(f.normal, (1.0 / 3.0) * (p_[a] + p_[b] + p_[c]));
    faces_.push_back(std::move(f));
    return static_cast<int32_t>(faces_.size() - 1);
  }

  // The index k of the edge (a, b) of face f, -1 if it has none.
  static int edge(const Face& f, int32_t a, int32_t b) {
    for (int k = 0; k < 3; ++k)
      if (f.v[k] == a && f.v[(k + 1) % 3] == b) return k;
    return -1;
  }

  // Point i joins the outside set of the first candidate face it lies above (none: it is inside).
  void assign(int32_t i, const std::vector<int32_t>& candidates) {
    for (int32_t f : candidates)
      if (height(faces_[f], i) > tol_) {
        faces_[f].outside.push_back(i);
        return;
      }
  }

  // The first tetrahedron, from extreme points; false when the points are flatter than the tolerance.
  bool simplex() {
    const int32_t n = static_cast<int32_t>(p_.size());
    if (n < 4) return false;
    int32_t lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    auto coord = [&](int32_t i, int k) { return k == 0 ? p_[i].x : k == 1 ? p_[i].y : p_[i].z; };
    for (int32_t i = 1; i < n; ++i)
      for (int k = 0; k < 3; ++k) {
        if (coord(i, k) < coord(lo[k], k)) lo[k] = i;
        if (coord(i, k) > coord(hi[k], k)) hi[k] = i;
      }
    int32_t a = lo[0], b = hi[0];
    for (int k = 1; k < 3; ++k)
      if (norm2(p_[hi[k]] - p_[lo[k]]) > norm2(p_[b] - p_[a])) a = lo[k], b = hi[k];
    const Vec3 u = p_[b] - p_[a];
    if (!(norm(u) > tol_)) return false;
    const Vec3 unit = (1.0 / norm(u)) * u;
    int32_t c = -1;
    double best = tol_;
    for (int32_t i = 0; i < n; ++i) {
      const double d = norm(cross(p_[i] - p_[a], unit));
      if (d > best) best = d, c = i;
    }
    if (c < 0) return false;
    Vec3 normal = cross(u, p_[c] - p_[a]);
    normal = (1.0 / norm(normal)) * normal;
    int32_t d = -1;
    best = tol_;
    for (int32_t i = 0; i < n; ++i) {
      const double h = std::fabs(dot(normal, p_[i] - p_[a]));
      if (h > best) best = h, d = i;
    }
    if (d < 0) return false;
    if (dot(normal, p_[d] - p_[a]) > 0.0) std::swap(b, c);  // face abc looks away from d
    const int32_t all[4] = {add_face(a, b, c), add_face(a, d, b), add_face(b, d, c), add_face(c, d, a)};
    for (int32_t f : all)
      for (int k = 0; k < 3; ++k)
        for (int32_t g : all)
          if (g != f && edge(faces_[g], faces_[f].v[(k + 1) % 3], faces_[f].v[k]) >= 0) faces_[f].next[k] = g;
    const std::vector<int32_t> candidates(all, all + 4);
    for (int32_t i = 0; i < n; ++i)
      if (i != a && i != b && i != c && i != d) assign(i, candidates);
    return true;
  }

  // Adds the farthest point above face f: the faces it sees go, a cone of new faces joins it to
  // their horizon, and the points those faces held go to the new faces they lie above.
  bool add_point(int32_t f, int64_t round, std::vector<int32_t>& todo) {
    int32_t eye = faces_[f].outside.front();
    for (int32_t i : faces_[f].outside)
      if (height(faces_[f], i) > height(faces_[f], eye)) eye = i;
    // Depth first from f, each face's edges counter-clockwise from the one it was entered by: the
    // horizon comes out as a counter-clockwise loop.
    struct Horizon {
      int32_t a, b, hidden;
    };
    struct Frame {
      int32_t face;
      int first, done;  // its edges first, first + 1, first + 2 (mod 3); `done` of them visited
    };
    std::vector<int32_t> visible{f};
    std::vector<Horizon> horizon;
    std::vector<Frame> stack{{f, 0, 0}};
    faces_[f].mark = round;
    while (!stack.empty()) {
      Frame& top = stack.back();
      if (top.done == 3) {
        stack.pop_back();
        continue;
      }
      const int k = (top.first + top.done++) % 3;
      const Face& face = faces_[top.face];
      const int32_t g = face.next[k], a = face.v[k], b = face.v[(k + 1) % 3];
      if (faces_[g].mark == round) continue;
      if (height(faces_[g], eye) > tol_) {
        faces_[g].mark = round;
        visible.push_back(g);
        stack.push_back({g, (edge(faces_[g], b, a) + 1) % 3, 0});
      } else {
        horizon.push_back({a, b, g});
      }
    }
    const size_t H = horizon.size();
    for (size_t i = 0; i < H; ++i) {  // one simple loop: each vertex once
      if (horizon[i].b != horizon[(i + 1) % H].a || seen_[horizon[i].a] == round) return false;
      seen_[horizon[i].a] = round;
    }
    const int32_t first = static_cast<int32_t>(faces_.size());
    std::vector<int32_t> cone(H);
    for (size_t i = 0; i < H; ++i) {
      const Horizon& h = horizon[i];
      cone[i] = add_face(h.a, h.b, eye);
      Face& hidden = faces_[h.hidden];
      const int e = edge(hidden, h.b, h.a);
      if (e < 0) return false;
      hidden.next[e] = cone[i];
      Face& face = faces_[cone[i]];
      face.next = {h.hidden, first + static_cast<int32_t>((i + 1) % H), first + static_cast<int32_t>((i + H - 1) % H)};
    }
    for (int32_t g : visible) {
      std::vector<int32_t> held;
      held.swap(faces_[g].outside);
      faces_[g].alive = false;
      for (int32_t i : held)
        if (i != eye) assign(i, cone);
    }
    for (int32_t nf : cone)
      if (!faces_[nf].outside.empty()) todo.push_back(nf);
    return true;
  }

  // Is the hull a closed surface (each edge met once each way) with every point within the
  // tolerance below every face?
  bool holds(const Hull3& h) const {
    for (const Face& f : faces_) {
      if (!f.alive) continue;
      for (int k = 0; k < 3; ++k) {
        const Face& g = faces_[f.next[k]];
        if (!g.alive || edge(g, f.v[(k + 1) % 3], f.v[k]) < 0) return false;
      }
      for (size_t i = 0; i < p_.size(); ++i)
        if (!(height(f, static_cast<int32_t>(i)) <= tol_)) return false;
    }
    return !h.triangles.empty();
  }

  const std::vector<Vec3>& p_;
  const double tol_;
  std::vector<Face> faces_;
  std::vector<int64_t> seen_;  // per point: the last round a horizon met it
};

}  // namespace

Hull3 convex_hull(const std::vector<Vec3>& points, double tolerance, double max_tolerance) {
  for (; tolerance <= max_tolerance * (1.0 + 1e-9); tolerance *= kToleranceGrowth) {
    Hull3 out;
    if (Quickhull(points, tolerance).run(out)) return out;
  }
  return {};
}

}  // namespace fieldplan
