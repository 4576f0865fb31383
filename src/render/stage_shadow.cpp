#include "render/shade_vertex.hpp"

namespace pt {

void shadow_stage(const StageContext& ctx, const ShadowQueue& shadows, PathQueue& paths, TraceCounters& c, bool coherent) {
  // Light samples of camera-ray hits of neighbouring pixels are coherent: packets with
  // --packets camera+shadow. Other light samples and -H probes go to the tree's incoherent
  // kernel (streams or one ray at a time).
  const bool packets = coherent && ctx.settings->shadow_packets;
  auto add = [&](size_t k, const Vec3& v) {
    if (any_positive(v)) paths.add_radiance(shadows.path[k], v);
  };
  for_each_ray_chunk(shadows, [&](size_t i, size_t m, const Ray* r) {
    if (ctx.ray_log)
      ctx.ray_log->add(ctx.settings->hemisphere ? RayLog::Query::ClosestMany
                       : packets                ? RayLog::Query::OccludedPacket
                                                : RayLog::Query::OccludedMany,
                       r, m);
    if (ctx.settings->hemisphere) {
      Hit h[kRayChunk];
      ctx.accel->closest_many(r, m, h, c);
      for (size_t j = 0; j < m; ++j) add(i + j, probe_contribution(ctx, r[j], h[j], shadows.contrib(i + j)));
      return;
    }
    uint8_t occ[kRayChunk];
    if (packets) ctx.accel->occluded_packet(r, m, occ, c);
    else ctx.accel->occluded_many(r, m, occ, c);
    // A path's light samples are queued one after another: its radiance stays in registers over
    // the run (the same additions in the same order as add_radiance one sample at a time).
    for (size_t j = 0; j < m;) {
      const uint32_t p = shadows.path[i + j];
      Vec3 L = paths.radiance(p);
      bool lit = false;
      for (; j < m && shadows.path[i + j] == p; ++j) {
        const Vec3 v = shadows.contrib(i + j);
        if (occ[j] || !any_positive(v)) continue;
        L += v;
        lit = true;
      }
      if (lit) paths.set_radiance(p, L);
    }
  });
  c.shadow_rays += shadows.size();
}

}  // namespace pt
