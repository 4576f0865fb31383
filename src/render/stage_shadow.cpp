#include "render/shade_vertex.hpp"

namespace pt {

void shadow_stage(const StageContext& ctx, const ShadowQueue& shadows, PathQueue& paths, TraceCounters& c, bool coherent) {
  const size_t n = shadows.size();
  if (coherent && ctx.settings->shadow_packets && !ctx.settings->hemisphere) {
    // Light samples from camera-ray hits of neighbouring pixels: packets (Accel::occluded_packet).
    for_each_ray_packet(shadows, [&](size_t i, size_t m, const Ray* r) {
      uint8_t occ[Accel::kPacketRays];
      ctx.accel->occluded_packet(r, m, occ, c);
      for (size_t j = 0; j < m; ++j)
        if (!occ[j]) {
          const Vec3 add = shadows.contrib(i + j);
          if (max_component(add) > 0.f) paths.add_radiance(shadows.path[i + j], add);
        }
    });
    c.shadow_rays += n;
    return;
  }
  for (size_t i = 0; i < n; ++i) {
    const Vec3 add = trace_shadow_entry(ctx, shadows.ray(i), shadows.contrib(i), c);
    if (max_component(add) > 0.f) paths.add_radiance(shadows.path[i], add);
  }
  c.shadow_rays += n;
}

}  // namespace pt
