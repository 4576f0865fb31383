#pragma once
// Pixel accumulators in double (a million samples per pixel must not drift) plus the illuminance
// moments the adaptive stage needs.
#include "core/math.hpp"

#include <vector>

namespace pt {

struct Film {
  int width = 0, height = 0;
  std::vector<double> sum_r, sum_g, sum_b, sum_y, sum_y2;
  std::vector<uint32_t> n;
  bool moments = true;  ///< keep the illuminance moments (only the adaptive stage needs them)

  Film() = default;
  Film(int w, int h, bool with_moments = true) : width(w), height(h), moments(with_moments) {
    size_t np = size_t(w) * size_t(h);
    sum_r.assign(np, 0.0); sum_g.assign(np, 0.0); sum_b.assign(np, 0.0);
    sum_y.assign(np, 0.0); sum_y2.assign(np, 0.0);
    n.assign(np, 0u);
  }
  size_t pixels() const { return n.size(); }
  void add(uint32_t p, const Vec3& L) {
    sum_r[p] += L.x; sum_g[p] += L.y; sum_b[p] += L.z;
    ++n[p];
    if (!moments) return;
    double y = luminance(L);
    sum_y[p] += y;
    sum_y2[p] += y * y;
  }
  Vec3 mean(uint32_t p) const {
    if (n[p] == 0) return Vec3(0.f);
    double inv = 1.0 / n[p];
    return Vec3(float(sum_r[p] * inv), float(sum_g[p] * inv), float(sum_b[p] * inv));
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

}  // namespace pt
