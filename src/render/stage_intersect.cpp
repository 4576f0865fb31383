#include "render/stages.hpp"

namespace pt {

void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays, TraceCounters& c) {
  hits.clear();
  hits.reserve_slots(rays.size());
  // Camera rays of neighbouring pixels and samples are coherent: packets (unless --packets off).
  // Bounce rays go to the tree's incoherent kernel (streams or one ray at a time).
  for_each_ray_chunk(rays, [&](size_t, size_t m, const Ray* r) {
    Hit h[kRayChunk];
    if (!camera_rays) {
      ctx.tree.closest_many(r, m, h, c);
      c.bounce_rays += m;
    } else if (ctx.settings->packets) {
      trace_closest_camera_packet(ctx, r, m, h, c);
    } else {
      for (size_t j = 0; j < m; ++j) h[j] = trace_closest(ctx, r[j], true, c);
    }
    // Reserved above: the answers go straight into the rows (no capacity check per hit, and the
    // rows' pointers loaded once).
    const size_t k0 = hits.count;
    hits.count += m;
    float* __restrict t = hits.t.data() + k0;
    uint32_t* __restrict prim = hits.prim.data() + k0;
    float* __restrict b1 = hits.b1.data() + k0;
    float* __restrict b2 = hits.b2.data() + k0;
    for (size_t j = 0; j < m; ++j) {
      t[j] = h[j].t;
      prim[j] = h[j].prim;
      b1[j] = h[j].b1;
      b2[j] = h[j].b2;
    }
  });
}

}  // namespace pt
