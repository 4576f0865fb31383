#include "render/stages.hpp"

namespace pt {

void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays,
                     TraceCounters& c) {
  hits.clear();
  hits.reserve_slots(rays.size());
  auto push = [&hits](const Hit& h) {
    const size_t k = hits.grow_one();
    hits.t[k] = h.t;
    hits.prim[k] = h.prim;
    hits.b1[k] = h.b1;
    hits.b2[k] = h.b2;
  };
  if (camera_rays && ctx.settings->packets) {
    // Camera rays of neighbouring pixels and samples are coherent: trace them as packets.
    for_each_ray_packet(rays, [&](size_t, size_t m, const Ray* r) {
      Hit h[Accel::kPacketRays];
      trace_closest_camera_packet(ctx, r, m, h, c);
      for (size_t j = 0; j < m; ++j) push(h[j]);
    });
    return;
  }
  if (camera_rays) {
    for (size_t i = 0; i < rays.size(); ++i) push(trace_closest(ctx, rays.ray(i), true, c));
    return;
  }
  // Bounce rays: incoherent, in chunks for the tree's kernel (streams or one ray at a time).
  for_each_ray_packet<kStreamChunk>(rays, [&](size_t, size_t m, const Ray* r) {
    Hit h[kStreamChunk];
    ctx.accel->closest_many(r, m, h, c);
    for (size_t j = 0; j < m; ++j) push(h[j]);
  });
  c.bounce_rays += rays.size();
}

}  // namespace pt
