// shadow: occluded and free cases; -H probes find the light.
#include "render/stage_resources.hpp"
#include "render/vertex_rules.hpp"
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
  free_ray.o = Vec3(0.f, 1.f, 0.f);  // box centre, straight up toward the light: nothing between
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

TEST_CASE("shadow stage: a path's run of samples adds up in queue order, as one add per sample") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(32, 24, 1);
  StageResources r(scene, s);
  PathQueue paths, reference;
  for (uint32_t k = 0; k < 3; ++k) {
    paths.start(k, 0);
    reference.start(k, 0);
    // Radiance already there: (1 + 1e8) + 1 - 1e8 is 0, 1 + (1e8 + 1 - 1e8) is 1.
    paths.set_radiance(k, Vec3(1.f));
    reference.set_radiance(k, Vec3(1.f));
  }
  Ray free_ray, blocked;
  free_ray.o = Vec3(0.f, 1.f, 0.f);
  free_ray.d = Vec3(0, 1, 0);
  free_ray.tmax = 0.98f;
  blocked.o = Vec3(-0.45f, 1.2f, -0.3f);
  blocked.d = Vec3(0, -1, 0);
  blocked.tmax = 1.1f;
  // Path 0: three free samples, one blocked, then path 1, then path 0 again (a second run); values
  // whose sum depends on the order of the additions.
  ShadowQueue q;
  const struct {
    uint32_t path;
    bool free;
    Vec3 c;
  } rows[] = {{0, true, Vec3(1e8f, 1.f, 3.f)}, {0, false, Vec3(7.f)}, {0, true, Vec3(1.f, 1e-8f, 1.f)}, {0, true, Vec3(-1e8f, 2.f, 0.f)},
              {1, true, Vec3(0.5f)},           {1, true, Vec3(0.f)},  {0, true, Vec3(0.25f)},           {2, false, Vec3(9.f)}};
  for (const auto& row : rows) {
    q.push(row.free ? free_ray : blocked, row.path, row.c);
    if (row.free && any_positive(row.c)) reference.add_radiance(row.path, row.c);
  }
  TraceCounters c;
  shadow_stage(r.context(), q, paths, c);
  for (uint32_t k = 0; k < 3; ++k) CHECK(paths.radiance(k) == reference.radiance(k));
  CHECK(paths.radiance(0).x == 0.25f);  // the additions' order kept
  CHECK(paths.radiance(2) == Vec3(1.f));
}

TEST_CASE("gather_rays gives each queued ray as Queue::ray does, for every chunk length") {
  ShadowQueue q;
  for (uint32_t i = 0; i < 11; ++i) {
    Ray ray;
    ray.o = Vec3(float(i), float(i) + 0.25f, -float(i));
    ray.d = Vec3(0.5f, -0.5f * float(i), 1.f + float(i));
    ray.tmax = 10.f + float(i);
    q.push(ray, i, Vec3(1.f));
  }
  for (size_t first = 0; first < 3; ++first)
    for (size_t m = 0; first + m <= q.size(); ++m) {
      Ray out[11];
      gather_rays(q, first, m, out);
      for (size_t j = 0; j < m; ++j) {
        const Ray want = q.ray(first + j);
        CHECK(out[j].o == want.o);
        CHECK(out[j].d == want.d);
        CHECK(out[j].tmin == 0.f);
        CHECK(out[j].tmax == want.tmax);
      }
    }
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
  CHECK(paths.radiance(1).x == 0.f);                   // a wall
}
