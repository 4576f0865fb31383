// Scalar reference tests: hand-computed triangle and sphere hits, the stable quadratic, the
// brute-force oracle, barycentric normal interpolation.
#include "accel/intersect.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {
bool tri(const Ray& r, Vec3 a, Vec3 b, Vec3 c, float& t, float& b1, float& b2) {
  return intersect_triangle(r, WatertightRay(r.d), a, b, c, t, b1, b2);
}
}  // namespace

TEST_CASE("ray/triangle: hand-computed hits and misses") {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Ray r;
  r.o = Vec3(0.25f, 0.25f, 1.f);
  r.d = Vec3(0, 0, -1);
  float t, b1, b2;
  REQUIRE(tri(r, a, b, c, t, b1, b2));
  CHECK(t == doctest::Approx(1));
  CHECK(b1 == doctest::Approx(0.25));
  CHECK(b2 == doctest::Approx(0.25));
  // From behind: still a hit (two-sided test).
  r.o.z = -2.f;
  r.d = Vec3(0, 0, 1);
  REQUIRE(tri(r, a, b, c, t, b1, b2));
  CHECK(t == doctest::Approx(2));
  // Outside the triangle.
  r.o = Vec3(0.75f, 0.75f, 1.f);
  r.d = Vec3(0, 0, -1);
  CHECK_FALSE(tri(r, a, b, c, t, b1, b2));
  // Parallel to the plane.
  r.o = Vec3(0.2f, 0.2f, 1.f);
  r.d = Vec3(1, 0, 0);
  CHECK_FALSE(tri(r, a, b, c, t, b1, b2));
  // Behind the origin, and beyond tmax.
  r.o = Vec3(0.2f, 0.2f, -1.f);
  r.d = Vec3(0, 0, -1);
  CHECK_FALSE(tri(r, a, b, c, t, b1, b2));
  r.o = Vec3(0.2f, 0.2f, 3.f);
  r.d = Vec3(0, 0, -1);
  r.tmax = 2.f;
  CHECK_FALSE(tri(r, a, b, c, t, b1, b2));
  // Through a vertex and an edge exactly.
  r.tmax = kInf;
  r.o = Vec3(0, 0, 1);
  CHECK(tri(r, a, b, c, t, b1, b2));
  r.o = Vec3(0.5f, 0.5f, 1);
  CHECK(tri(r, a, b, c, t, b1, b2));
  // Oblique ray: hits (0.1, 0.1, 0) from (0.1, 0.1, 0) + 2 (0.6, 0, 0.8).
  r.o = Vec3(0.1f + 1.2f, 0.1f, 1.6f);
  r.d = Vec3(-0.6f, 0, -0.8f);
  REQUIRE(tri(r, a, b, c, t, b1, b2));
  CHECK(t == doctest::Approx(2).epsilon(1e-5));
}

TEST_CASE("ray/sphere: hits, tangents, inside, behind") {
  Ray r;
  r.o = Vec3(0, 0, 5);
  r.d = Vec3(0, 0, -1);
  float t;
  REQUIRE(intersect_sphere(r, Vec3(0), 1.f, t));
  CHECK(t == doctest::Approx(4));
  r.o = Vec3(0, 0, 0);  // inside: the far root
  REQUIRE(intersect_sphere(r, Vec3(0), 1.f, t));
  CHECK(t == doctest::Approx(1));
  r.o = Vec3(0, 0, -5);  // sphere behind the origin
  CHECK_FALSE(intersect_sphere(r, Vec3(0), 1.f, t));
  r.o = Vec3(1.001f, 0, 5);
  r.d = Vec3(0, 0, -1);
  CHECK_FALSE(intersect_sphere(r, Vec3(0), 1.f, t));
  r.o = Vec3(0.999f, 0, 5);
  CHECK(intersect_sphere(r, Vec3(0), 1.f, t));
  // Non-unit direction: t in units of the direction's length.
  r.o = Vec3(0, 0, 5);
  r.d = Vec3(0, 0, -2);
  REQUIRE(intersect_sphere(r, Vec3(0), 1.f, t));
  CHECK(t == doctest::Approx(2));
}

TEST_CASE("stable quadratic: a = 1, b = -1e4, c = 1 gives t0 = 1e-4 to float precision") {
  double t0, t1;
  REQUIRE(solve_quadratic_stable(1, -1e4, 1, t0, t1));
  CHECK(float(t0) == doctest::Approx(1e-4f).epsilon(1e-6));
  CHECK(t1 == doctest::Approx(1e4));
  CHECK_FALSE(solve_quadratic_stable(1, 0, 1, t0, t1));
}

TEST_CASE("brute force oracle: closest of several, any-hit, NaN rays rejected") {
  Scene s;
  uint32_t m = s.add_material(Material{});
  for (float z : {0.f, -1.f, -2.f}) {
    uint32_t a = s.tris.add_vertex(Vec3(-1, -1, z)), b = s.tris.add_vertex(Vec3(1, -1, z)), c = s.tris.add_vertex(Vec3(0, 1, z));
    s.tris.add_triangle(a, b, c, m);
  }
  s.spheres.add(Vec3(0, 0, 3), 0.5f, m);
  s.finalize();
  Ray r;
  r.o = Vec3(0, 0, 1);
  r.d = Vec3(0, 0, -1);
  Hit h = brute_force_closest(s, r);
  CHECK(h.prim == 0u);
  CHECK(h.t == doctest::Approx(1));
  r.d = Vec3(0, 0, 1);
  h = brute_force_closest(s, r);
  CHECK(h.prim == (0u | kSphereBit));
  CHECK(h.t == doctest::Approx(1.5));
  r.tmax = 1.f;
  CHECK_FALSE(brute_force_any(s, r));
  r.tmax = 2.f;
  CHECK(brute_force_any(s, r));
  r.d = Vec3(NAN, 0, 1);
  CHECK_FALSE(brute_force_closest(s, r).valid());
  CHECK_FALSE(brute_force_any(s, r));
}

TEST_CASE("shading normals interpolate barycentrically") {
  Scene s;
  uint32_t m = s.add_material(Material{});
  uint32_t a = s.tris.add_vertex(Vec3(0, 0, 0)), b = s.tris.add_vertex(Vec3(1, 0, 0)), c = s.tris.add_vertex(Vec3(0, 1, 0));
  s.tris.add_triangle(a, b, c, m);
  for (Vec3 n : {Vec3(0, 0, 1), Vec3(1, 0, 0), Vec3(0, 1, 0)}) {
    s.tris.nx.push_back(n.x);
    s.tris.ny.push_back(n.y);
    s.tris.nz.push_back(n.z);
  }
  s.finalize();
  Ray r;
  r.o = Vec3(0.5f, 0.f, 1.f);
  r.d = Vec3(0, 0, -1);
  Hit h = brute_force_closest(s, r);
  REQUIRE(h.valid());
  SurfacePoint sp = surface_point(s, r, h);
  // Halfway along edge a-b: normalize((0,0,1) + (1,0,0)).
  CHECK(sp.ns.x == doctest::Approx(std::sqrt(0.5f)));
  CHECK(sp.ns.z == doctest::Approx(std::sqrt(0.5f)));
  CHECK(sp.ng.z == doctest::Approx(1));
}
