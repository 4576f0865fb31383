#pragma once
// sin and cos of a turn, atan2, acos, exp, log and erf in float, branch-free (selects and
// polynomials only), so that the shade stage's loops over a batch vectorize where a libm call would
// keep them scalar. atan2, exp and log are the Cephes library's single-precision polynomials and
// range reductions (S. L. Moshier, "Methods and Programs for Mathematical Functions", 1989: atanf.c,
// expf.c, logf.c), erf Abramowitz and Stegun 7.1.26. Their errors against libm, stated with each, are
// checked by tests/test_environment.cpp and tests/test_bsdf.cpp.
#include "core/macros.hpp"
#include "core/math.hpp"

namespace pt {

/// sin and cos of 2 pi u for u in [0, 1], branch-free so that loops of it vectorize (the shade
/// stage's batches) and give the same bits as the scalar calls: the nearest quarter turn is taken
/// out exactly (4u - q), the rest (|f| <= pi/4) goes through Taylor polynomials of degree 9 / 8
/// (truncation below 3e-8), and the quarter turn is put back by swapping and negating.
PT_FORCEINLINE void sincos_2pi(float u, float& s, float& c) {
  const float x4 = 4.f * u;
  const int qi = int(x4 + 0.5f);  // x4 + 0.5 > 0: truncation is the floor
  const float q = float(qi);
  const float f = (x4 - q) * (0.5f * kPi);
  const float f2 = f * f;
  const float sp = f * (1.f + f2 * (-1.f / 6.f + f2 * (1.f / 120.f + f2 * (-1.f / 5040.f + f2 * (1.f / 362880.f)))));
  const float cp = 1.f + f2 * (-0.5f + f2 * (1.f / 24.f + f2 * (-1.f / 720.f + f2 * (1.f / 40320.f))));
  const float ss = (qi & 1) ? cp : sp, cc = (qi & 1) ? sp : cp;
  s = (qi & 2) ? -ss : ss;
  c = ((qi + 1) & 2) ? -cc : cc;
}

/// atan2(y, x) in [-pi, pi], with atan2's signs of zero for y (atan2(-0, -1) = -pi); 0 at the
/// origin.
PT_FORCEINLINE float batch_atan2(float y, float x) {
  const float ax = std::fabs(x), ay = std::fabs(y);
  const float hi = ax > ay ? ax : ay, lo = ax > ay ? ay : ax;
  const float t = hi > 0.f ? lo / hi : 0.f;  // in [0, 1]
  // atan t: about pi/4 above tan(pi/8), where (t - 1) / (t + 1) is in [-tan(pi/8), 0].
  const bool mid = t > 0.41421356237309505f;
  const float xr = mid ? (t - 1.f) / (t + 1.f) : t;
  const float z = xr * xr;
  float a = (((8.05374449538e-2f * z - 1.38776856032e-1f) * z + 1.99777106478e-1f) * z - 3.33329491539e-1f) * z * xr + xr;
  a += mid ? 0.78539816339744831f : 0.f;
  a = ay > ax ? 1.57079632679489662f - a : a;
  a = x < 0.f ? kPi - a : a;
  return (float_to_bits(y) >> 31) ? -a : a;
}

/// acos(y) for y in [-1, 1]: the angle of (sqrt(1 - y^2), y), whose first coordinate keeps its
/// precision near y = +-1 as (1 - y)(1 + y).
PT_FORCEINLINE float batch_acos(float y) {
  return batch_atan2(std::sqrt((1.f - y) * (1.f + y)), y);  // both factors >= 0 for y in [-1, 1]
}

/// exp(x), flushed to 0 below -87 (where expf is subnormal) and capped at exp(88).
PT_FORCEINLINE float batch_exp(float x) {
  const bool tiny = x < -87.f;
  x = x < -87.f ? -87.f : (x > 88.f ? 88.f : x);
  const float n = std::floor(x * 1.44269504088896341f + 0.5f);  // x = n ln 2 + r, |r| <= ln 2 / 2
  const float r = (x - n * 0.693359375f) + n * 2.12194440e-4f;
  const float p =
      (((((1.9875691500e-4f * r + 1.3981999507e-3f) * r + 8.3334519073e-3f) * r + 4.1665795894e-2f) * r + 1.6666665459e-1f) * r +
       5.0000001201e-1f) *
          r * r +
      r + 1.f;
  const float scale = bits_to_float(uint32_t(int(n) + 127) << 23);  // 2^n, n in [-126, 127]
  return tiny ? 0.f : p * scale;
}

/// log(x) for x > 0 finite (subnormals excepted): x = m 2^e with m in [sqrt(1/2), sqrt(2)).
PT_FORCEINLINE float batch_log(float x) {
  const uint32_t bits = float_to_bits(x);
  int e = int((bits >> 23) & 0xff) - 126;  // x = f 2^e, f in [1/2, 1)
  float f = bits_to_float((bits & 0x807fffffu) | 0x3f000000u);
  const bool low = f < 0.707106781186547524f;
  e = low ? e - 1 : e;
  f = low ? f + f - 1.f : f - 1.f;
  const float z = f * f;
  float y = ((((((((7.0376836292e-2f * f - 1.1514610310e-1f) * f + 1.1676998740e-1f) * f - 1.2420140846e-1f) * f + 1.4249322787e-1f) * f -
                1.6668057665e-1f) *
                   f +
               2.0000714765e-1f) *
                  f -
              2.4999993993e-1f) *
                 f +
             3.3333331174e-1f) *
            f * z;
  const float ef = float(e);
  y += -2.12194440e-4f * ef - 0.5f * z;
  return (f + y) + 0.693359375f * ef;
}

/// erf(x), within 5e-7 of the true value (Abramowitz and Stegun 7.1.26, erfc = P(t) exp(-x^2) with
/// t = 1 / (1 + p |x|), good to 1.5e-7, plus float rounding).
PT_FORCEINLINE float batch_erf(float x) {
  const float a = std::fabs(x);
  const float t = 1.f / (1.f + 0.3275911f * a);
  const float p = t * (0.254829592f + t * (-0.284496736f + t * (1.421413741f + t * (-1.453152027f + t * 1.061405429f))));
  const float r = 1.f - p * batch_exp(-a * a);
  return x < 0.f ? -r : r;
}

}  // namespace pt
