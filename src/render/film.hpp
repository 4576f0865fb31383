#pragma once
// Pixel accumulators in double (a million samples per pixel must not drift) plus the illuminance
// moments the adaptive stage needs and the RGB second moments the error-driven allocation needs.
#include "core/math.hpp"

#include <array>
#include <vector>

namespace pt {

/// relMSE's offset: the mean of (x - r)^2 / (r^2 + kRelMseEpsilon) (error_metrics.hpp).
inline constexpr double kRelMseEpsilon = 0.01;

/// The film's per-pixel sums, declared once with the flag that keeps each (true: always): the
/// constructor, checkpoints and the ranks' merge iterate this list, so a new sum is one line.
// clang-format off
#define PT_FILM_SUMS(X)  \
  X(sum_r, true)         \
  X(sum_g, true)         \
  X(sum_b, true)         \
  X(sum_y, moments)      \
  X(sum_y2, moments)     \
  X(sum_r2, rgb_moments) \
  X(sum_g2, rgb_moments) \
  X(sum_b2, rgb_moments)
// clang-format on

struct Film {
  int width = 0, height = 0;
  bool moments = true;                                         ///< keep the illuminance moments (only the adaptive stage needs them)
  bool rgb_moments = false;                                    ///< keep the RGB second moments (only allocate_samples needs them)
#define PT_FILM_DECLARE(name, kept) std::vector<double> name;  ///< empty when not kept
  PT_FILM_SUMS(PT_FILM_DECLARE)
#undef PT_FILM_DECLARE
  std::vector<uint32_t> n;  ///< samples per pixel

  Film() = default;
  Film(int w, int h, bool with_moments = true, bool with_rgb_moments = false)
      : width(w), height(h), moments(with_moments), rgb_moments(with_rgb_moments) {
    const size_t np = size_t(w) * size_t(h);
#define PT_FILM_ALLOCATE(name, kept) \
  if (kept) name.assign(np, 0.0);
    PT_FILM_SUMS(PT_FILM_ALLOCATE)
#undef PT_FILM_ALLOCATE
    n.assign(np, 0u);
  }
#define PT_FILM_COUNT(name, kept) +1
  static constexpr size_t kSums = 0 PT_FILM_SUMS(PT_FILM_COUNT);
#undef PT_FILM_COUNT
  /// Every sum in PT_FILM_SUMS' order (those not kept are empty).
  std::array<std::vector<double>*, kSums> sums() {
#define PT_FILM_ADDRESS(name, kept) &name,
    return {PT_FILM_SUMS(PT_FILM_ADDRESS)};
  }
  std::array<const std::vector<double>*, kSums> sums() const { return {PT_FILM_SUMS(PT_FILM_ADDRESS)}; }
#undef PT_FILM_ADDRESS
  size_t pixels() const { return n.size(); }
  void add(uint32_t p, const Vec3& L) { add_run(p, &L, 1); }
  /// Samples L[0, count) of pixel p in order: the sums add() makes sample by sample, held in
  /// registers over the run instead of a load and store of each sum per sample.
  void add_run(uint32_t p, const Vec3* L, size_t count) {
    double r = sum_r[p], g = sum_g[p], b = sum_b[p];
    for (size_t k = 0; k < count; ++k) r += L[k].x, g += L[k].y, b += L[k].z;
    sum_r[p] = r, sum_g[p] = g, sum_b[p] = b;
    n[p] += uint32_t(count);
    if (rgb_moments) {
      double r2 = sum_r2[p], g2 = sum_g2[p], b2 = sum_b2[p];
      for (size_t k = 0; k < count; ++k) r2 += double(L[k].x) * L[k].x, g2 += double(L[k].y) * L[k].y, b2 += double(L[k].z) * L[k].z;
      sum_r2[p] = r2, sum_g2[p] = g2, sum_b2[p] = b2;
    }
    if (!moments) return;
    double y = sum_y[p], y2 = sum_y2[p];
    for (size_t k = 0; k < count; ++k) {
      const double l = luminance(L[k]);
      y += l;
      y2 += l * l;
    }
    sum_y[p] = y, sum_y2[p] = y2;
  }
  Vec3 mean(uint32_t p) const {
    if (n[p] == 0) return Vec3(0.f);
    double inv = 1.0 / n[p];
    return Vec3(float(sum_r[p] * inv), float(sum_g[p] * inv), float(sum_b[p] * inv));
  }
  /// Expected relMSE of this pixel's mean, times its sample count: the sum over channels of the
  /// sample variance over (mean^2 + 0.01), divided by 3 (the relMSE of src/render/error_metrics.cpp,
  /// estimated from the pixel's own samples). Needs rgb_moments and n >= 2.
  double relative_variance(uint32_t p) const {
    const uint32_t k = n[p];
    if (k < 2) return 0.0;
    const double inv = 1.0 / k;
    auto term = [&](double s, double s2) {
      const double mu = s * inv;
      return std::max(0.0, (s2 - k * mu * mu) / double(k - 1)) / (mu * mu + kRelMseEpsilon);
    };
    return (term(sum_r[p], sum_r2[p]) + term(sum_g[p], sum_g2[p]) + term(sum_b[p], sum_b2[p])) / 3.0;
  }
  /// The course's convergence test: 1.96 sigma / sqrt(n) <= tol * mean illuminance.
  bool converged(uint32_t p, float tol) const {
    uint32_t k = n[p];
    if (k < 2) return false;
    double mu = sum_y[p] / k;
    double var = std::max(0.0, (sum_y2[p] - k * mu * mu) / double(k - 1));
    return 1.96 * std::sqrt(var / k) <= double(tol) * mu;
  }
};

/// The course's sample-rate colours: blue at 0, green at 0.5, red at 1, linear in between.
inline Vec3 rate_colour(float rate) {
  rate = std::fmin(1.f, std::fmax(0.f, rate));
  if (rate <= 0.5f) {
    const float t = rate / 0.5f;
    return Vec3(0.f, t, 1.f - t);
  }
  const float t = (rate - 0.5f) / 0.5f;
  return Vec3(t, 1.f - t, 0.f);
}

}  // namespace pt
