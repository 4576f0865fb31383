#include "render/shade_vertex.hpp"

namespace pt {

void shadow_stage(const StageContext& ctx, const ShadowQueue& shadows, PathQueue& paths, TraceCounters& c) {
  const size_t n = shadows.size();
  for (size_t i = 0; i < n; ++i) {
    const Vec3 add = trace_shadow_entry(ctx, shadows.ray(i), shadows.contrib(i), c);
    if (max_component(add) > 0.f) paths.add_radiance(shadows.path[i], add);
  }
  c.shadow_rays += n;
}

}  // namespace pt
