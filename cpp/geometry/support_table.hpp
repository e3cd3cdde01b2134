// Support tables: a cube map of directions per hull that answers most
// support queries with one lookup.
//
// A direction d with dominant axis k and sign s falls on face f = 2k + (s < 0);
// its other two components divided by |d_k| (in [-1, 1], in increasing axis
// order) pick cell (i, j) of a kCubeGrid x kCubeGrid grid; the entry index is
// f * kCubeGrid^2 + i * kCubeGrid + j. A cell is the cone spanned by its four
// corner directions. Entries hold local vertex indices:
//   v >= 0                    v is the strict maximum at the four corners, hence the
//                             support of every direction in the cell;
//   -1 - (u + (w + 1) 2^16)   every direction's support is u or w (checked at the
//                             corners and where u.d = w.d crosses the cell's edges,
//                             where the lead over all other vertices is least);
//   -1 - u                    otherwise: a hill climb starts at u, the extreme vertex
//                             at the cell centre.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "util/math.hpp"

namespace fieldplan {

constexpr int kCubeGrid = 64;
constexpr int kDirections = 6 * kCubeGrid * kCubeGrid;

inline int direction_cell(Vec3 d) {
  const double ax = std::fabs(d.x), ay = std::fabs(d.y), az = std::fabs(d.z);
  double m, u, v;
  int f;
  if (ax >= ay && ax >= az) {
    m = ax, f = d.x >= 0.0 ? 0 : 1, u = d.y, v = d.z;
  } else if (ay >= az) {
    m = ay, f = d.y >= 0.0 ? 2 : 3, u = d.x, v = d.z;
  } else {
    m = az, f = d.z >= 0.0 ? 4 : 5, u = d.x, v = d.y;
  }
  if (!(m > 0.0)) return 0;
  const double h = 0.5 * kCubeGrid / m;
  const int i = std::min(kCubeGrid - 1, static_cast<int>((u + m) * h));
  const int j = std::min(kCubeGrid - 1, static_cast<int>((v + m) * h));
  return (f * kCubeGrid + i) * kCubeGrid + j;
}

// The table row (kDirections entries) of a hull: vertices v (n >= 2) and their edge graph, CSR
// over local indices (adj[adj_start[i] .. adj_start[i + 1]) are the neighbours of vertex i).
std::vector<int32_t> support_table(const std::vector<Vec3>& v, const std::vector<int32_t>& adj_start,
                                   const std::vector<int32_t>& adj);

// An entry read out, in local vertex indices: the support u (w = kUnique), a climb's start u
// (w = kClimb), or the two candidates u and w.
struct TableEntry {
  static constexpr int kUnique = -1, kClimb = -2;
  int u, w;
};

inline TableEntry table_entry(int32_t entry) {
  if (entry >= 0) return {entry, TableEntry::kUnique};
  const int32_t code = -1 - entry;
  return {code & 0xFFFF, code >= (1 << 16) ? (code >> 16) - 1 : TableEntry::kClimb};
}

// The full-row entry of t (see the codes above; u < 2^16, and w < 2^15 for two candidates).
inline int32_t encode_entry(TableEntry t) {
  if (t.w == TableEntry::kUnique) return t.u;
  if (t.w == TableEntry::kClimb) return -1 - t.u;
  return -1 - (t.u + ((t.w + 1) << 16));
}

// A row in two bytes per entry, for hulls of at most kCompactMaxVertices vertices (the only row
// such a hull keeps): half the bytes of support_table's, so more of the rows a batch touches stay
// in cache. Low byte u, high byte w, or kCompactUnique / kCompactClimb for TableEntry's kUnique /
// kClimb; it holds the same entries as the full row.
constexpr int kCompactMaxVertices = 254;
constexpr int kCompactClimb = 254, kCompactUnique = 255;
std::vector<uint16_t> compact_support_table(const std::vector<int32_t>& row);

inline TableEntry compact_entry(uint16_t entry) {
  const int w = entry >> 8;
  return {entry & 0xFF, w == kCompactUnique ? TableEntry::kUnique : w == kCompactClimb ? TableEntry::kClimb : w};
}

}  // namespace fieldplan
