// roulette: each continuation ray's path survives with probability q (survival_probability)
// and then carries beta / q, or ends here. In chunks: the probabilities and the numbers over the
// chunk (the Sobol numbers vectorized), then the survivors compacted in order.
#include "render/vertex_rules.hpp"

#include <algorithm>

namespace pt {

void roulette_stage(const StageContext& ctx, RayQueue& next, PathQueue& paths) {
  const RenderSettings& settings = *ctx.settings;
  const size_t n = next.size();
  float q[kRayChunk], u[kRayChunk];
  uint32_t pixel[kRayChunk], sample[kRayChunk], depth[kRayChunk];
  const uint32_t* path = next.path.data();
  size_t kept = 0;
  for (size_t i0 = 0; i0 < n; i0 += kRayChunk) {
    const size_t m = std::min(kRayChunk, n - i0);
    bool any = false;
    for (size_t j = 0; j < m; ++j) {
      const uint32_t p = path[i0 + j];
      depth[j] = paths.depth[p];
      q[j] = survival_probability(settings, int(depth[j]), paths.beta(p));
      any |= q[j] < 1.f;
    }
    if (!any && kept == i0) {  // no ray plays and none has ended before: the chunk stays in place
      kept += m;
      continue;
    }
    if (any) {
      for (size_t j = 0; j < m; ++j) {
        pixel[j] = paths.pixel[path[i0 + j]];
        sample[j] = paths.sample[path[i0 + j]];
      }
      if (settings.sampler == SamplerKind::Sobol)
        sobol_get1_many(settings.seed, pixel, sample, depth, kSlotRoulette, m, u);
      else
        for (size_t j = 0; j < m; ++j)
          u[j] = PixelSampler::make(settings.sampler, settings.seed, pixel[j], sample[j]).get1(depth[j], kSlotRoulette);
    }
    // Survivors move down to kept (branch-free); those that play and win carry beta / q.
    for (size_t j = 0; j < m; ++j) {
      const size_t i = i0 + j;
      const uint32_t p = path[i];
      const bool plays = q[j] < 1.f;
      const bool survives = !plays || u[j] < q[j];
      if (plays & survives) paths.set_beta(p, paths.beta(p) / q[j]);
      next.move_element(i, kept);
      kept += survives;
    }
  }
  next.count = kept;
}

}  // namespace pt
