#include "support_table.hpp"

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

// The vertices as three coordinate arrays, for dot products that vectorise.
struct Columns {
  std::vector<double> x, y, z;
  explicit Columns(const std::vector<Vec3>& v) : x(v.size()), y(v.size()), z(v.size()) {
    for (size_t i = 0; i < v.size(); ++i) x[i] = v[i].x, y[i] = v[i].y, z[i] = v[i].z;
  }
  size_t size() const { return x.size(); }
  void values(Vec3 d, std::vector<double>& out) const {
    const size_t n = size();
    out.resize(n);
    for (size_t i = 0; i < n; ++i) out[i] = x[i] * d.x + y[i] * d.y + z[i] * d.z;
  }
};

struct Extreme {
  int best;
  double lead;  // over the runner-up; inf for a single vertex
};

// The first maximum of vals, and its lead over every other entry.
Extreme extreme(const std::vector<double>& vals) {
  int best = 0;
  for (size_t i = 1; i < vals.size(); ++i)
    if (vals[i] > vals[best]) best = static_cast<int>(i);
  double second = -kInf;
  for (size_t i = 0; i < vals.size(); ++i)
    if (static_cast<int>(i) != best) second = std::max(second, vals[i]);
  return {best, vals.size() > 1 ? vals[best] - second : kInf};
}

// In the cell of corner directions q[0..3] whose corners' strict maxima are u and w, is every
// direction's support u or w? The lead of max(u.d, w.d) over any other vertex is convex and
// piecewise linear over the cell, so it is least at the corners or where u.d = w.d crosses the
// cell's edges: those (at most four) points are checked.
bool is_pair_cell(const Columns& cols, const std::vector<Vec3>& v, const Vec3 q[4], int u, int w, double tol,
                  std::vector<double>& vals) {
  const Vec3 n = v[u] - v[w];
  double h[4];
  for (int k = 0; k < 4; ++k) h[k] = dot(q[k], n);
  for (int k = 0; k < 4; ++k) {
    const double h2 = h[(k + 1) % 4];
    const bool change = (h[k] > 0.0) != (h2 > 0.0);
    const double t = change ? h[k] / (h[k] - h2) : 0.0;
    const Vec3 x = q[k] + t * (q[(k + 1) % 4] - q[k]);
    cols.values(x, vals);
    const double top = std::max(vals[u], vals[w]);
    double others = -kInf;
    for (size_t i = 0; i < vals.size(); ++i)
      if (static_cast<int>(i) != u && static_cast<int>(i) != w) others = std::max(others, vals[i]);
    if (!(others < top - tol)) return false;
  }
  return true;
}

}  // namespace

std::vector<int32_t> support_table(const std::vector<Vec3>& v) {
  constexpr int G = kCubeGrid;
  const Columns cols(v);
  double extent = 0.0;
  for (const Vec3& p : v) extent = std::max({extent, std::fabs(p.x), std::fabs(p.y), std::fabs(p.z)});
  const double tol = 1e-9 * extent;  // a strict maximum is ahead of the runner-up by more than rounding
  const double step = 2.0 / G;
  std::vector<double> vals;
  // strict maximum at every cell corner (-1: none)
  std::vector<int> corner(6 * (G + 1) * (G + 1));
  for (int f = 0; f < 6; ++f)
    for (int i = 0; i <= G; ++i)
      for (int j = 0; j <= G; ++j) {
        cols.values(face_direction(f, -1.0 + i * step, -1.0 + j * step), vals);
        const Extreme e = extreme(vals);
        corner[(f * (G + 1) + i) * (G + 1) + j] = e.lead > tol ? e.best : -1;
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
          entry = lo;
          continue;
        }
        cols.values(face_direction(f, -1.0 + (i + 0.5) * step, -1.0 + (j + 0.5) * step), vals);
        const int start = extreme(vals).best;
        entry = -1 - (start < (1 << 16) ? start : 0);  // climbs start at vertex 0 beyond 16 bits
        bool two = lo >= 0 && pairs_fit;
        for (int k = 0; k < 4; ++k) two = two && (ids[k] == lo || ids[k] == hi);
        if (!two) continue;
        const Vec3 q[4] = {face_direction(f, -1.0 + i * step, -1.0 + j * step),
                           face_direction(f, -1.0 + (i + 1) * step, -1.0 + j * step),
                           face_direction(f, -1.0 + (i + 1) * step, -1.0 + (j + 1) * step),
                           face_direction(f, -1.0 + i * step, -1.0 + (j + 1) * step)};
        if (is_pair_cell(cols, v, q, lo, hi, tol, vals)) entry = -1 - (lo + ((hi + 1) << 16));
      }
  return row;
}

}  // namespace fieldplan
