// Certified validation of straight joint-space motions by conservative advancement.
//
// Along q(t) = a + t (b - a), t in [0, 1], no point of link l's body moves faster than
// M_l = sum over its joints k of |dq_k| (|p - o_k| for revolute k; 1 for prismatic k) per unit t,
// with o_k the origin of joint k (on its axis). |p - o_k| is bounded by the world's reach table
// over all configurations, and along the segment by (D_a + D_b + V) / 2, where D_a, D_b bound it
// at the two ends (bounding sphere) and V bounds how fast the joints below k can change it. Pair
// p's distance shrinks at most at M_p = M_la + M_lb (obstacles add 0). So a configuration q(t)
// whose pairs are all farther than
// padding + rho M_p (a boolean check of geometry padded by rho M_p) certifies the interval
// |t' - t| <= rho, and one whose exact clearances are c_p certifies |t' - t| < min_p c_p / M_p.
//
// A segment is covered pair by pair. The middle's broad phase, padded to certify the whole motion,
// leaves the few pairs that need an exact look; every span then examines only its own pairs at its
// middle: a pair farther than padding + rho M_p is certified over the span, any other certifies
// the radius its bound (bounding spheres, then boxes, then exact clearance, the cheapest that
// cannot set the least radius) gives, and the parts the closest one leaves become spans with the
// pairs that do not cover them, widest first (a collision inside is met early). The end b, unless
// known free, is checked first: motions that end in collision (most trapped tree extensions) cost one boolean
// query. The check stops at the first collision, and gives up (not certified) when the sample
// budget is spent.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "collision/queries.hpp"

namespace fieldplan {

// A pair that does not move along a motion gets this rate (keeps it last in the visit order).
constexpr double kStaticRate = 1e-12;
// Relative safety factor on a certified radius (guards rounding in the bound).
constexpr double kRadiusSafety = 1.0 - 1e-9;
// A pair's exact clearance d certifies the radius (d - limit) / rate; a lower bound within this
// fraction of d - limit serves nearly as well and costs fewer GJK iterations (see LooseStop).
constexpr double kLooseDistance = 0.05;

struct SegmentResult {
  bool free = true;
  double t_collision = std::numeric_limits<double>::quiet_NaN();  // a sampled t found colliding
  int64_t n_distance = 0;                                          // exact clearance evaluations
  int64_t n_boolean = 0;                                           // padded boolean checks
  bool certified = true;  // false: the sample budget ran out before [0, 1] was covered
  double min_distance = std::numeric_limits<double>::infinity();  // least distance evaluated exactly
  int depth = 0;                                                   // deepest halving
};

// Largest rate of each robot body's world pairs (0: none), for the tree descent.
void world_rate_bounds(const CollisionWorld& w, Scope scope, const double* rates, std::vector<double>& rmax);

// The motion checks of one world and scope; holds its working memory (one per thread). The
// caller holds the world's lock.
class SegmentChecker {
 public:
  SegmentChecker(const CollisionWorld& w, Scope scope, double padding, int64_t max_samples);

  // Is the motion a -> b (n_dof each, valid configurations) free, every pair farther than
  // padding + kContactTol all along? `b_free`: b is known free (skips the early check of b).
  SegmentResult check(const double* a, const double* b, bool b_free = false);

  // Is every one of `count` points of a -> b, at t = 1/2, 1/4, 3/4, 1/8, ... (coarse to fine),
  // and b too when `with_end`, free at the padding? A cheap screen (booleans only, nothing
  // certified) for motions likely to collide; `n_boolean` counts its queries.
  bool probe(const double* a, const double* b, int count, int64_t& n_boolean, bool with_end);

  // A level that drops while a motion is certified at it (see path_clearance): a sample within
  // `level` lowers `upper` to its distance and `level` to upper - tol, never below `floor`, at
  // which the motion is known free.
  struct Lowering {
    double level, upper, tol, floor;
  };
  // Certifies the motion a -> b at low.level, lowering it as it goes.
  SegmentResult certify(const double* a, const double* b, Lowering& low);

  // M_l [m per unit t] of every robot body along a -> b: no point of the body moves faster.
  const std::vector<double>& body_rates(const double* a, const double* b);

  // Later checks see every obstacle grown by its speed bound times the time elapsed, taken as at
  // most `seconds` x t at t along the motion (see CollisionWorld): a motion certified so stays
  // free of obstacles that move meanwhile, if it reaches t no later than that.
  void set_horizon(double seconds) { horizon_ = seconds; }

 private:
  SegmentResult cover(const double* a, const double* b, double padding, bool b_free, Lowering* low);

  const CollisionWorld& w_;
  Scope scope_;
  double padding_;
  int64_t max_samples_;
  double horizon_ = 0.0;
  std::vector<double> dq_, q_, self_extra_, body_extra_, body_rate_, speed_, probe_t_;
  std::vector<PoseLanes<1>> ends_;
  // Spans still to certify (a heap, widest on top), each with the pairs (indices of the scope) it
  // must certify, a range of pairs_.
  struct Span {
    double t0, t1;
    int32_t begin, end;
    int depth;
  };
  std::vector<Span> spans_;
  std::vector<int32_t> pairs_;
  struct Kept {
    int32_t pair;
    double radius;  // certifies |t' - t| < radius around the span's middle t
    double rate;    // [m per unit t] the pair's approach rate bound
  };
  std::vector<Kept> kept_, order_;
};

// Certified bounds [m] of the least clearance (signed distance) along a path of K waypoints
// (K, n_dof): the path stays farther than `lower` from every pair, and comes within `upper` of
// one, upper - lower <= tol (unless a segment's sample budget runs out). `known` is a clearance
// the path is already certified at (e.g. the padding of the checks that built it), or -inf;
// `lower` is -inf when the path is not certified free at padding 0. One pass certifies the path
// at upper - tol while every sample that comes closer lowers upper (see SegmentChecker::certify).
// With `known` >= 0, `verified` (K - 1 flags; nullptr: all set) marks the segments certified at
// `known`; the others (free waypoints assumed) are certified here first, and the first that is not
// free at `known` ends the pass (`failed`, the bounds then unset).
struct ClearanceBounds {
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  int64_t n_distance = 0, n_boolean = 0;
  int failed = -1;  // the segment found not free at `known`
};
ClearanceBounds path_clearance(SegmentChecker& checker, const CollisionWorld& w, Scope scope, const double* path,
                               int K, double tol, double known = -std::numeric_limits<double>::infinity(),
                               const char* verified = nullptr);

}  // namespace fieldplan
