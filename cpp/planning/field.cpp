#include "planning/field.hpp"

#include "planning/jacobian.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fieldplan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Bump {
  double value, slope;  // U and dU/dd
};

// 0.5 gain (1/d - 1/rho)^2 for d < rho, continued linearly below eps; 0 for rho <= 0 or d >= rho.
Bump bump(double d, double rho, double eps, double gain) {
  if (!(rho > 0.0) || !(d < rho)) return {0.0, 0.0};
  const double de = std::max(d, eps);
  const double g = 1.0 / de - 1.0 / rho;
  const double value = 0.5 * gain * g * g;
  const double slope = -gain * g / (de * de);
  return {d < eps ? value + slope * (d - eps) : value, slope};
}

}  // namespace

Field make_field(const CollisionWorld& w, Scope scope, double padding, const double* goal, const FieldGains& gains,
                 const double* lower, const double* upper, std::vector<Vec3> centroid, std::vector<char> movable) {
  const int n = w.kin.n_dof;
  Field f;
  f.scope = scope;
  f.padding = padding;
  f.gains = gains;
  f.goal.assign(goal, goal + n);
  f.centroid = std::move(centroid);
  f.movable = movable.empty() ? std::vector<char>(n, 1) : std::move(movable);
  const int P = w.n_pairs(scope);
  f.influence.assign(P, gains.influence);
  if (gains.goal_relief && P > 0) {
    // only pairs that may lie within the influence at the goal matter (the others give inf)
    std::vector<double> d(P), pa(3 * P), pb(3 * P), cutoff(P, gains.influence + padding);
    QueryScratch& s = thread_scratch(w);
    pose_chunk<1>(w, s, goal, 1);
    PosedWorld(w, s, 1, 0).all_distances(scope, cutoff.data(), d.data(), pa.data(), pb.data());
    for (int p = 0; p < P; ++p) {
      f.influence[p] = std::min(f.influence[p], d[p] - padding);
      if (f.influence[p] <= gains.floor) f.influence[p] = 0.0;  // the goal touches it: no repulsion
    }
  }
  f.reach.assign(w.robot.size(), 0.0);
  for (int p = w.n_self(scope); p < P; ++p) {
    const int m = w.pair(scope, p).a;
    f.reach[m] = std::max(f.reach[m], f.influence[p]);
  }
  f.eps.resize(P);
  for (int p = 0; p < P; ++p) f.eps[p] = std::min(gains.floor, 0.5 * (f.influence[p] > 0.0 ? f.influence[p] : 1.0));
  const double m = gains.limit_margin;
  f.lo.resize(n), f.hi.resize(n), f.margin_lo.resize(n), f.margin_hi.resize(n), f.eps_lo.resize(n), f.eps_hi.resize(n);
  for (int i = 0; i < n; ++i) {
    const bool has_lo = std::isfinite(lower[i]), has_hi = std::isfinite(upper[i]);
    double mlo = has_lo ? m : 0.0, mhi = has_hi ? m : 0.0;
    if (gains.goal_relief) {
      if (has_lo) mlo = std::min(mlo, goal[i] - lower[i]);
      if (has_hi) mhi = std::min(mhi, upper[i] - goal[i]);
    }
    f.margin_lo[i] = mlo <= 1e-3 * m ? 0.0 : mlo;
    f.margin_hi[i] = mhi <= 1e-3 * m ? 0.0 : mhi;
    f.lo[i] = has_lo ? lower[i] : 0.0;
    f.hi[i] = has_hi ? upper[i] : 0.0;
    f.eps_lo[i] = std::min(0.05 * m, 0.5 * (f.margin_lo[i] > 0.0 ? f.margin_lo[i] : 1.0));
    f.eps_hi[i] = std::min(0.05 * m, 0.5 * (f.margin_hi[i] > 0.0 ? f.margin_hi[i] : 1.0));
  }
  return f;
}

double evaluate_field(const CollisionWorld& w, const Field& f, const double* q, double* grad, QueryScratch& s,
                      bool repulsion_only) {
  const int n = w.kin.n_dof;
  const FieldGains& g = f.gains;
  double value = 0.0;
  for (int i = 0; i < n; ++i) grad[i] = 0.0;
  if (!repulsion_only) {
    double sq = 0.0;
    for (int i = 0; i < n; ++i) {
      const double d = q[i] - f.goal[i];
      sq += d * d;
      grad[i] = g.attractive * d;
    }
    value += 0.5 * g.attractive * sq;
  }
  pose_chunk<1>(w, s, q, 1);
  PosedWorld pw(w, s, 1, 0);
  auto repel = [&](int p) {
    const double rho = f.influence[p];
    if (!(rho > 0.0)) return;
    const DistanceResult r = pw.pair_distance(f.scope, p, rho + f.padding);
    if (r.status == DistanceStatus::kAbove) return;
    const Bump b = bump(r.distance - f.padding, rho, f.eps[p], g.repulsive);
    value += b.value;
    if (b.slope == 0.0) return;
    const BodyPair bp = w.pair(f.scope, p);
    const bool world = w.is_world(f.scope, p);
    const int la = w.body_link[bp.a];
    // touching witnesses: away from the centroid of link a's body
    const Vec3 u = separation_direction(r.pa, r.pb, r.distance, pw.link_pose(la).apply(f.centroid[bp.a]));
    add_jacobian_transpose(w.kin, pw, la, r.pa, u, -b.slope, grad);
    if (!world) add_jacobian_transpose(w.kin, pw, w.body_link[bp.b], r.pb, u, b.slope, grad);
  };
  if (g.repulsive != 0.0) {
    const int ns = w.n_self(f.scope);
    for (int p = 0; p < ns; ++p) repel(p);
    // world pairs through the obstacle tree: only obstacles within some body's reach
    if (w.n_world(f.scope) > 0 && !w.tree.empty())
      pw.visit_near_world(f.padding, f.reach.data(), [&](int, int, int wp, double) {
        repel(ns + wp);
        return false;
      });
  }
  if (!repulsion_only && g.limit > 0.0) {
    for (int i = 0; i < n; ++i) {
      const Bump below = bump(q[i] - f.lo[i], f.margin_lo[i], f.eps_lo[i], g.limit);
      const Bump above = bump(f.hi[i] - q[i], f.margin_hi[i], f.eps_hi[i], g.limit);
      value += below.value + above.value;
      grad[i] += below.slope - above.slope;
    }
  }
  for (int i = 0; i < n; ++i)
    if (!f.movable[i]) grad[i] = 0.0;
  return value;
}

}  // namespace fieldplan
