// First images: normal shading of the default scene has real content.
#include "render/integrator.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("normal-mode render of the default scene: sphere normals face the camera, image not constant") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s;
  s.width = 96;
  s.height = 72;
  s.mode = RenderMode::Normals;
  s.quiet = true;
  s.camera.file_camera = true;  // the course framing keeps an 800x600 focal length: 96x72 would crop to the centre
  Renderer r(scene, s);
  RenderOutput out = r.render();
  int sphere_pixels = 0, facing = 0;
  double sum = 0, sum2 = 0;
  TraceCounters c;
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      // The pixel centre's ray (normal mode uses one jittered sample; interior pixels agree).
      Ray ray = r.camera().generate_ray((x + 0.5f) / s.width, 1.f - (y + 0.5f) / s.height);
      Hit h = r.context().accel->closest(ray, c);
      Vec3 col = out.image.at(x, y);
      sum += col.x + col.y + col.z;
      sum2 += double(col.x) * col.x + double(col.y) * col.y + double(col.z) * col.z;
      if (!h.valid() || !(h.prim & kSphereBit)) continue;
      ++sphere_pixels;
      Vec3 n = col * 2.f - Vec3(1.f);
      if (glm::dot(n, -ray.d) > 0.f) ++facing;
    }
  CHECK(sphere_pixels > 200);
  CHECK(facing >= sphere_pixels * 95 / 100);  // edge pixels may mix samples
  const double n = 3.0 * s.width * s.height;
  const double var = sum2 / n - (sum / n) * (sum / n);
  CHECK(var > 0.01);
}
