// The forward-reachable set of a moving obstacle: where its points can be tau seconds from now.
//
// Every point x of the obstacle moves with a velocity u(t) bounded by |u| <= v_max (its declared
// speed bound) and |du/dt| <= a_max (its declared acceleration bound, inf when none). Two sets hold
// x(tau):
//   - the speed ball: |x(tau) - x(0)| <= v_max tau;
//   - the drifting ball, when the velocity is estimated (u_hat, with |u(0) - u_hat| <= e):
//     |x(tau) - x(0) - u_hat tau| <= G(tau) = integral over [0, tau] of min(e + a_max s, V) ds,
//     V = v_max + |u_hat| (|u(s) - u_hat| is at most |u(s) - u(0)| + e <= a_max s + e, and at most
//     |u(s)| + |u_hat| <= V).
// Over [0, s*], s* = (V - e) / a_max, G(tau) = e tau + a_max tau^2 / 2; beyond, G grows at V.
// A body's distance to the obstacle translated by u_hat tau is convex in tau (the distance of a
// point moving on a line to the convex set A - B), so its tangent at any tau_s is a lower bound
// for every tau: d(tau) >= d(tau_s) + (n . u_hat) (tau - tau_s), n the unit vector from the body's
// witness to the obstacle's. The body is clear of the drifting ball while that bound exceeds G(tau).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "util/math.hpp"

namespace fieldplan {

struct ObstacleReach {
  double speed = 0.0;  // [m/s] v_max
  double acceleration = std::numeric_limits<double>::infinity();  // [m/s^2] a_max
  bool directed = false;  // velocity estimated (else the speed ball alone)
  Vec3 velocity;          // [m/s] u_hat
  double error = 0.0;     // [m/s] e

  // [m] G(tau): how far the obstacle's points may be from where u_hat takes them.
  double growth(double tau) const {
    const double V = speed + norm(velocity);
    if (!std::isfinite(acceleration)) return V * tau;
    const double knee = acceleration > 0.0 ? std::max(0.0, (V - error) / acceleration)
                                           : std::numeric_limits<double>::infinity();
    if (tau <= knee) return std::min(V * tau, error * tau + 0.5 * acceleration * tau * tau);
    return error * knee + 0.5 * acceleration * knee * knee + V * (tau - knee);
  }

  // [m] the most any point can be from its place now after tau seconds (the smaller ball's bound).
  double displacement(double tau) const {
    const double ball = speed * tau;
    return directed ? std::min(ball, norm(velocity) * tau + growth(tau)) : ball;
  }

  // The first tau in [t0, t1] at which the tangent bound level + slope (tau - t0) falls to G(tau)
  // (the drifting ball may touch), t1 when it stays above; level > G(t0) expected. The bound minus
  // G is concave in tau, so it crosses at most once after t0: solved in closed form on G's piece
  // (quadratic before the knee, linear after) and kept only where the margin is checked positive
  // (then it is positive over [t0, tau]), else found by bisection.
  double first_touch(double level, double slope, double t0, double t1) const {
    auto margin = [&](double tau) { return level + slope * (tau - t0) - growth(tau); };
    if (margin(t1) > 0.0) return t1;
    const double root = crossing(level - slope * t0, slope, t0, t1);
    if (root > t0 && root < t1) {
      const double r = root - 1e-9 * (1.0 + root);  // below the rounding of the closed form
      if (r > t0 && margin(r) > 0.0) return r;
    }
    double lo = t0, hi = t1;  // margin(lo) > 0 >= margin(hi)
    for (int i = 0; i < 40 && hi - lo > 1e-6 * (1.0 + hi); ++i) {
      const double mid = 0.5 * (lo + hi);
      (margin(mid) > 0.0 ? lo : hi) = mid;
    }
    return lo;
  }

 private:
  // The tau at which c0 + slope tau = G(tau), on the piece of G where margin turns <= 0 (NaN: none).
  double crossing(double c0, double slope, double t0, double t1) const {
    const double V = speed + norm(velocity);
    const double knee = std::isfinite(acceleration) && acceleration > 0.0
                            ? std::max(0.0, (V - error) / acceleration)
                            : (std::isfinite(acceleration) ? std::numeric_limits<double>::infinity() : 0.0);
    const bool quadratic = knee > t0 && (knee >= t1 || c0 + slope * knee - growth(knee) <= 0.0);
    if (quadratic && error <= V) {  // a/2 tau^2 + (e - slope) tau - c0 = 0, its larger root
      const double b = error - slope, disc = b * b + 2.0 * acceleration * c0;
      if (!(disc >= 0.0) || !(acceleration > 0.0)) return std::numeric_limits<double>::quiet_NaN();
      return (-b + std::sqrt(disc)) / acceleration;
    }
    if (!(V > slope) || !std::isfinite(knee)) return std::numeric_limits<double>::quiet_NaN();
    return (c0 - growth(knee) + V * knee) / (V - slope);  // c0 + slope tau = G(knee) + V (tau - knee)
  }
};

}  // namespace fieldplan
