#include "render/stages.hpp"

namespace pt {

void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays,
                     TraceCounters& c) {
  hits.clear();
  hits.reserve_slots(rays.size());
  // Camera rays of neighbouring pixels and samples are coherent: packets (unless --packets off).
  // Bounce rays go to the tree's incoherent kernel (streams or one ray at a time).
  for_each_ray_chunk(rays, [&](size_t, size_t m, const Ray* r) {
    Hit h[kRayChunk];
    if (!camera_rays) {
      ctx.accel->closest_many(r, m, h, c);
      c.bounce_rays += m;
    } else if (ctx.settings->packets) {
      trace_closest_camera_packet(ctx, r, m, h, c);
    } else {
      for (size_t j = 0; j < m; ++j) h[j] = trace_closest(ctx, r[j], true, c);
    }
    for (size_t j = 0; j < m; ++j) {
      const size_t k = hits.grow_one();
      hits.t[k] = h[j].t;
      hits.prim[k] = h[j].prim;
      hits.b1[k] = h[j].b1;
      hits.b2[k] = h[j].b2;
    }
  });
}

}  // namespace pt
