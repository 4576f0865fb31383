// Robustness, geometric cases: watertightness, self-intersection, sphere precision, degenerate BVH
// input, awkward rays. Each case prints the figure it measured (doctest MESSAGE).
#include "accel/validate.hpp"
#include "accel/bvh.hpp"
#include "accel/accel.hpp"
#include "brute_force_oracle.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {

std::mt19937_64& rng() {
  static std::mt19937_64 r(20261212);
  return r;
}
float uni(float a = 0.f, float b = 1.f) { return std::uniform_real_distribution<float>(a, b)(rng()); }
Vec3 random_dir() {
  float z = uni(-1, 1), phi = uni(0, 2 * kPi), r = std::sqrt(std::fmax(0.f, 1 - z * z));
  return Vec3(r * std::cos(phi), r * std::sin(phi), z);
}

/// Counts rays that hit nothing through the BVH and through the brute-force oracle.
struct Misses {
  size_t bvh = 0, brute = 0;
};
Misses count_misses(const Scene& s, const std::vector<Ray>& rays) {
  Bvh bvh = build_bvh(s);
  Accel acc(s, bvh);
  TraceCounters c;
  Misses m;
  for (const Ray& r : rays) {
    m.bvh += !acc.closest(r, c).valid();
    m.brute += !brute_force_closest(s, r).valid();
  }
  return m;
}

}  // namespace

TEST_CASE("watertight: jittered closed sphere, rays from inside and aimed at vertices") {
  // 16 x 16 lat-long sphere, vertex radii jittered in [1, 5], every pole vertex repeated per
  // column (coincident), the seam column an exact copy of the first (Woop et al. 2013, sec. 3).
  const int nt = 16, np = 16;
  Scene s;
  s.source = "jittered sphere";
  uint32_t m = s.add_material(Material{});
  std::vector<float> radius((nt + 1) * np);
  for (auto& r : radius) r = uni(1.f, 5.f);
  for (int j = 0; j < np; ++j) radius[j] = radius[0], radius[nt * np + j] = radius[nt * np];
  for (int i = 0; i <= nt; ++i)
    for (int j = 0; j <= np; ++j) {
      float th = kPi * float(i) / nt, ph = 2 * kPi * float(j % np) / np;
      float r = radius[size_t(i * np + (j % np))];
      s.tris.add_vertex(r * Vec3(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)));
    }
  auto v = [&](int i, int j) { return uint32_t(i * (np + 1) + j); };
  for (int i = 0; i < nt; ++i)
    for (int j = 0; j < np; ++j) {
      s.tris.add_triangle(v(i, j), v(i + 1, j), v(i, j + 1), m);
      s.tris.add_triangle(v(i, j + 1), v(i + 1, j), v(i + 1, j + 1), m);
    }
  s.finalize();
  std::vector<Ray> inside, at_vertices;
  for (int k = 0; k < 100000; ++k) {
    Ray r;
    r.o = 0.05f * Vec3(uni(-1, 1), uni(-1, 1), uni(-1, 1));
    r.d = random_dir();
    inside.push_back(r);
    Ray q;
    q.o = r.o;
    Vec3 target = s.tris.vertex(uint32_t(k % s.tris.vertex_count()));
    q.d = glm::normalize(target - q.o);
    at_vertices.push_back(q);
  }
  Misses a = count_misses(s, inside), b = count_misses(s, at_vertices);
  MESSAGE("random directions: " << a.bvh << " BVH misses, " << a.brute << " brute-force misses of 1e5; at vertices: " << b.bvh << " / "
                                << b.brute);
  CHECK(a.bvh == 0);
  CHECK(a.brute == 0);
  CHECK(b.bvh == 0);
  CHECK(b.brute == 0);
}

