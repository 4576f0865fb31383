// Camera: sensor corners, unit directions, camera-to-world, framing rules, settings files.
#include "core/error.hpp"
#include "scene/camera.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("pixel corners map to the sensor corners, directions are unit") {
  Camera c;  // identity camera-to-world: looks down -Z
  c.tan_half_h = std::tan(0.5f * 60.f * kPi / 180.f);
  c.tan_half_v = std::tan(0.5f * 40.f * kPi / 180.f);
  struct Corner {
    float sx, sy, x, y;
  };
  for (Corner k : {Corner{0, 0, -1, -1}, Corner{1, 1, 1, 1}, Corner{0, 1, -1, 1}, Corner{1, 0, 1, -1}}) {
    Ray r = c.generate_ray(k.sx, k.sy);
    CHECK(glm::length(r.d) == doctest::Approx(1).epsilon(1e-6));
    // Back onto the z = -1 sensor plane.
    Vec3 s = r.d / -r.d.z;
    CHECK(s.x == doctest::Approx(k.x * c.tan_half_h).epsilon(1e-5));
    CHECK(s.y == doctest::Approx(k.y * c.tan_half_v).epsilon(1e-5));
  }
  Ray mid = c.generate_ray(0.5f, 0.5f);
  CHECK(mid.d.z == doctest::Approx(-1));
}

TEST_CASE("camera-to-world is applied and normalized") {
  Camera c = Camera::look_at(Vec3(1, 2, 3), Vec3(1, 2, 13), Vec3(0, 1, 0), 0.5f, 0.375f);
  Ray r = c.generate_ray(0.5f, 0.5f);
  CHECK(r.o.x == 1.f);
  CHECK(r.d.z == doctest::Approx(1));
  CHECK(glm::length(r.d) == doctest::Approx(1).epsilon(1e-6));
  Ray right = c.generate_ray(1.f, 0.5f);
  // Looking down +Z with +Y up, the right of the image is -X.
  CHECK(right.d.x < 0.f);
  Ray top = c.generate_ray(0.5f, 1.f);
  CHECK(top.d.y > 0.f);
}

TEST_CASE("course framing: box centre, 1.5 diagonals back, world up, 800x600 focal length") {
  Scene s = load_dae(test::shared_scene("sky/CBbunny.dae"));
  CameraOverride ov;
  Camera c = make_camera(s, 800, 600, ov);
  Bounds3 b = s.bounds();
  float diag = glm::length(b.extent());
  CHECK(glm::length(c.position - b.center()) == doctest::Approx(1.5f * diag).epsilon(1e-4));
  // The cs184-obj CBbunny.cam line: eye (0, 0.75, -4.802), as the course program renders it.
  CHECK(c.position.y == doctest::Approx(0.75).epsilon(1e-3));
  CHECK(std::fabs(c.position.z) == doctest::Approx(4.80234).epsilon(1e-3));
  // fov-cs184 49.13 x 28.84 fitted to 4:3 widens the vertical field: tan_v = tan_h * 3/4.
  CHECK(c.tan_half_v == doctest::Approx(c.tan_half_h * 0.75f).epsilon(1e-4));
  CHECK(c.tan_half_h == doctest::Approx(std::tan(49.13434 * kPi / 360.0)).epsilon(1e-4));
  // Half the width: same focal length in pixels, half the field.
  Camera half = make_camera(s, 400, 300, ov);
  CHECK(half.tan_half_h == doctest::Approx(0.5f * c.tan_half_h).epsilon(1e-5));
}

TEST_CASE("overrides: --look-from/--look-at/--up/--vfov and --file-camera") {
  Scene s = load_dae(test::shared_scene("sky/CBspheres_lambertian.dae"));
  CameraOverride ov;
  ov.has_look = true;
  ov.look_from = Vec3(0, 1, 5);
  ov.look_at = Vec3(0, 1, 0);
  ov.vfov = 40.f;
  Camera c = make_camera(s, 400, 200, ov);
  CHECK(c.position.z == 5.f);
  CHECK(c.tan_half_v == doctest::Approx(std::tan(20.0 * kPi / 180.0)));
  CHECK(c.tan_half_h == doctest::Approx(2 * c.tan_half_v));
  CameraOverride fc;
  fc.file_camera = true;
  Camera f = make_camera(s, 800, 600, fc);
  CHECK(glm::length(f.position - s.camera.position) == doctest::Approx(0));
}

TEST_CASE("OBJ scenes get an automatic framing of their bounding box") {
  Scene s = load_obj(std::string(PT_SHARED_DIR) + "/scenes/cs184-obj/teapot.obj");
  Camera c = make_camera(s, 640, 480, CameraOverride{});
  Bounds3 b = s.bounds();
  CHECK(c.position.z == doctest::Approx(b.center().z + 2.5f * glm::length(b.extent())));
  Ray r = c.generate_ray(0.5f, 0.5f);
  CHECK(r.d.z == doctest::Approx(-1));
}

TEST_CASE("camera settings file: parsed, and errors name the line") {
  std::string ok = "50 35 1.333 0.1 100\n0 1 5 0 1 0\n0 0 5 1 10\n1 0 0 0 1 0 0 0 1\n800 600 1\n4.7 0\n";
  Camera c = parse_camera_settings(ok, "cam.txt", 800, 600);
  CHECK(c.position.z == 5.f);
  CHECK(c.generate_ray(0.5f, 0.5f).d.z == doctest::Approx(-1));
  try {
    parse_camera_settings("50 35 1.333 0.1 100\n0 1 5 0 1\n", "cam.txt", 800, 600);
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("cam.txt:2") != std::string::npos);
  }
  CHECK_THROWS_AS(parse_camera_settings("50 35 1.333 0.1 100\n", "cam.txt", 8, 6), InputError);
  CHECK_THROWS_AS(parse_camera_settings("nan 35 1.333 0.1 100\n", "cam.txt", 8, 6), InputError);
}
