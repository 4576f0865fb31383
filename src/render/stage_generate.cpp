#include "render/vertex_rules.hpp"

#include <algorithm>

namespace pt {

namespace {
/// Camera rays made together: their pixel offsets drawn by sobol_get2_many, then filtered and
/// turned into rays by pinhole_camera_ray (camera_ray's own) in one loop g++ vectorizes, so the
/// same bits. Thin-lens cameras and the random sampler take camera_ray one ray at a time.

template <bool BlackmanHarris>
void pinhole_rays(const Camera& cam, const float* __restrict fx, const float* __restrict fy, const float* __restrict jx,
                  const float* __restrict jy, size_t m, int width, int height, float* __restrict ox, float* __restrict oy,
                  float* __restrict oz, float* __restrict dx, float* __restrict dy, float* __restrict dz, float* __restrict tmax) {
  for (size_t j = 0; j < m; ++j) {
    const Ray r = pinhole_camera_ray(cam, width, height, BlackmanHarris, fx[j], fy[j], jx[j], jy[j]);
    store3(ox, oy, oz, j, r.o);
    store3(dx, dy, dz, j, r.d);
    tmax[j] = r.tmax;
  }
}
/// Paths of the pixels' samples, pixel-major: samples [first(k), first(k) + count(k)) of pixels[k].
template <class First, class Count>
size_t start_paths(const std::vector<uint32_t>& pixels, First first, Count count, PathQueue& paths, RayQueue& rays) {
  paths.clear();
  rays.clear();
  size_t total = 0;
  for (size_t k = 0; k < pixels.size(); ++k) total += count(k);
  paths.reserve_slots(total);
  rays.reserve_slots(total);
  paths.count = total;
  paths.reset(0, total);
  uint32_t* __restrict pixel = paths.pixel.data();
  uint32_t* __restrict sample = paths.sample.data();
  size_t i = 0;
  for (size_t k = 0; k < pixels.size(); ++k) {
    const uint32_t s0 = first(k), n = count(k), px = pixels[k];
    for (uint32_t j = 0; j < n; ++j, ++i) {
      pixel[i] = px;
      sample[i] = s0 + j;
    }
  }
  return total;
}

/// The camera rays of the started paths.
void camera_rays(const StageContext& ctx, const PathQueue& paths, size_t total, RayQueue& rays) {
  const RenderSettings& settings = *ctx.settings;
  if (settings.sampler != SamplerKind::Sobol || settings.lens_radius > 0.f) {
    for (size_t i = 0; i < total; ++i) rays.push(camera_ray(ctx, paths.pixel[i], paths.sample[i]), uint32_t(i));
    return;
  }
  rays.count = total;
  alignas(64) float jx[kRayChunk], jy[kRayChunk], fx[kRayChunk], fy[kRayChunk];
  alignas(64) uint32_t bounce[kRayChunk] = {};
  const uint32_t W = uint32_t(settings.width);
  for (size_t i0 = 0; i0 < total; i0 += kRayChunk) {
    const size_t m = std::min(kRayChunk, total - i0);
    sobol_get2_many(settings.seed, paths.pixel.data() + i0, paths.sample.data() + i0, bounce, kSlotPixelX, m, jx, jy);
    for (size_t j = 0; j < m; ++j) {
      const uint32_t p = paths.pixel[i0 + j];
      fx[j] = float(int(p % W));
      fy[j] = float(int(p / W));
      rays.path[i0 + j] = uint32_t(i0 + j);
    }
    auto* f = settings.filter == PixelFilter::BlackmanHarris ? &pinhole_rays<true> : &pinhole_rays<false>;
    f(*ctx.camera, fx, fy, jx, jy, m, settings.width, settings.height, rays.ox.data() + i0, rays.oy.data() + i0, rays.oz.data() + i0,
      rays.dx.data() + i0, rays.dy.data() + i0, rays.dz.data() + i0, rays.tmax.data() + i0);
  }
}
}  // namespace

void generate_stage(const StageContext& ctx, const std::vector<uint32_t>& pixels, uint32_t sample_begin, uint32_t sample_count,
                    PathQueue& paths, RayQueue& rays) {
  const size_t total = start_paths(
      pixels, [=](size_t) { return sample_begin; }, [=](size_t) { return sample_count; }, paths, rays);
  camera_rays(ctx, paths, total, rays);
}

void generate_stage(const StageContext& ctx, const std::vector<uint32_t>& pixels, const std::vector<uint32_t>& first,
                    const std::vector<uint32_t>& count, PathQueue& paths, RayQueue& rays) {
  const size_t total = start_paths(
      pixels, [&](size_t k) { return first[k]; }, [&](size_t k) { return count[k]; }, paths, rays);
  camera_rays(ctx, paths, total, rays);
}

}  // namespace pt
