// sin and cos of joint angles: one formula for single configurations and for lanes of them, so
// that both give the same bits.
#pragma once

#include <cmath>

namespace fieldplan {

// Round to the nearest integer (ties to even) for |x| < 2^51, in plain double arithmetic: it
// vectorises on any SSE2 machine, where floor() does not.
inline double round_nearest(double x) {
  constexpr double kShift = 6755399441055744.0;  // 1.5 * 2^52
  return (x + kShift) - kShift;
}

// Below this |x| the reduction of sincos_reduced is exact; beyond it libm is used.
constexpr double kSincosReduced = 1.0e6;

// (sin x, cos x) to about 1 ulp for |x| < kSincosReduced, branch-free: Cody-Waite reduction to
// [-pi/4, pi/4] and Taylor polynomials (truncation below 5e-17 there).
inline void sincos_reduced(double x, double& s, double& c) {
  constexpr double kPio2Hi = 1.57079632673412561417e+00;  // first 33 bits of pi/2
  constexpr double kPio2Lo = 6.07710050650619224932e-11;  // pi/2 - kPio2Hi
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  const double n = round_nearest(x * kTwoOverPi);  // n * kPio2Hi is exact
  const double r = (x - n * kPio2Hi) - n * kPio2Lo;
  const double z = r * r;
  const double sp =
      r + r * z *
              (-1.0 / 6.0 +
               z * (1.0 / 120.0 +
                    z * (-1.0 / 5040.0 +
                         z * (1.0 / 362880.0 +
                              z * (-1.0 / 39916800.0 +
                                   z * (1.0 / 6227020800.0 +
                                        z * (-1.0 / 1307674368000.0 + z * (1.0 / 355687428096000.0))))))));
  const double cp =
      1.0 - 0.5 * z +
      z * z *
          (1.0 / 24.0 +
           z * (-1.0 / 720.0 +
                z * (1.0 / 40320.0 +
                     z * (-1.0 / 3628800.0 +
                          z * (1.0 / 479001600.0 + z * (-1.0 / 87178291200.0 + z * (1.0 / 20922789888000.0)))))));
  // quadrant n mod 4 in 0..3: n / 4 has a fraction of 0, 1/4, 1/2 or 3/4, so rounding n / 4 - 3/8
  // to the nearest integer floors it
  const double quadrant = n - 4.0 * round_nearest(n * 0.25 - 0.375);
  const bool odd = quadrant == 1.0 || quadrant == 3.0;
  const double ss = odd ? cp : sp;
  const double cc = odd ? sp : cp;
  s = quadrant >= 2.0 ? -ss : ss;
  c = (quadrant == 1.0 || quadrant == 2.0) ? -cc : cc;
}

// (sin x, cos x) for any finite x.
inline void sincos(double x, double& s, double& c) {
  if (std::fabs(x) < kSincosReduced) {
    sincos_reduced(x, s, c);
  } else {
    s = std::sin(x);
    c = std::cos(x);
  }
}

}  // namespace fieldplan
