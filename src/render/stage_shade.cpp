#include "render/shade_vertex.hpp"

#include <algorithm>

namespace pt {

namespace {
/// Entries whose random numbers are drawn together (sobol_get2_many), then shaded one by one.
constexpr size_t kShadeChunk = 256;

/// The batch of random numbers: rows of kShadeChunk floats (shade_vertex's `numbers` layout).
struct ShadeScratch {
  std::vector<uint32_t> pixel, sample, bounce;
  std::vector<float> rows;
};

/// sample_cosine_hemisphere of n pairs, in a loop the compiler vectorizes.
void cosine_directions(const float* __restrict u1, const float* __restrict u2, size_t n, float* __restrict x,
                       float* __restrict y, float* __restrict z) {
  for (size_t i = 0; i < n; ++i) {
    const Vec3 l = sample_cosine_hemisphere(u1[i], u2[i]);
    x[i] = l.x;
    y[i] = l.y;
    z[i] = l.z;
  }
}
}  // namespace

void shade_stage(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths,
                 RayQueue& next, ShadowQueue& shadows) {
  next.clear();
  shadows.clear();
  const RenderSettings& S = *ctx.settings;
  const size_t n = rays.size();
  // Sobol numbers of light sampling (not -H) and the BSDF, drawn in vectorized batches.
  size_t light_pairs = 0;
  for (const LightUnit& u : ctx.lights->units) light_pairs += size_t(u.samples);
  const bool batch = S.sampler == SamplerKind::Sobol && !S.hemisphere;
  thread_local ShadeScratch scratch;
  if (batch) {
    scratch.pixel.resize(kShadeChunk);
    scratch.sample.resize(kShadeChunk);
    scratch.bounce.resize(kShadeChunk);
    scratch.rows.resize((kRowLight + 2 * light_pairs) * kShadeChunk);
  }
  for (size_t i0 = 0; i0 < n; i0 += kShadeChunk) {
    const size_t m = std::min(kShadeChunk, n - i0);
    float* rows = scratch.rows.data();
    if (batch) {
      for (size_t j = 0; j < m; ++j) {
        const uint32_t p = rays.path[i0 + j];
        scratch.pixel[j] = paths.pixel[p];
        scratch.sample[j] = paths.sample[p];
        scratch.bounce[j] = paths.depth[p];
      }
      sobol_get2_many(S.seed, scratch.pixel.data(), scratch.sample.data(), scratch.bounce.data(), kSlotBsdf0, m, rows,
                      rows + kShadeChunk);
      cosine_directions(rows + kRowBsdfU * kShadeChunk, rows + kRowBsdfV * kShadeChunk, m, rows + kRowCosX * kShadeChunk,
                        rows + kRowCosY * kShadeChunk, rows + kRowCosZ * kShadeChunk);
      for (size_t k = 0; k < light_pairs; ++k)
        sobol_get2_many(S.seed, scratch.pixel.data(), scratch.sample.data(), scratch.bounce.data(),
                        uint32_t(kSlotLightBase + 3 * k), m, rows + (kRowLight + 2 * k) * kShadeChunk,
                        rows + (kRowLight + 1 + 2 * k) * kShadeChunk);
    }
    for (size_t j = 0; j < m; ++j) {
      const size_t i = i0 + j;
      const uint32_t p = rays.path[i];
      const Ray r = rays.ray(i);
      const Hit h{hits.t[i], hits.prim[i], hits.b1[i], hits.b2[i]};
      shade_vertex(
          ctx, r, h, p, paths, [&](const Ray& sr, const Vec3& c) { shadows.push(sr, p, c); },
          [&](const Ray& nr) { next.push(nr, p); }, batch ? rows + j : nullptr, kShadeChunk);
    }
  }
}

}  // namespace pt
