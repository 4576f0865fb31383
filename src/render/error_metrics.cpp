#include "render/error_metrics.hpp"

namespace pt {

ImageError image_error(const RgbImage& x, const RgbImage& ref) {
  ImageError e;
  const size_t n = x.px.size();
  if (n == 0 || ref.px.size() != n) return e;
  double se = 0, rel = 0, ae = 0;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) {
      const double d = double(x.px[i][c]) - double(ref.px[i][c]);
      const double r = ref.px[i][c];
      se += d * d;
      rel += d * d / (r * r + 0.01);
      ae += std::fabs(d);
    }
  const double k = 1.0 / double(3 * n);
  e.rmse = std::sqrt(se * k);
  e.relmse = rel * k;
  e.mae = ae * k;
  return e;
}

}  // namespace pt
