// Scalar reference tests: hand-computed triangle and sphere hits, the stable quadratic, the
// brute-force oracle, barycentric normal interpolation.
#include "accel/intersect.hpp"
#include "brute_force_oracle.hpp"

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
  CHECK(h.prim == PrimId::sphere(0).bits);
  CHECK(PrimId{h.prim}.is_sphere());
  CHECK(PrimId{h.prim}.index() == 0);
  CHECK_FALSE(PrimId::triangle(7).is_sphere());
  CHECK(PrimId::triangle(7).index() == 7);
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

TEST_CASE("ray_is_valid: every field's NaN and infinity, zero and tiny directions") {
  // The 4-lane version against the definition written out field by field.
  auto reference = [](const Ray& r) {
    return std::isfinite(r.o.x) && std::isfinite(r.o.y) && std::isfinite(r.o.z) && std::isfinite(r.d.x) && std::isfinite(r.d.y) &&
           std::isfinite(r.d.z) && (r.d.x != 0.f || r.d.y != 0.f || r.d.z != 0.f) && !std::isnan(r.tmin) && !std::isnan(r.tmax);
  };
  const float specials[] = {0.f, -0.f, 1.f, -2.5f, 1e-38f, 1e-45f, 3e38f, kInf, -kInf, std::nanf("")};
  Ray base;
  base.o = Vec3(1, 2, 3);
  base.d = Vec3(0, 0, 1);
  CHECK(ray_is_valid(base));
  int checked = 0;
  for (int field = 0; field < 8; ++field)
    for (float v : specials) {
      Ray r = base;
      (&r.o.x)[field] = v;
      CHECK_MESSAGE(ray_is_valid(r) == reference(r), "field ", field, " value ", v);
      ++checked;
    }
  Ray z = base;
  z.d = Vec3(0.f, -0.f, 0.f);
  CHECK_FALSE(ray_is_valid(z));
  z.d = Vec3(0.f, 1e-45f, 0.f);
  CHECK(ray_is_valid(z));
  z.d = Vec3(1, 0, 0);
  z.tmax = kInf;
  CHECK(ray_is_valid(z));
  CHECK(checked == 80);
}

TEST_CASE("WatertightRay: the branch-free axis choice is the paper's rule") {
  // kz = the largest |d| (ties to the later axis as written: ax > ay ? (ax > az ? 0 : 2) : (ay > az
  // ? 1 : 2)), kx and ky the next axes cyclically, swapped when d[kz] < 0 (winding kept).
  const float mags[] = {0.f, 0.5f, 1.f};
  int checked = 0;
  for (float mx : mags)
    for (float my : mags)
      for (float mz : mags)
        for (int signs = 0; signs < 8; ++signs) {
          const float d[3] = {signs & 1 ? -mx : mx, signs & 2 ? -my : my, signs & 4 ? -mz : mz};
          if (mx == 0.f && my == 0.f && mz == 0.f) continue;
          const float ax = std::fabs(d[0]), ay = std::fabs(d[1]), az = std::fabs(d[2]);
          int kz = ax > ay ? (ax > az ? 0 : 2) : (ay > az ? 1 : 2);
          int kx = kz == 2 ? 0 : kz + 1;
          int ky = kx == 2 ? 0 : kx + 1;
          if (d[kz] < 0.f) std::swap(kx, ky);
          const WatertightRay w(Vec3(d[0], d[1], d[2]));
          CHECK(w.kz == kz);
          CHECK(w.kx == kx);
          CHECK(w.ky == ky);
          CHECK(w.sx == d[kx] / d[kz]);
          CHECK(w.sy == d[ky] / d[kz]);
          CHECK(w.sz == 1.0f / d[kz]);
          ++checked;
        }
  CHECK(checked > 150);
}
