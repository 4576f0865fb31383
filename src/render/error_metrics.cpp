#include "render/error_metrics.hpp"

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
  // FNV-1a 64 over the scene bytes and a canonical settings string.
  char settings[640];
  std::snprintf(settings, sizeof settings, "v9 env%d:%d mf%d os%d min%d pf%d area%d alloc%d mis%d sampler%d filter%d %dx%d s%d l%d m%d o%d H%d rr%d:%g:%d seed%llu fc%d look%d %g %g %g %g %g %g %g %g %g vfov%g b%g d%g",
                int(s.environment != nullptr), int(s.env_sampling), int(s.microfacet_sampling), int(s.one_sided_emitters),
                s.min_depth, int(s.point_falloff), int(s.area_product), int(s.allocate_error), int(s.mis), int(s.sampler), int(s.filter), s.width, s.height, s.spp, s.light_samples, s.max_depth, int(s.accumulate_bounces), int(s.hemisphere), int(s.rr),
                double(s.rr_termination), s.rr_min_depth, (unsigned long long)s.seed, int(s.camera.file_camera), int(s.camera.has_look),
                double(s.camera.look_from.x), double(s.camera.look_from.y), double(s.camera.look_from.z), double(s.camera.look_at.x),
                double(s.camera.look_at.y), double(s.camera.look_at.z), double(s.camera.up.x), double(s.camera.up.y), double(s.camera.up.z),
                double(s.camera.vfov), double(s.lens_radius), double(s.focal_distance));
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : scene_bytes) h = (h ^ c) * 1099511628211ULL;
  for (const char* p = settings; *p; ++p) h = (h ^ static_cast<unsigned char>(*p)) * 1099511628211ULL;
  char out[17];
  std::snprintf(out, sizeof out, "%016llx", (unsigned long long)h);
  return out;
}

}  // namespace pt
