// shade: the stage's queue outputs (emission at the camera hit, shadow rays per light sample, one
// continuation with the path state advanced).
#include "render/stage_resources.hpp"
#include "render/vertex_rules.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <random>

using namespace pt;

TEST_CASE("shade stage: emission at the camera hit, l shadow rays per light, one continuation") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(32, 24, 1);
  s.light_samples = 3;
  s.max_depth = 4;
  StageResources r(scene, s);
  PathQueue paths;
  RayQueue rays, next;
  HitQueue hits;
  ShadowQueue shadows;
  // Straight down onto the floor, and straight up into the emissive quad.
  for (int k = 0; k < 2; ++k) {
    const size_t i = paths.start(uint32_t(k), 0);
    Ray ray;
    ray.o = Vec3(0.1f, 1.f, 0.1f);
    ray.d = k == 0 ? Vec3(0, -1, 0) : Vec3(0, 1, 0);
    rays.push(ray, uint32_t(i));
  }
  TraceCounters c;
  intersect_stage(r.context(), rays, hits, true, c);
  shade_stage(r.context(), rays, hits, paths, next, shadows);
  CHECK(paths.radiance(0).x == 0.f);
  CHECK(paths.radiance(1).x == doctest::Approx(12.f));  // the quad's radiance, seen by a camera ray
  CHECK(shadows.size() == 3);                           // the floor: 3 samples of the one area light; the quad: no BSDF
  for (size_t i = 0; i < shadows.size(); ++i) CHECK(shadows.path[i] == 0u);
  REQUIRE(next.size() == 1);
  CHECK(next.path[0] == 0u);
  CHECK(paths.depth[0] == 1);
  CHECK(paths.beta(0).x == doctest::Approx(0.75f));  // white floor albedo
  CHECK(next.ray(0).d.y > 0.f);
}