TEST_CASE("watertight: the shared edge of a rotated split square is never missed") {
  // Unit square split along its diagonal, rotated 90 degrees about (1,1,1); 32 x 32 rays aimed at
  // the midpoint of the shared edge from stratified cosine-distributed directions.
  const glm::dvec3 axis = glm::normalize(glm::dvec3(1, 1, 1));
  auto rot = [&](glm::dvec3 p) {  // Rodrigues, 90 degrees: p cos + (k x p) sin + k (k.p)(1 - cos)
    return Vec3(glm::cross(axis, p) + axis * glm::dot(axis, p));
  };
  Scene s;
  s.source = "split square";
  uint32_t m = s.add_material(Material{});
  uint32_t a = s.tris.add_vertex(rot({0, 0, 0})), b = s.tris.add_vertex(rot({1, 0, 0})), c = s.tris.add_vertex(rot({1, 1, 0})),
           d = s.tris.add_vertex(rot({0, 1, 0}));
  s.tris.add_triangle(a, b, c, m);
  s.tris.add_triangle(a, c, d, m);
  s.finalize();
  const Vec3 mid = 0.5f * (s.tris.vertex(a) + s.tris.vertex(c));
  const Vec3 n = glm::normalize(glm::cross(s.tris.vertex(b) - s.tris.vertex(a), s.tris.vertex(c) - s.tris.vertex(a)));
  std::vector<Ray> rays;
  for (int i = 0; i < 32; ++i)
    for (int j = 0; j < 32; ++j) {
      float u1 = (i + 0.5f) / 32, u2 = (j + 0.5f) / 32;
      float r = std::sqrt(u1), phi = 2 * kPi * u2;
      Vec3 t, bt;
      make_frame(n, t, bt);
      Vec3 dir = r * std::cos(phi) * t + r * std::sin(phi) * bt + std::sqrt(1 - u1) * n;
      Ray ray;
      ray.o = mid + 2.f * dir;
      ray.d = glm::normalize(mid - ray.o);
      rays.push_back(ray);
    }
  Misses ms = count_misses(s, rays);
  MESSAGE("1024 rays at the shared edge: " << ms.bvh << " BVH misses, " << ms.brute << " brute-force misses");
  CHECK(ms.bvh == 0);
  CHECK(ms.brute == 0);
}

TEST_CASE("self-intersection: triangles at 10^U(-8,8) and spheres at 10^U(-4,4) are never re-hit") {
  size_t rehits_tri = 0, rehits_shadow = 0, rays = 0;
  for (int k = 0; k < 1000; ++k) {
    const float mag = std::pow(10.f, uni(-8, 8));
    Vec3 c = mag * Vec3(uni(-1, 1), uni(-1, 1), uni(-1, 1));
    Scene s;
    s.source = "tri";
    uint32_t m = s.add_material(Material{});
    for (int v = 0; v < 3; ++v) s.tris.add_vertex(c + 0.5f * mag * Vec3(uni(-1, 1), uni(-1, 1), uni(-1, 1)));
    s.tris.add_triangle(0, 1, 2, m);
    s.finalize();
    Vec3 v0 = s.tris.vertex(0), v1 = s.tris.vertex(1), v2 = s.tris.vertex(2);
    Vec3 ng = glm::cross(v1 - v0, v2 - v0);
    if (!(glm::length(ng) > 0.f)) continue;
    ng = glm::normalize(ng);
    // Aim a ray at an interior point from the front.
    float b1 = uni(0.1f, 0.4f), b2 = uni(0.1f, 0.4f);
    Vec3 target = (1 - b1 - b2) * v0 + b1 * v1 + b2 * v2;
    Ray in;
    in.o = target + 2.f * mag * ng;
    in.d = glm::normalize(target - in.o);
    Hit h = brute_force_closest(s, in);
    if (!h.valid()) continue;
    SurfacePoint sp = surface_point(s, in, h);
    Vec3 side = glm::dot(sp.ng, in.d) < 0 ? sp.ng : -sp.ng;
    Vec3 o = offset_ray_origin(sp.p, side, s.offset_scale);
    Bvh bvh = build_bvh(s);
    Accel acc(s, bvh);
    TraceCounters tc;
    for (int j = 0; j < 1000; ++j) {
      Vec3 d = random_dir();
      if (glm::dot(d, side) < 0) d = -d;
      Ray out;
      out.o = o;
      out.d = d;
      rehits_tri += acc.closest(out, tc).valid() || brute_force_closest(s, out).valid();
      Ray sh;
      sh.o = o;
      Vec3 q = sp.p + mag * (d + Vec3(uni(-0.1f, 0.1f)));
      sh.d = glm::normalize(q - o);
      sh.tmax = glm::length(q - o);
      if (glm::dot(sh.d, side) > 0) rehits_shadow += acc.occluded(sh, tc);
      ++rays;
    }
  }
  size_t rehits_sphere = 0, sphere_rays = 0;
  for (int k = 0; k < 200; ++k) {
    const float r = std::pow(10.f, uni(-4, 4)), t = std::pow(10.f, uni(-4, 4));
    Scene s;
    s.source = "sphere";
    uint32_t m = s.add_material(Material{});
    s.spheres.add(t * Vec3(uni(-1, 1), uni(-1, 1), uni(-1, 1)), r, m);
    s.finalize();
    Bvh bvh = build_bvh(s);
    Accel acc(s, bvh);
    TraceCounters tc;
    Ray in;
    in.o = s.spheres.center(0) + 3.f * r * random_dir();
    in.d = glm::normalize(s.spheres.center(0) + 0.5f * r * Vec3(uni(-1, 1), uni(-1, 1), uni(-1, 1)) - in.o);
    Hit h = acc.closest(in, tc);
    if (!h.valid()) continue;
    SurfacePoint sp = surface_point(s, in, h);
    Vec3 o = offset_ray_origin(sp.p, sp.ng, s.offset_scale);
    for (int j = 0; j < 1000; ++j) {
      Vec3 d = random_dir();
      if (glm::dot(d, sp.ng) < 0) d = -d;
      Ray out;
      out.o = o;
      out.d = d;
      rehits_sphere += acc.closest(out, tc).valid();
      ++sphere_rays;
    }
  }
  MESSAGE("triangles: " << rehits_tri << " re-hits of " << rays << " leaving rays, " << rehits_shadow
                        << " occluded shadow rays; spheres: " << rehits_sphere << " re-hits of " << sphere_rays);
  CHECK(rays > 900000);
  CHECK(rehits_tri == 0);
  CHECK(rehits_shadow == 0);
  CHECK(sphere_rays > 150000);
  CHECK(rehits_sphere == 0);
}

