#include "render/debug_modes.hpp"

#include "core/log.hpp"
#include "render/shade_vertex.hpp"

#include <algorithm>

namespace pt {

void debug_tile(const StageContext& ctx, const Tile& t, RgbImage& img, std::vector<float>& cost, TraceCounters& c) {
  const RenderSettings& S = *ctx.settings;
  for (int y = t.y0; y < t.y1; ++y)
    for (int x = t.x0; x < t.x1; ++x) {
      const uint32_t pixel = uint32_t(y) * uint32_t(S.width) + uint32_t(x);
      Vec3 sum(0.f);
      float csum = 0.f;
      for (int s = 0; s < S.spp; ++s) {
        const Ray r = camera_ray(ctx, pixel, uint32_t(s));
        const uint64_t before = c.nodes_visited + c.prim_tests;
        const Hit h = ctx.accel->closest(r, c);
        ++c.camera_rays;
        csum += float(c.nodes_visited + c.prim_tests - before);
        if (h.valid()) sum += surface_point(*ctx.scene, r, h).ns * 0.5f + Vec3(0.5f);
      }
      img.at(x, y) = sum / float(S.spp);
      cost[pixel] = csum / float(S.spp);
    }
}

void bvh_cost_map(const std::vector<float>& cost, RgbImage& img) {
  float mx = 0.f;
  double mean = 0;
  for (float v : cost) {
    mx = std::max(mx, v);
    mean += v;
  }
  mean /= double(std::max<size_t>(1, cost.size()));
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const float v = mx > 0 ? cost[size_t(y) * size_t(img.width) + size_t(x)] / mx : 0.f;
      const float s4 = v * 4.f;
      img.at(x, y) = s4 < 1 ? Vec3(0, s4, 1) : s4 < 2 ? Vec3(0, 1, 2 - s4) : s4 < 3 ? Vec3(s4 - 2, 1, 0) : Vec3(1, 4 - s4, 0);
    }
  log_line("BVH cost map: blue = 0, cyan = %.0f, green = %.0f, yellow = %.0f, red = %.0f node visits + primitive tests per camera ray (mean %.1f)",
           mx * 0.25f, mx * 0.5f, mx * 0.75f, mx, mean);
}

}  // namespace pt
