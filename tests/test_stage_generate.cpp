// generate: ray count, pixel coverage, uniform sub-pixel offsets.
#include "render/stage_resources.hpp"
#include "render/vertex_rules.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {
/// Where a camera ray crosses the sensor, in pixel units (x right, y down).
Vec2 pixel_of(const Camera& c, const Ray& r, int w, int h) {
  Vec3 l = glm::transpose(c.c2w) * r.d;
  float sx = (l.x / -l.z / c.tan_half_h + 1.f) * 0.5f, sy = (l.y / -l.z / c.tan_half_v + 1.f) * 0.5f;
  return Vec2(sx * float(w), (1.f - sy) * float(h));
}
}  // namespace

TEST_CASE("generate: one path and ray per (pixel, sample), each inside its pixel") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(40, 30, 8);
  StageResources r(scene, s);
  std::vector<uint32_t> pixels = {0, 1, 41, 1199, 600};
  PathQueue paths;
  RayQueue rays;
  generate_stage(r.context(), pixels, 3, 8, paths, rays);
  REQUIRE(paths.size() == pixels.size() * 8);
  REQUIRE(rays.size() == paths.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    const uint32_t p = rays.path[i];
    CHECK(p == i);
    CHECK(paths.pixel[p] == pixels[i / 8]);
    CHECK(paths.sample[p] == 3 + i % 8);
    CHECK(paths.depth[p] == 0);
    Ray ray = rays.ray(i);
    CHECK(glm::length(ray.d) == doctest::Approx(1).epsilon(1e-5));
    Vec2 px = pixel_of(r.camera(), ray, s.width, s.height);
    const uint32_t pix = paths.pixel[p];
    CHECK(px.x >= float(pix % 40) - 1e-3f);
    CHECK(px.x <= float(pix % 40 + 1) + 1e-3f);
    CHECK(px.y >= float(pix / 40) - 1e-3f);
    CHECK(px.y <= float(pix / 40 + 1) + 1e-3f);
  }
}

TEST_CASE("generate: sub-pixel offsets are uniform (chi-square over 4x4 cells)") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(40, 30, 1);
  StageResources r(scene, s);
  const uint32_t pixel = 455, n = 16000;
  PathQueue paths;
  RayQueue rays;
  generate_stage(r.context(), {pixel}, 0, n, paths, rays);
  int bins[16] = {};
  for (size_t i = 0; i < rays.size(); ++i) {
    Vec2 px = pixel_of(r.camera(), rays.ray(i), s.width, s.height);
    float fx = px.x - float(pixel % 40), fy = px.y - float(pixel / 40);
    int bx = std::min(3, std::max(0, int(fx * 4))), by = std::min(3, std::max(0, int(fy * 4)));
    ++bins[by * 4 + bx];
  }
  double chi2 = 0, expect = n / 16.0;
  for (int b : bins) chi2 += (b - expect) * (b - expect) / expect;
  // 15 degrees of freedom: P(chi2 > 37.7) = 0.001.
  MESSAGE("chi2 = " << chi2 << " (15 dof)");
  CHECK(chi2 < 37.7);
}