TEST_CASE("sphere precision: radius 0.1 seen from 1e7 away") {
  Ray r;
  r.o = Vec3(-1e7f, 0.095f, 0.f);
  r.d = Vec3(1, 0, 0);
  float t;
  bool hit = intersect_sphere(r, Vec3(0.f), 0.1f, t);
  r.o.y = 0.105f;
  float t2;
  bool miss = !intersect_sphere(r, Vec3(0.f), 0.1f, t2);
  MESSAGE("y = 0.095: " << (hit ? "hit at t = " + std::to_string(t) : std::string("MISS"))
                        << "; y = 0.105: " << std::string(miss ? "miss" : "HIT"));
  CHECK(hit);
  CHECK(t == doctest::Approx(1e7f - std::sqrt(0.1f * 0.1f - 0.095f * 0.095f)).epsilon(1e-6));
  CHECK(miss);
  double t0, t1;
  REQUIRE(solve_quadratic_stable(1, -1e4, 1, t0, t1));
  MESSAGE("a = 1, b = -1e4, c = 1: t0 = " << t0);
  CHECK(float(t0) == doctest::Approx(1e-4f).epsilon(1e-6));
}

TEST_CASE("BVH build: copies of one triangle, zero-area triangles, flat mesh, 1e30 coordinates") {
  auto check = [](const Scene& s, const char* what) {
    Bvh bvh = build_bvh(s);
    std::string err = validate_bvh(bvh, s);
    MESSAGE(std::string(what) << ": " << bvh.stats.nodes << " nodes, depth " << bvh.stats.depth
                              << ", valid: " << (err.empty() ? "yes" : err));
    CHECK(err == "");
    CHECK(bvh.stats.depth < 64);
    return bvh;
  };
  Scene copies;
  uint32_t m = copies.add_material(Material{});
  copies.tris.add_vertex(Vec3(0, 0, 0));
  copies.tris.add_vertex(Vec3(1, 0, 0));
  copies.tris.add_vertex(Vec3(0, 1, 0));
  for (int i = 0; i < 100000; ++i) copies.tris.add_triangle(0, 1, 2, m);
  copies.finalize();
  Bvh b1 = check(copies, "1e5 copies");
  Accel acc(copies, b1);
  TraceCounters tc;
  Ray r;
  r.o = Vec3(0.25f, 0.25f, 1.f);
  r.d = Vec3(0, 0, -1);
  CHECK(acc.closest(r, tc).prim == 0u);
  Scene zero;
  zero.add_material(Material{});
  for (int i = 0; i < 1000; ++i) {
    uint32_t a = zero.tris.add_vertex(Vec3(float(i), 0, 0));
    zero.tris.add_triangle(a, a, a, 0);
  }
  zero.finalize();
  Bvh b2 = check(zero, "zero-area triangles");
  Accel acc2(zero, b2);
  r.o = Vec3(3.f, 0.f, 1.f);
  CHECK_FALSE(acc2.closest(r, tc).valid());
  Scene flat;
  flat.add_material(Material{});
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) {
      uint32_t a = flat.tris.add_vertex(Vec3(float(i), float(j), 0)), b = flat.tris.add_vertex(Vec3(float(i + 1), float(j), 0)),
               c = flat.tris.add_vertex(Vec3(float(i), float(j + 1), 0));
      flat.tris.add_triangle(a, b, c, 0);
    }
  flat.finalize();
  Bvh b3 = check(flat, "flat axis-aligned mesh");
  Accel acc3(flat, b3);
  r.o = Vec3(10.2f, 20.3f, 5.f);
  Hit h = acc3.closest(r, tc);
  CHECK(h.valid());
  CHECK(h.prim == brute_force_closest(flat, r).prim);
  Scene huge;
  huge.add_material(Material{});
  for (int i = 0; i < 1000; ++i) {
    Vec3 c = 1e30f * Vec3(uni(-1, 1), uni(-1, 1), uni(-1, 1));
    uint32_t a = huge.tris.add_vertex(c), b = huge.tris.add_vertex(c + Vec3(1e29f, 0, 0)), d = huge.tris.add_vertex(c + Vec3(0, 1e29f, 0));
    huge.tris.add_triangle(a, b, d, 0);
  }
  huge.finalize();
  check(huge, "1e30 coordinates");
}

