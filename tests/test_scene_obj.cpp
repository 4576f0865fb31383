// OBJ/MTL loader: Kd, Ke, per-face materials, normals, polygon fans, errors with line numbers.
#include "core/error.hpp"
#include "scene/scene.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("OBJ with MTL: Kd, Ke, per-face materials, normals, fan triangulation") {
  std::string dir = test::temp_dir();
  test::write_text(dir + "/m.mtl", "newmtl red\nKd 0.8 0.1 0.1\nnewmtl lamp\nKd 0 0 0\nKe 4 5 6\n");
  test::write_text(dir + "/s.obj",
                   "mtllib m.mtl\n"
                   "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\n"
                   "vn 0 0 1\n"
                   "usemtl red\nf 1//1 2//1 3//1 4//1 5//1\n"
                   "usemtl lamp\nf 1 2 3\n");
  Scene s = load_obj(dir + "/s.obj");
  REQUIRE(s.tris.size() == 4);  // pentagon -> 3 fan triangles, + 1
  CHECK(s.tris.has_normals());
  const Material& m0 = s.materials[s.tris.material[0]];
  CHECK(m0.albedo.x == doctest::Approx(0.8));
  const Material& m3 = s.materials[s.tris.material[3]];
  CHECK(m3.emission.y == doctest::Approx(5));
  CHECK_FALSE(m3.emission_camera_only);
  // Fan order: (v0, v1, v2), (v0, v2, v3), (v0, v3, v4).
  CHECK(s.tris.vertex(s.tris.i2[1]).y == doctest::Approx(1));
  CHECK(s.tris.vertex(s.tris.i2[2]).x == doctest::Approx(0.5));
  CHECK(s.features.emissive_triangle_lights);
  int tri_lights = 0;
  for (auto& l : s.lights) tri_lights += l.kind == LightKind::Triangle;
  CHECK(tri_lights == 1);
}

TEST_CASE("OBJ errors name the line") {
  auto expect = [](const std::string& text, const std::string& what, int line) {
    CAPTURE(what);
    try {
      load_obj_from_memory(text, "bad.obj");
      FAIL("no error");
    } catch (const InputError& e) {
      std::string msg = e.what();
      CAPTURE(msg);
      CHECK(msg.find("bad.obj:" + std::to_string(line)) != std::string::npos);
      CHECK(msg.find(what) != std::string::npos);
    }
  };
  expect("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "out of range", 4);
  expect("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", "NaN or Inf", 2);
  expect("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", "expected 3 numbers", 2);
  expect("v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or Inf", 2);
  CHECK_THROWS_AS(load_obj_from_memory("v 0 0 0\n", "empty.obj"), InputError);
  CHECK_THROWS_AS(load_obj("/nonexistent/x.obj"), InputError);
}

TEST_CASE("the CS184 meshes as OBJ load with the same triangle counts") {
  Scene s = load_obj(std::string(PT_SHARED_DIR) + "/scenes/cs184-obj/CBbunny.obj");
  CHECK(s.tris.size() == 28588);
  CHECK_FALSE(s.camera.present);
}
