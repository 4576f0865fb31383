#pragma once
// Warps from [0,1)^2 to directions and points, each with its pdf.
#include "core/batch_math.hpp"
#include "core/math.hpp"

#include <algorithm>

namespace pt {

/// Cosine-weighted hemisphere around +z (Malley's method): pdf = cos(theta) / pi.
inline Vec3 sample_cosine_hemisphere(float u1, float u2) {
  float s, c;
  sincos_2pi(u2, s, c);
  const float r = std::sqrt(u1), z2 = 1.f - u1;
  return Vec3(r * c, r * s, std::sqrt(z2 > 0.f ? z2 : 0.f));
}
inline float cosine_hemisphere_pdf(float cos_theta) { return cos_theta > 0.f ? cos_theta * kInvPi : 0.f; }

/// Uniform hemisphere around +z: pdf = 1 / (2 pi).
inline Vec3 sample_uniform_hemisphere(float u1, float u2) {
  float s, c;
  sincos_2pi(u2, s, c);
  const float z = u1, r2 = 1.f - z * z, r = std::sqrt(r2 > 0.f ? r2 : 0.f);
  return Vec3(r * c, r * s, z);
}
inline constexpr float kUniformHemispherePdf = 0.5f * kInvPi;

/// Uniform point on a disk of radius 1 (concentric map, Shirley & Chiu 1997).
inline Vec2 sample_concentric_disk(float u1, float u2) {
  float a = 2.f * u1 - 1.f, b = 2.f * u2 - 1.f;
  if (a == 0.f && b == 0.f) return Vec2(0.f);
  float r, theta;
  if (std::fabs(a) > std::fabs(b)) {
    r = a;
    theta = (kPi / 4.f) * (b / a);
  } else {
    r = b;
    theta = kPi / 2.f - (kPi / 4.f) * (a / b);
  }
  return Vec2(r * std::cos(theta), r * std::sin(theta));
}

/// Uniform barycentrics on a triangle: b0 = 1 - sqrt(u1), b1 = sqrt(u1) (1 - u2), b2 = sqrt(u1) u2.
inline void sample_triangle(float u1, float u2, float& b1, float& b2) {
  float s = std::sqrt(u1);
  b1 = s * (1.f - u2);
  b2 = s * u2;
}

/// Offset in [-0.75, 0.75] pixels distributed as the 1.5 px Blackman-Harris window (the
/// separable filter Cycles uses by default), by inverting its tabulated CDF.
struct BlackmanHarrisTable {
  static constexpr int kN = 1024;
  float inv_cdf[kN + 1];
  BlackmanHarrisTable() {
    const int m = 4096;
    double cdf[m + 1];
    cdf[0] = 0;
    for (int i = 0; i < m; ++i) {
      double x = (i + 0.5) / m;  // position across the window, 0..1
      double a = 2 * 3.14159265358979323846 * x;
      cdf[i + 1] = cdf[i] + std::fmax(0.0, 0.35875 - 0.48829 * std::cos(a) + 0.14128 * std::cos(2 * a) - 0.01168 * std::cos(3 * a));
    }
    int j = 0;
    for (int k = 0; k <= kN; ++k) {
      double target = cdf[m] * k / kN;
      while (j < m && cdf[j + 1] < target) ++j;
      double f = cdf[j + 1] > cdf[j] ? (target - cdf[j]) / (cdf[j + 1] - cdf[j]) : 0.0;
      inv_cdf[k] = float(((j + f) / m - 0.5) * 1.5);
    }
  }
  float sample(float u) const {
    float x = u * kN;
    int i = std::min(kN - 1, int(x));
    float f = x - float(i);
    return inv_cdf[i] + f * (inv_cdf[i + 1] - inv_cdf[i]);
  }
};
inline const BlackmanHarrisTable& blackman_harris_table() {
  static const BlackmanHarrisTable t;
  return t;
}

/// Sample of the density on [0,1] proportional to (1 - x) a + x b (a, b >= 0, a + b > 0), by
/// the inverse CDF in the form without cancellation when a ~ b (Pharr, Jakob, Humphreys 2023,
/// pbrt-v4 SampleLinear); branch-free.
inline float sample_linear(float u, float a, float b) {
  const float x = u * (a + b) / (a + std::sqrt((1.f - u) * a * a + u * b * b));
  // Selects, not std::fmin (a libm call, which would stop the shade batches' vectorization).
  const float safe = (u == 0.f) | !(x == x) ? 0.f : x;
  return safe < 0x1.fffffep-1f ? safe : 0x1.fffffep-1f;
}

/// Sample (x, y) of the density on [0,1]^2 proportional to the bilinear interpolation of corner
/// weights w[0] at (0,0), w[1] at (1,0), w[2] at (0,1), w[3] at (1,1), all > 0 (pbrt-v4
/// SampleBilinear): y from its marginal, then x given y.
inline void sample_bilinear(float u1, float u2, const float w[4], float& x, float& y) {
  y = sample_linear(u2, w[0] + w[1], w[2] + w[3]);
  x = sample_linear(u1, (1.f - y) * w[0] + y * w[2], (1.f - y) * w[1] + y * w[3]);
}

/// Its density at (x, y).
inline float bilinear_pdf(float x, float y, const float w[4]) {
  const float sum = w[0] + w[1] + w[2] + w[3];
  const float b = (1.f - x) * (1.f - y) * w[0] + x * (1.f - y) * w[1] + (1.f - x) * y * w[2] + x * y * w[3];
  return 4.f * b / sum;
}

/// Local frame to world around unit n.
PT_FORCEINLINE Vec3 to_world(const Vec3& local, const Vec3& n) {
  Vec3 t, b;
  make_frame(n, t, b);
  return local.x * t + local.y * b + local.z * n;
}

}  // namespace pt