TEST_CASE("rays: zero direction components, origins on a box face, NaN directions") {
  Scene s;
  s.add_material(Material{});
  for (int i = 0; i < 500; ++i) {
    Vec3 c(uni(-5, 5), uni(-5, 5), uni(-5, 5));
    uint32_t a = s.tris.add_vertex(c), b = s.tris.add_vertex(c + Vec3(uni(0, 1), 0, 0)),
             d = s.tris.add_vertex(c + Vec3(0, uni(0, 1), uni(0, 1)));
    s.tris.add_triangle(a, b, d, 0);
  }
  s.finalize();
  Bvh bvh = build_bvh(s);
  Accel acc(s, bvh);
  TraceCounters tc;
  size_t differ = 0, n = 0;
  const Bounds3 box = bvh.bounds;
  for (int k = 0; k < 20000; ++k) {
    Ray r;
    r.o = Vec3(uni(-6, 6), uni(-6, 6), uni(-6, 6));
    Vec3 d(0.f);
    d[k % 3] = (k & 8) ? 1.f : -1.f;
    if (k & 16) d[(k + 1) % 3] = uni(-1, 1);  // one or two zero components
    r.d = glm::normalize(d);
    if (k & 32) r.o[k % 3] = (k & 64) ? box.lo[k % 3] : box.hi[k % 3];  // on a face of the root box
    Hit a = acc.closest(r, tc), b = brute_force_closest(s, r);
    differ += a.prim != b.prim || (a.valid() && a.t != b.t);
    ++n;
  }
  uint64_t rejected_before = tc.rejected_rays;
  Ray bad;
  bad.o = Vec3(0.f);
  bad.d = Vec3(NAN, 0.f, 1.f);
  Hit h = acc.closest(bad, tc);
  bool occ = acc.occluded(bad, tc);
  bad.d = Vec3(0.f);
  Hit h0 = acc.closest(bad, tc);
  MESSAGE(n << " axis-aligned / on-face rays: " << differ
            << " differ from brute force; NaN and zero directions rejected: " << tc.rejected_rays - rejected_before);
  CHECK(differ == 0);
  CHECK_FALSE(h.valid());
  CHECK_FALSE(occ);
  CHECK_FALSE(h0.valid());
  CHECK(tc.rejected_rays - rejected_before == 3);
}

