#include "render/vertex_rules.hpp"

namespace pt {

void shadow_stage(const StageContext& ctx, const ShadowQueue& shadows, PathQueue& paths, TraceCounters& c, bool coherent) {
  // Light samples of camera-ray hits of neighbouring pixels are coherent: packets with
  // --packets camera+shadow. Other light samples and -H probes go to the tree's incoherent
  // kernel (streams or one ray at a time).
  const bool packets = coherent && ctx.settings->shadow_packets;
  // Adds contribution(j) of the chunk's entries i + j to their paths. A path's light samples (and
  // probes) are queued one after another: its radiance stays in registers over the run, the same
  // additions in the same order as one add_radiance per sample.
  auto add = [&](size_t i, size_t m, auto&& contribution) {
    for (size_t j = 0; j < m;) {
      const uint32_t p = shadows.path[i + j];
      Vec3 L = paths.radiance(p);
      bool lit = false;
      for (; j < m && shadows.path[i + j] == p; ++j) {
        const Vec3 v = contribution(j);
        if (!any_positive(v)) continue;
        L += v;
        lit = true;
      }
      if (lit) paths.set_radiance(p, L);
    }
  };
  for_each_ray_chunk(shadows, [&](size_t i, size_t m, const Ray* r) {
    if (ctx.settings->hemisphere) {
      Hit h[kRayChunk];
      ctx.tree.closest_many(r, m, h, c);
      add(i, m, [&](size_t j) { return probe_contribution(ctx, r[j], h[j], shadows.contrib(i + j)); });
      return;
    }
    uint8_t occ[kRayChunk];
    if (packets)
      ctx.tree.occluded_packet(r, m, occ, c);
    else
      ctx.tree.occluded_many(r, m, occ, c);
    add(i, m, [&](size_t j) { return occ[j] ? Vec3(0.f) : shadows.contrib(i + j); });
  });
  c.shadow_rays += shadows.size();
}

}  // namespace pt
