#include "render/stages.hpp"

namespace pt {

void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays,
                     TraceCounters& c) {
  hits.clear();
  hits.reserve_slots(rays.size());
  const size_t n = rays.size();
  if (camera_rays && ctx.settings->packets) {
    // Camera rays of neighbouring pixels and samples are coherent: trace them as packets.
    for_each_ray_packet(rays, [&](size_t, size_t m, const Ray* r) {
      Hit h[Accel::kPacketRays];
      trace_closest_camera_packet(ctx, r, m, h, c);
      for (size_t j = 0; j < m; ++j) {
        const size_t k = hits.grow_one();
        hits.t[k] = h[j].t;
        hits.prim[k] = h[j].prim;
        hits.b1[k] = h[j].b1;
        hits.b2[k] = h[j].b2;
      }
    });
    return;
  }
  for (size_t i = 0; i < n; ++i) {
    const Hit h = trace_closest(ctx, rays.ray(i), camera_rays, c);
    const size_t k = hits.grow_one();
    hits.t[k] = h.t;
    hits.prim[k] = h.prim;
    hits.b1[k] = h.b1;
    hits.b2[k] = h.b2;
  }
}

}  // namespace pt