namespace {

/// The exact slab interval of box [lo, hi] for the float ray (o, d) in long double, per axis; an
/// axis with d = 0 keeps the whole line when lo <= o <= hi and empties the interval otherwise.
void exact_slabs(const Vec3& lo, const Vec3& hi, const Vec3& o, const Vec3& d, long double& t0, long double& t1) {
  t0 = -INFINITY;
  t1 = INFINITY;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.f) {
      if (o[a] < lo[a] || o[a] > hi[a]) t0 = INFINITY;
      continue;
    }
    long double u = ((long double)lo[a] - o[a]) / d[a], v = ((long double)hi[a] - o[a]) / d[a];
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
  }
}

}  // namespace

TEST_CASE("ray/box: the node test never misses a box the exact segment touches (ends on entry, starts at exit, grazes)") {
  // Segments that end within one float step past the box's entry, start within one step before
  // its exit, or run in one of its faces: the exact segment touches the box (long double says so
  // with margin to spare over its own rounding), so the conservative test must pass, for boxes
  // from 1e-3 to 1e4 in size, 1 to 1e4 away from the world's origin.
  size_t cases = 0, missed = 0, skipped = 0, empty_hit = 0;
  for (int k = 0; k < 200000; ++k) {
    const float scale = std::pow(10.f, uni(-3.f, 4.f)), off = std::pow(10.f, uni(0.f, 4.f)) * (k & 1 ? 1.f : -1.f);
    Vec3 lo(uni(-1, 1), uni(-1, 1), uni(-1, 1)), ext(uni(0.01f, 1), uni(0.01f, 1), uni(0.01f, 1));
    lo = lo * scale + Vec3(off);
    const Vec3 hi = lo + ext * scale;
    Ray r;
    r.o = Vec3(uni(-3, 3), uni(-3, 3), uni(-3, 3)) * scale + Vec3(off);
    const Vec3 aim = lo + Vec3(uni(), uni(), uni()) * (hi - lo);  // a point of the box
    r.d = aim - r.o;
    if (!(glm::length(r.d) > 0.f)) continue;
    r.d = glm::normalize(r.d);
    const int kind = k % 4;
    if (kind == 3) {  // grazing: the ray in the plane of a face
      const int a = (k / 4) % 3;
      r.o[a] = (k & 8) ? lo[a] : hi[a];
      r.d[a] = 0.f;
      if (r.d == Vec3(0.f)) continue;
    }
    long double t0, t1;
    exact_slabs(lo, hi, r.o, r.d, t0, t1);
    if (!(t0 <= t1) || t1 < 0) continue;  // the line misses the box, or it lies behind
    const long double slack = 1e-12L * std::max<long double>(std::fabs(t0), std::fabs(t1));
    if (kind == 0) {  // the segment ends just past the entry
      if (t0 <= 0) continue;
      r.tmin = 0.f;
      r.tmax = float(t0 + slack);
      if ((long double)r.tmax < t0 + slack) r.tmax = next_float_up(r.tmax);
    } else if (kind == 1) {  // the segment starts just before the exit
      r.tmin = float(t1 - slack);
      if ((long double)r.tmin > t1 - slack) r.tmin = next_float_down(r.tmin);
      if (r.tmin < 0.f) continue;
      r.tmax = kInf;
    } else {  // a segment that contains the whole interval, or the grazing ray
      r.tmin = 0.f;
      r.tmax = kInf;
    }
    if (t1 - t0 < slack && kind >= 2) {
      ++skipped;  // touching a corner or edge only: too close to call in long double
      continue;
    }
    WideNode n;
    for (int lane = 0; lane < kNodeWidth; ++lane)
      for (int a = 0; a < 3; ++a) {
        // Lane 0 is the box; the others are empty (lo > hi).
        n.bounds[2 * a][lane] = lane == 0 ? lo[a] : kInf;
        n.bounds[2 * a + 1][lane] = lane == 0 ? hi[a] : -kInf;
      }
    for (int lane = 0; lane < kNodeWidth; ++lane) n.child[lane] = lane == 0 ? ref::make_node(0) : kEmptyChild;
    const BoxRay br(r);
    vfloatN tnear;
    const uint32_t mask = intersect_node(n, br, r.tmin, r.tmax, tnear);
    ++cases;
    missed += (mask & 1u) == 0;
    empty_hit += (mask & ~1u) != 0;  // empty lanes are never hit
  }
  MESSAGE(cases << " touching segments tested (" << skipped << " corner cases skipped): " << missed << " missed, " << empty_hit
                << " with an empty lane hit");
  CHECK(cases > 100000);
  CHECK(missed == 0);
  CHECK(empty_hit == 0);
}
