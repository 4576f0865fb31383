#include "render/error_metrics.hpp"

#include "core/hash.hpp"
#include "render/render_key.hpp"

#include "render/film.hpp"

#include <cstdio>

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
      rel += d * d / (r * r + kRelMseEpsilon);
      ae += std::fabs(d);
    }
  const double k = 1.0 / double(3 * n);
  e.rmse = std::sqrt(se * k);
  e.relmse = rel * k;
  e.mae = ae * k;
  return e;
}

std::string reference_cache_key(const std::string& scene_bytes, const RenderSettings& s) {
  // FNV-1a 64 over the scene bytes and the settings that change the image.
  uint64_t h = fnv1a(scene_bytes);
  for (const auto& [flag, value] : image_settings(s)) h = fnv1a(flag + "=" + value + ";", h);
  char out[17];
  std::snprintf(out, sizeof out, "%016llx", (unsigned long long)h);
  return out;
}

}  // namespace pt
