#include "render/shade_vertex.hpp"

namespace pt {

void generate_stage(const StageContext& ctx, const std::vector<uint32_t>& pixels, uint32_t sample_begin,
                    uint32_t sample_count, PathQueue& paths, RayQueue& rays) {
  paths.clear();
  rays.clear();
  const size_t total = pixels.size() * size_t(sample_count);
  paths.reserve_slots(total);
  rays.reserve_slots(total);
  for (uint32_t pixel : pixels) {
    for (uint32_t s = sample_begin; s < sample_begin + sample_count; ++s) {
      const size_t i = paths.grow_one();
      paths.beta_r[i] = paths.beta_g[i] = paths.beta_b[i] = 1.f;
      paths.L_r[i] = paths.L_g[i] = paths.L_b[i] = 0.f;
      paths.pixel[i] = pixel;
      paths.sample[i] = s;
      paths.depth[i] = 0;
      paths.specular[i] = 0;
      paths.bsdf_pdf[i] = 0.f;
      rays.push(camera_ray(ctx, pixel, s), uint32_t(i));
    }
  }
}

}  // namespace pt
