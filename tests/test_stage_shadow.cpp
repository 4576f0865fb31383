// shadow: occluded and free cases; -H probes find the light.
#include "render/stage_resources.hpp"
#include "render/shade_vertex.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("shadow stage adds the contribution only when unoccluded") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(32, 24, 1);
  StageResources r(scene, s);
  PathQueue paths;
  for (int k = 0; k < 2; ++k) {
    paths.start(uint32_t(k), 0);
  }
  ShadowQueue q;
  Ray free_ray, blocked;
  free_ray.o = Vec3(0.f, 1.f, 0.f);   // box centre, straight up toward the light: nothing between
  free_ray.d = Vec3(0, 1, 0);
  free_ray.tmax = 0.98f;
  blocked.o = Vec3(-0.45f, 1.2f, -0.3f);  // above sphere A, looking down through it
  blocked.d = Vec3(0, -1, 0);
  blocked.tmax = 1.1f;
  q.push(free_ray, 0, Vec3(1, 2, 3));
  q.push(blocked, 1, Vec3(5, 5, 5));
  TraceCounters c;
  shadow_stage(r.context(), q, paths, c);
  CHECK(paths.radiance(0) == Vec3(1, 2, 3));
  CHECK(paths.radiance(1) == Vec3(0.f));
  CHECK(c.shadow_rays == 2);
}

TEST_CASE("hemisphere probes: the area light's radiance when the probe reaches it") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(32, 24, 1);
  s.hemisphere = true;
  StageResources r(scene, s);
  PathQueue paths;
  for (int k = 0; k < 2; ++k) {
    paths.start(uint32_t(k), 0);
  }
  ShadowQueue q;
  Ray up, side;
  up.o = Vec3(0.f, 1.f, 0.f);
  up.d = Vec3(0, 1, 0);
  side.o = Vec3(0.f, 1.f, 0.f);
  side.d = Vec3(1, 0, 0);
  q.push(up, 0, Vec3(0.5f));
  q.push(side, 1, Vec3(0.5f));
  TraceCounters c;
  shadow_stage(r.context(), q, paths, c);
  CHECK(paths.radiance(0).x == doctest::Approx(6.f));  // 0.5 x radiance 12 (the rectangle, not the quad)
  CHECK(paths.radiance(1).x == 0.f);                    // a wall
}
