#include "render/shade_vertex.hpp"

namespace pt {

void shade_stage(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths,
                 RayQueue& next, ShadowQueue& shadows) {
  next.clear();
  shadows.clear();
  const size_t n = rays.size();
  for (size_t i = 0; i < n; ++i) {
    const uint32_t p = rays.path[i];
    const Ray r = rays.ray(i);
    const Hit h{hits.t[i], hits.prim[i], hits.b1[i], hits.b2[i]};
    shade_vertex(
        ctx, r, h, p, paths, [&](const Ray& sr, const Vec3& c) { shadows.push(sr, p, c); },
        [&](const Ray& nr) { next.push(nr, p); });
  }
}

}  // namespace pt
