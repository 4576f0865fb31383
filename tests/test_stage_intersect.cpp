// intersect: the stage's answers equal direct BVH queries; rays are counted by kind.
#include "render/stage_resources.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("intersect stage agrees with BVH queries and counts rays by kind") {
  Scene scene = load_dae(test::shared_scene("sky/CBbunny.dae"));
  RenderSettings s;
  s.width = 64;
  s.height = 48;
  s.quiet = true;
  StageResources r(scene, s);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  RayQueue rays;
  for (uint32_t i = 0; i < 5000; ++i) {
    Ray ray;
    ray.o = Vec3(U(rng), 0.75f + 0.7f * U(rng), U(rng));
    ray.d = glm::normalize(Vec3(U(rng), U(rng), U(rng)));
    rays.push(ray, i);
  }
  HitQueue hits;
  TraceCounters c;
  intersect_stage(r.context(), rays, hits, false, c);
  REQUIRE(hits.size() == rays.size());
  CHECK(c.bounce_rays == rays.size());
  CHECK(c.camera_rays == 0);
  TraceCounters c2;
  size_t hit_count = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    Hit h = r.context().tree.closest(rays.ray(i), c2);
    CHECK(h.prim == hits.prim[i]);
    if (h.valid()) {
      ++hit_count;
      CHECK(h.t == hits.t[i]);
    }
  }
  CHECK(hit_count > 4000);  // rays start inside the box
  TraceCounters c3;
  intersect_stage(r.context(), rays, hits, true, c3);
  CHECK(c3.camera_rays == rays.size());
}
