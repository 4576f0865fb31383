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
  // Incoherent light samples or hemisphere probes, in chunks for the tree's kernel.
  for_each_ray_packet<kStreamChunk>(shadows, [&](size_t i, size_t m, const Ray* r) {
    if (ctx.settings->hemisphere) {
      Hit h[kStreamChunk];
      ctx.accel->closest_many(r, m, h, c);
      for (size_t j = 0; j < m; ++j) {
        const Vec3 Le = probe_radiance(ctx, r[j], h[j]);
        const Vec3 add = max_component(Le) > 0.f ? shadows.contrib(i + j) * Le : Vec3(0.f);
        if (max_component(add) > 0.f) paths.add_radiance(shadows.path[i + j], add);
      }
      return;
    }
    uint8_t occ[kStreamChunk];
    ctx.accel->occluded_many(r, m, occ, c);
    for (size_t j = 0; j < m; ++j) {
      if (occ[j]) continue;
      const Vec3 add = shadows.contrib(i + j);
      if (max_component(add) > 0.f) paths.add_radiance(shadows.path[i + j], add);
    }
  });
  c.shadow_rays += n;
}

}  // namespace pt
