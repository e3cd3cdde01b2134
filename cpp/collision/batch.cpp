#include "collision/batch.hpp"

#include <algorithm>
#include <limits>
#include <mutex>
#include <shared_mutex>
#include <vector>

#include "collision/motion.hpp"
#include "util/threads.hpp"

namespace fieldplan {
namespace {

// f(PosedWorld&, row) for every row of Q, on `threads` threads; a block holding a bad value is
// skipped and the call throws naming the first one.
template <class F>
void for_each_configuration(const CollisionWorld& w, JointBounds bounds, const double* Q, int64_t N, int threads, F&& f) {
  const int n = w.kin.n_dof;
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  std::mutex refused_mutex;
  int64_t refused_row = -1;
  int refused_col = -1;
  parallel_blocks(N, threads, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r) {
      const int bad = bounds.first_bad(Q + r * n, n);
      if (bad < 0) continue;
      std::lock_guard<std::mutex> guard(refused_mutex);
      if (refused_row < 0 || r < refused_row) refused_row = r, refused_col = bad;
      return;
    }
    QueryScratch& s = thread_scratch(w);
    for (int64_t r0 = begin; r0 < end; r0 += kLanes) {
      const int count = static_cast<int>(std::min<int64_t>(kLanes, end - r0));
      pose_chunk<kLanes>(w, s, Q + r0 * n, count);
      for (int j = 0; j < count; ++j) {
        PosedWorld pw(w, s, kLanes, j);
        f(pw, r0 + j);
      }
    }
  });
  if (refused_row >= 0) throw RefusedConfiguration(refused_row, refused_col);
}

void store(double* out, Vec3 v) { out[0] = v.x, out[1] = v.y, out[2] = v.z; }

}  // namespace

void check_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope, double margin,
                 int threads, bool* hit) {
  for_each_configuration(w, b, Q, N, threads, [&](PosedWorld& pw, int64_t r) { hit[r] = pw.any_collision(scope, margin); });
}

void pair_collision_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope,
                          double margin, bool* hit) {
  const int64_t P = w.n_pairs(scope);
  for_each_configuration(w, b, Q, N, 1, [&](PosedWorld& pw, int64_t r) { pw.pair_collisions(scope, margin, hit + r * P); });
}

void min_distance_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope, int threads,
                        double* d, int64_t* pair, double* pa, double* pb) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for_each_configuration(w, b, Q, N, threads, [&](PosedWorld& pw, int64_t r) {
    const Nearest n = pw.nearest(scope, w.unit_rates.data(), w.unit_rmax.data(), 0.0, true, false);
    d[r] = n.score;
    pair[r] = n.pair;
    store(pa + 3 * r, n.pair >= 0 ? n.pa : Vec3{nan, nan, nan});
    store(pb + 3 * r, n.pair >= 0 ? n.pb : Vec3{nan, nan, nan});
  });
}

void clearance_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope,
                     const double* rates, double limit, double* radius, double* dmin) {
  std::vector<double> rmax;
  world_rate_bounds(w, scope, rates, rmax);
  for_each_configuration(w, b, Q, N, 1, [&](PosedWorld& pw, int64_t r) {
    const Nearest n = pw.nearest(scope, rates, rmax.data(), limit, false, true);
    radius[r] = n.score;
    dmin[r] = n.smallest;
  });
}

void all_distances_batch(const CollisionWorld& w, JointBounds b, const double* Q, int64_t N, Scope scope,
                         const double* cutoff, int threads, double* d, double* pa, double* pb) {
  const int64_t P = w.n_pairs(scope);
  for_each_configuration(w, b, Q, N, threads, [&](PosedWorld& pw, int64_t r) {
    pw.all_distances(scope, cutoff, d + r * P, pa + r * 3 * P, pb + r * 3 * P);
  });
}

bool check_one(const CollisionWorld& w, JointBounds b, const double* q, Scope scope, double margin) {
  const int bad = b.first_bad(q, w.kin.n_dof);
  if (bad >= 0) throw RefusedConfiguration(0, bad);
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  QueryScratch& s = thread_scratch(w);
  pose_chunk<1>(w, s, q, 1);
  return PosedWorld(w, s, 1, 0).any_collision(scope, margin);
}

Nearest distance_one(const CollisionWorld& w, JointBounds b, const double* q, Scope scope) {
  const int bad = b.first_bad(q, w.kin.n_dof);
  if (bad >= 0) throw RefusedConfiguration(0, bad);
  std::shared_lock<std::shared_mutex> lock(w.mutex);
  QueryScratch& s = thread_scratch(w);
  pose_chunk<1>(w, s, q, 1);
  Nearest n = PosedWorld(w, s, 1, 0).nearest(scope, w.unit_rates.data(), w.unit_rmax.data(), 0.0, true, false);
  if (n.pair < 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    n.pa = n.pb = {nan, nan, nan};
  }
  return n;
}

}  // namespace fieldplan
