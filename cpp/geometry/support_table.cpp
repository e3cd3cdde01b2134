#include "geometry/support_table.hpp"

#include <limits>

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Direction on cube face f whose other two components (increasing axis order) are a, b.
Vec3 face_direction(int f, double a, double b) {
  const int k = f / 2;
  const double s = (f % 2) ? -1.0 : 1.0;
  if (k == 0) return {s, a, b};
  if (k == 1) return {a, s, b};
  return {a, b, s};
}

// Extreme vertices of a convex hull by hill climbing over its edge graph. On a convex polytope a
// vertex that is not the maximum in a direction has a neighbour above it, so the climb ends at the
// maximum, and the runner-up is a neighbour of the maximum (its only way up leads there).
class Climber {
 public:
  Climber(const std::vector<Vec3>& v, const std::vector<int32_t>& start, const std::vector<int32_t>& adj)
      : v_(v), start_(start), adj_(adj) {}

  // A vertex of largest v.d, found from `from`.
  int top(Vec3 d, int from) const {
    int cur = from;
    double best = dot(v_[cur], d);
    for (;;) {
      int next = -1;
      for (int j = start_[cur]; j < start_[cur + 1]; ++j) {
        const double val = dot(v_[adj_[j]], d);
        if (val > best) best = val, next = adj_[j];
      }
      if (next < 0) return cur;
      cur = next;
    }
  }

  // The largest v.d over the neighbours of u other than `skip` (-inf without any).
  double neighbours(Vec3 d, int u, int skip) const {
    double best = -kInf;
    for (int j = start_[u]; j < start_[u + 1]; ++j)
      if (adj_[j] != skip) best = std::max(best, dot(v_[adj_[j]], d));
    return best;
  }

  double value(int u, Vec3 d) const { return dot(v_[u], d); }

 private:
  const std::vector<Vec3>& v_;
  const std::vector<int32_t>& start_;
  const std::vector<int32_t>& adj_;
};

// In the cell of corner directions q[0..3] whose corners' strict maxima are u and w, is every
// direction's support u or w? The lead of max(u.d, w.d) over any other vertex is convex and
// piecewise linear over the cell, so it is least at the corners or where u.d = w.d crosses the
// cell's edges: those (at most four) points are checked. When u or w is the top there, the best
// other vertex neighbours one of them.
bool is_pair_cell(const Climber& hull, const std::vector<Vec3>& v, const Vec3 q[4], int u, int w, double tol) {
  const Vec3 n = v[u] - v[w];
  double h[4];
  for (int k = 0; k < 4; ++k) h[k] = dot(q[k], n);
  for (int k = 0; k < 4; ++k) {
    const double h2 = h[(k + 1) % 4];
    const bool change = (h[k] > 0.0) != (h2 > 0.0);
    const double t = change ? h[k] / (h[k] - h2) : 0.0;
    const Vec3 x = q[k] + t * (q[(k + 1) % 4] - q[k]);
    const int g = hull.top(x, u);
    if (g != u && g != w) return false;  // another vertex is the top: it leads u and w
    const double top = std::max(hull.value(u, x), hull.value(w, x));
    const double others = std::max(hull.neighbours(x, u, w), hull.neighbours(x, w, u));
    if (!(others < top - tol)) return false;
  }
  return true;
}

}  // namespace

std::vector<int32_t> support_table(const std::vector<Vec3>& v, const std::vector<int32_t>& adj_start,
                                   const std::vector<int32_t>& adj) {
  constexpr int G = kCubeGrid;
  const Climber hull(v, adj_start, adj);
  double extent = 0.0;
  for (const Vec3& p : v) extent = std::max({extent, std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
  const double tol = 1e-9 * extent;  // a strict maximum is ahead of the runner-up by more than rounding
  const double step = 2.0 / G;
  // strict maximum at every cell corner (-1: none); the climbs sweep the grid, each starting
  // where the previous one ended
  std::vector<int> corner(6 * (G + 1) * (G + 1));
  int from = 0;
  for (int f = 0; f < 6; ++f)
    for (int i = 0; i <= G; ++i)
      for (int j = 0; j <= G; ++j) {
        const Vec3 d = face_direction(f, -1.0 + i * step, -1.0 + j * step);
        from = hull.top(d, from);
        const double lead = hull.value(from, d) - hull.neighbours(d, from, -1);
        corner[(f * (G + 1) + i) * (G + 1) + j] = lead > tol ? from : -1;
      }
  const bool pairs_fit = v.size() < (1u << 15);
  std::vector<int32_t> row(kDirections);
  for (int f = 0; f < 6; ++f)
    for (int i = 0; i < G; ++i)
      for (int j = 0; j < G; ++j) {
        const int* c0 = &corner[(f * (G + 1) + i) * (G + 1)];
        const int* c1 = c0 + (G + 1);
        const int ids[4] = {c0[j], c1[j], c1[j + 1], c0[j + 1]};
        const int lo = std::min({ids[0], ids[1], ids[2], ids[3]});
        const int hi = std::max({ids[0], ids[1], ids[2], ids[3]});
        int32_t& entry = row[(f * G + i) * G + j];
        if (lo >= 0 && lo == hi) {
          entry = encode_entry({lo, TableEntry::kUnique});
          continue;
        }
        from = hull.top(face_direction(f, -1.0 + (i + 0.5) * step, -1.0 + (j + 0.5) * step), lo >= 0 ? lo : from);
        entry = encode_entry({from < (1 << 16) ? from : 0, TableEntry::kClimb});  // vertex 0 beyond 16 bits
        bool two = lo >= 0 && pairs_fit;
        for (int k = 0; k < 4; ++k) two = two && (ids[k] == lo || ids[k] == hi);
        if (!two) continue;
        const Vec3 q[4] = {face_direction(f, -1.0 + i * step, -1.0 + j * step),
                           face_direction(f, -1.0 + (i + 1) * step, -1.0 + j * step),
                           face_direction(f, -1.0 + (i + 1) * step, -1.0 + (j + 1) * step),
                           face_direction(f, -1.0 + i * step, -1.0 + (j + 1) * step)};
        if (is_pair_cell(hull, v, q, lo, hi, tol)) entry = encode_entry({lo, hi});
      }
  return row;
}

std::vector<uint16_t> compact_support_table(const std::vector<int32_t>& row) {
  std::vector<uint16_t> out(row.size());
  for (size_t c = 0; c < row.size(); ++c) {
    const TableEntry t = table_entry(row[c]);
    const int w = t.w == TableEntry::kUnique ? kCompactUnique : t.w == TableEntry::kClimb ? kCompactClimb : t.w;
    out[c] = static_cast<uint16_t>(t.u | (w << 8));
  }
  return out;
}

}  // namespace fieldplan
