// Robustness, memory: a generated 1e7-triangle mesh builds and renders; bytes per triangle stay
// within the budget perf/README.md states (BVH <= 80 bytes per triangle, scene + BVH <= 120, the
// scene counted with the shade stage's triangle and vertex records).
#include "accel/validate.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("a 1e7-triangle mesh builds and renders within the memory budget") {
  const int n = 2238;  // (n - 1)^2 * 2 = 10,004,338 triangles
  Scene s;
  s.source = "heightfield";
  Material m;
  m.albedo = Vec3(0.7f);
  uint32_t mid = s.add_material(m);
  s.tris.px.reserve(size_t(n) * n);
  s.tris.py.reserve(size_t(n) * n);
  s.tris.pz.reserve(size_t(n) * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      float x = float(i) / (n - 1) * 2 - 1, z = float(j) / (n - 1) * 2 - 1;
      s.tris.add_vertex(Vec3(x, 0.05f * std::sin(23 * x) * std::cos(17 * z), z));
    }
  const size_t nt = size_t(n - 1) * (n - 1) * 2;
  for (auto* v : {&s.tris.i0, &s.tris.i1, &s.tris.i2, &s.tris.material}) v->reserve(nt);
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < n; ++j) {
      uint32_t a = uint32_t(i * n + j), b = a + 1, c = a + uint32_t(n), d = c + 1;
      s.tris.add_triangle(a, b, c, mid);
      s.tris.add_triangle(b, d, c, mid);
    }
  Light sun;
  sun.kind = LightKind::Directional;
  sun.direction = glm::normalize(Vec3(0.3f, 1.f, 0.2f));
  sun.radiance = Vec3(2.f);
  s.lights.push_back(sun);
  s.finalize();
  REQUIRE(s.tris.size() >= 10000000);
  RenderSettings set = test::small_settings(32, 24, 1);
  set.max_depth = 2;
  set.camera.has_look = true;
  set.camera.look_from = Vec3(0, 1.5f, 2.5f);
  set.camera.look_at = Vec3(0, 0, 0);
  set.camera.vfov = 40.f;
  Renderer r(s, set);
  RenderOutput out = r.render();
  const double bvh_bytes = double(r.bvh().stats.bytes()) / double(s.tris.size());
  // The scene's arrays and the shade stage's records of them (StageContext::tri_index,
  // shading_vertices).
  const StageContext& ctx = r.resources().context();
  const double records = double(ctx.tri_index.size() * sizeof(TriangleIndex) + ctx.shading_vertices.size() * sizeof(float));
  const double scene_bytes = (double(s.tris.vertex_count() * 12 + s.tris.size() * 16) + records) / double(s.tris.size());
  MESSAGE(s.tris.size() << " triangles: build " << r.build_stats().build_seconds << " s, BVH " << bvh_bytes << " bytes/triangle, scene "
                        << scene_bytes << " bytes/triangle, render " << out.stats.render_seconds << " s, mean "
                        << test::image_mean(out.image).mean);
  CHECK(validate_bvh(r.bvh(), s).empty());
  CHECK(bvh_bytes <= 80.0);
  CHECK(bvh_bytes + scene_bytes <= 120.0);
  CHECK(test::image_mean(out.image).mean > 0.05);
}
