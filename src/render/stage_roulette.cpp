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
  float *ox = next.ox.data(), *oy = next.oy.data(), *oz = next.oz.data(), *dx = next.dx.data(), *dy = next.dy.data(), *dz = next.dz.data(),
        *tmax = next.tmax.data();
  uint32_t* path = next.path.data();
  float *beta_r = paths.beta_r.data(), *beta_g = paths.beta_g.data(), *beta_b = paths.beta_b.data();
  size_t kept = 0;
  for (size_t i0 = 0; i0 < n; i0 += kRayChunk) {
    const size_t m = std::min(kRayChunk, n - i0);
    bool any = false;
    for (size_t j = 0; j < m; ++j) {
      const uint32_t p = path[i0 + j];
      depth[j] = paths.depth[p];
      q[j] = survival_probability(settings, int(depth[j]), Vec3(beta_r[p], beta_g[p], beta_b[p]));
      any |= q[j] < 1.f;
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
      if (plays & survives) {
        beta_r[p] = beta_r[p] / q[j];
        beta_g[p] = beta_g[p] / q[j];
        beta_b[p] = beta_b[p] / q[j];
      }
      ox[kept] = ox[i], oy[kept] = oy[i], oz[kept] = oz[i];
      dx[kept] = dx[i], dy[kept] = dy[i], dz[kept] = dz[i];
      tmax[kept] = tmax[i];
      path[kept] = p;
      kept += survives;
    }
  }
  next.count = kept;
}

}  // namespace pt
