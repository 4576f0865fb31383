#include "render/shade_vertex.hpp"

namespace pt {

void shadow_stage(const StageContext& ctx, const ShadowQueue& shadows, PathQueue& paths, TraceCounters& c) {
  const size_t n = shadows.size();
  const bool probes = ctx.settings->hemisphere;
  for (size_t i = 0; i < n; ++i) {
    const Ray r = shadows.ray(i);
    if (probes) {
      Hit h = ctx.accel->closest(r, c);
      Vec3 Le = probe_radiance(ctx, r, h);
      if (max_component(Le) > 0.f) paths.add_radiance(shadows.path[i], shadows.contrib(i) * Le);
    } else if (!ctx.accel->occluded(r, c)) {
      paths.add_radiance(shadows.path[i], shadows.contrib(i));
    }
  }
  c.shadow_rays += n;
}

}  // namespace pt
