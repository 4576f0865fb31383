#pragma once
// Pearson's chi-square goodness-of-fit test of a direction sampler against its pdf, as in Mitsuba 3's
// chi2 test: the pdf integrated over every cell of a (theta, phi) grid, cells expecting fewer than 5
// samples pooled into one, degrees of freedom = cells - 1, and each test's significance set so that
// a suite's is 1% (Sidak's correction).
#include "core/math.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

namespace pt::test {

/// Upper regularized incomplete gamma Q(a, x): series below a + 1, Lentz's continued fraction
/// above (Press et al., Numerical Recipes, 3rd ed., sec. 6.2).
inline double gamma_q(double a, double x) {
  if (x <= 0) return 1.0;
  const double lg = std::lgamma(a);
  if (x < a + 1) {
    double sum = 1.0 / a, term = sum, ap = a;
    for (int n = 0; n < 10000; ++n) {
      ap += 1;
      term *= x / ap;
      sum += term;
      if (std::fabs(term) < std::fabs(sum) * 1e-15) break;
    }
    return 1.0 - sum * std::exp(-x + a * std::log(x) - lg);
  }
  const double tiny = 1e-300;
  double b = x + 1 - a, c = 1 / tiny, d = 1 / b, h = d;
  for (int i = 1; i < 10000; ++i) {
    const double an = -i * (i - a);
    b += 2;
    d = an * d + b;
    if (std::fabs(d) < tiny) d = tiny;
    c = b + an / c;
    if (std::fabs(c) < tiny) c = tiny;
    d = 1 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1) < 1e-15) break;
  }
  return std::exp(-x + a * std::log(x) - lg) * h;
}

/// Significance of one of `tests` tests such that the whole suite's is 1% (Sidak).
inline double sidak_alpha(int tests) { return 1.0 - std::pow(1.0 - 0.01, 1.0 / tests); }

/// Grid over the sphere in (theta, phi), kTheta x kPhi cells; the pdf integrated over each cell
/// (measure sin theta) at kSub x kSub midpoints. theta, not cos theta: a narrow lobe at the pole
/// would fall inside one z sub-cell.
constexpr int kTheta = 40, kPhi = 80, kSub = 10;

struct Chi2Result {
  double p = 0, chi2 = 0, pdf_integral = 0;
  int dof = 0;
  long long outside = 0;  ///< samples in cells the pdf gives no mass
};

inline Vec3 grid_direction(double z, double phi) {
  const double s = std::sqrt(std::max(0.0, 1 - z * z));
  return Vec3(float(s * std::cos(phi)), float(s * std::sin(phi)), float(z));
}

/// sample(u1, u2, wi) -> valid; pdf(wi) in solid angle.
inline Chi2Result chi2_test(const std::function<bool(float, float, Vec3&)>& sample, const std::function<double(const Vec3&)>& pdf, int n,
                            uint32_t seed) {
  std::vector<double> expected(kTheta * kPhi, 0.0), observed(kTheta * kPhi, 0.0);
  const double dt = kPi / kTheta, dphi = 2 * kPi / kPhi;
  for (int it = 0; it < kTheta; ++it)
    for (int ip = 0; ip < kPhi; ++ip) {
      double acc = 0;
      for (int a = 0; a < kSub; ++a)
        for (int b = 0; b < kSub; ++b) {
          const double theta = (it + (a + 0.5) / kSub) * dt, phi = (ip + (b + 0.5) / kSub) * dphi;
          acc += pdf(grid_direction(std::cos(theta), phi)) * std::sin(theta);
        }
      expected[it * kPhi + ip] = acc / (kSub * kSub) * dt * dphi * n;
    }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  for (int i = 0; i < n; ++i) {
    Vec3 wi;
    const float u1 = U(rng), u2 = U(rng);
    if (!sample(u1, u2, wi)) continue;
    const double theta = std::acos(std::clamp(double(wi.z), -1.0, 1.0));
    double phi = std::atan2(double(wi.y), double(wi.x));
    if (phi < 0) phi += 2 * kPi;
    const int it = std::min(kTheta - 1, int(theta / dt)), ip = std::min(kPhi - 1, int(phi / dphi));
    observed[it * kPhi + ip] += 1;
  }
  Chi2Result r;
  double pool_e = 0, pool_o = 0;
  int cells = 0;
  for (size_t c = 0; c < expected.size(); ++c) {
    r.pdf_integral += expected[c] / n;
    if (expected[c] == 0 && observed[c] > 0) r.outside += (long long)observed[c];
    if (expected[c] < 5) {
      pool_e += expected[c];
      pool_o += observed[c];
      continue;
    }
    r.chi2 += (observed[c] - expected[c]) * (observed[c] - expected[c]) / expected[c];
    ++cells;
  }
  if (pool_e > 0) {
    r.chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
    ++cells;
  }
  r.dof = cells - 1;
  r.p = gamma_q(0.5 * r.dof, 0.5 * r.chi2);
  return r;
}

}  // namespace pt::test
