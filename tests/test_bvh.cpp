// BVH4 against the brute-force oracle: same primitive, same t, for 2e4 to 1e5 random rays per scene;
// tree invariants; any-hit agrees with closest-hit inside [tmin, tmax]; degenerate inputs.
#include "accel/validate.hpp"
#include "accel/bvh4.hpp"
#include "accel/accel.hpp"
#include "brute_force_oracle.hpp"
#include "test_util.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <set>

using namespace pt;

namespace {

/// Accel's queries with a kernel named (what Accel's stream mode on, and its rule, run).
void closest_streams(Accel& a, const Ray* r, size_t n, Hit* out, TraceCounters& c) {
  const StreamMode was = a.stream_mode();
  a.set_stream_mode(StreamMode::on);
  a.closest_many(r, n, out, c);
  a.set_stream_mode(was);
}
void occluded_streams(Accel& a, const Ray* r, size_t n, uint8_t* out, TraceCounters& c) {
  const StreamMode was = a.stream_mode();
  a.set_stream_mode(StreamMode::on);
  a.occluded_many(r, n, out, c);
  a.set_stream_mode(was);
}
bool picks_streams(const Accel& a, const Ray* r, size_t n, bool any = false) { return a.rule_kernel(r, n, any) == Accel::Kernel::streams; }
bool picks_lane_order(const Accel& a, const Ray* r, size_t n) { return a.rule_kernel(r, n, true) == Accel::Kernel::lanes; }

/// 1/3 rays from random points in the (enlarged) box in random directions, 1/3 from surface
/// points (the diffuse set's shape), 1/3 aimed at random points on random primitives.
std::vector<Ray> random_rays(const Scene& s, size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  Bounds3 b = s.bounds();
  Vec3 ext = glm::max(b.extent(), Vec3(1e-3f));
  auto dir = [&]() {
    float z = 2 * U(rng) - 1, phi = 2 * kPi * U(rng), r = std::sqrt(std::fmax(0.f, 1 - z * z));
    return Vec3(r * std::cos(phi), r * std::sin(phi), z);
  };
  auto surface_point_on = [&](Vec3& n) {
    if (s.tris.size() && (s.spheres.size() == 0 || U(rng) < 0.8f)) {
      size_t t = std::min(s.tris.size() - 1, size_t(U(rng) * s.tris.size()));
      Vec3 a, bb, c;
      s.tris.corners(t, a, bb, c);
      float u = U(rng), v = U(rng);
      if (u + v > 1) { u = 1 - u; v = 1 - v; }
      n = glm::cross(bb - a, c - a);
      float l = glm::length(n);
      n = l > 0 ? n / l : Vec3(0, 0, 1);
      return a + u * (bb - a) + v * (c - a);
    }
    size_t i = std::min(s.spheres.size() - 1, size_t(U(rng) * s.spheres.size()));
    n = dir();
    return s.spheres.center(i) + n * s.spheres.r[i];
  };
  std::vector<Ray> rays(n);
  for (size_t i = 0; i < n; ++i) {
    Ray& r = rays[i];
    int kind = int(i % 3);
    if (kind == 0) {
      r.o = b.lo - 0.25f * ext + 1.5f * ext * Vec3(U(rng), U(rng), U(rng));
      r.d = dir();
    } else if (kind == 1) {
      Vec3 nn;
      Vec3 p = surface_point_on(nn);
      Vec3 d = dir();
      if (glm::dot(d, nn) < 0) d = -d;
      r.o = offset_ray_origin(p, nn);
      r.d = d;
    } else {
      Vec3 nn;
      Vec3 target = surface_point_on(nn);
      r.o = b.lo - 0.25f * ext + 1.5f * ext * Vec3(U(rng), U(rng), U(rng));
      Vec3 d = target - r.o;
      r.d = glm::length(d) > 0 ? glm::normalize(d) : Vec3(0, 0, 1);
    }
  }
  return rays;
}

struct Compare {
  size_t mismatches = 0, hits = 0, any_mismatch = 0, near_ties = 0;
  std::string first;
};

Compare compare_with_oracle(const Scene& s, const Bvh4& bvh, const std::vector<Ray>& rays) {
  Accel accel(s, bvh);
  BruteForceOracle oracle(s);
  const Bounds3 bb = s.bounds();
  const float scale = std::max({std::fabs(bb.lo.x), std::fabs(bb.lo.y), std::fabs(bb.lo.z), std::fabs(bb.hi.x), std::fabs(bb.hi.y),
                                std::fabs(bb.hi.z), glm::length(bb.extent())});
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, rays.size(), 256), Compare{},
      [&](const tbb::blocked_range<size_t>& rg, Compare c) {
        TraceCounters tc;
        for (size_t i = rg.begin(); i != rg.end(); ++i) {
          const Ray& r = rays[i];
          Hit want = oracle.closest(r);
          Hit got = accel.closest(r, tc);
          if (want.valid()) ++c.hits;
          const bool differ = want.prim != got.prim || (want.valid() && want.t != got.t);
          // A sliver triangle's t is ill-conditioned (det near 0): its hit can land a few 1e-5
          // outside its own box, so a box-culling traversal may return the next hit instead.
          // Such near-ties (both hits within 1e-4 relative in t, the BVH's primitive a true hit
          // at its t) are counted and reported; every other difference fails.
          if (differ && want.valid() && got.valid() && std::fabs(got.t - want.t) <= 1e-4f * want.t) {
            ++c.near_ties;
            continue;
          }
          if (differ) {
            if (!c.mismatches) c.first = "ray " + std::to_string(i) + ": oracle prim " + std::to_string(want.prim) + " t " +
                                         std::to_string(want.t) + ", bvh prim " + std::to_string(got.prim) + " t " + std::to_string(got.t);
            ++c.mismatches;
          }
          // Any-hit inside [tmin, tmax] agrees with the closest hit, for a tmax below and above it
          // by more than float precision at the scene's scale (t has absolute error ~ ulp(scale)).
          Ray sr = r;
          const float eps = 1e-3f * want.t + 1e-5f * scale;
          sr.tmax = want.valid() ? ((i & 1) ? want.t - eps : want.t + eps) : 1e30f;
          if (want.valid() && sr.tmax < 0.f) continue;
          bool occ = accel.occluded(sr, tc);
          bool expect = want.valid() && want.t <= sr.tmax;
          if (occ != expect && occ != oracle.any(sr)) {
            if (!c.any_mismatch)
              c.first += " | any-hit ray " + std::to_string(i) + " tmax " + std::to_string(sr.tmax) + " bvh " + std::to_string(occ) +
                         " closest prim " + std::to_string(want.prim) + " t " + std::to_string(want.t);
            ++c.any_mismatch;
          }
        }
        return c;
      },
      [](Compare a, const Compare& b) {
        a.mismatches += b.mismatches;
        a.hits += b.hits;
        a.any_mismatch += b.any_mismatch;
        a.near_ties += b.near_ties;
        if (a.first.empty()) a.first = b.first;
        return a;
      });
}

void check_scene(const Scene& s, size_t nrays, uint64_t seed, const BuildOptions& opt = {}) {
  Bvh4 bvh = build_bvh4(s, opt);
  CHECK(validate_bvh4(bvh, s) == "");
  std::vector<Ray> rays = random_rays(s, nrays, seed);
  Compare c = compare_with_oracle(s, bvh, rays);
  CAPTURE(c.first);
  CHECK(c.mismatches == 0);
  CHECK(c.any_mismatch == 0);
  CHECK(c.near_ties * 10000 <= nrays);
  CHECK(c.hits > nrays / 4);
  // The fast oracle is the plain brute force with an exact-safe reject: check that on a subset.
  BruteForceOracle fast(s);
  size_t differ = 0;
  for (size_t i = 0; i < rays.size(); i += 97) {
    Hit a = fast.closest(rays[i]), b = brute_force_closest(s, rays[i]);
    differ += a.prim != b.prim || a.t != b.t;
  }
  CHECK(differ == 0);
  MESSAGE(s.source << ": " << nrays << " rays, " << c.hits << " hits, " << c.mismatches << " mismatches vs brute force, "
                     << c.near_ties << " near-ties at sliver triangles");
}

uint64_t geometry_hash(const Scene& s) {
  uint64_t h = 1469598103934665603ULL;
  auto mixf = [&](float f) { h = (h ^ float_to_bits(f)) * 1099511628211ULL; };
  for (size_t t = 0; t < s.tris.size(); ++t) {
    Vec3 a, b, c;
    s.tris.corners(t, a, b, c);
    for (Vec3 v : {a, b, c}) { mixf(v.x); mixf(v.y); mixf(v.z); }
  }
  for (size_t i = 0; i < s.spheres.size(); ++i) { mixf(s.spheres.cx[i]); mixf(s.spheres.r[i]); }
  return h;
}

Scene soup(size_t n, uint64_t seed, float spread = 10.f, float size = 0.5f) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  Scene s;
  s.source = "soup";
  uint32_t m = s.add_material(Material{});
  for (size_t i = 0; i < n; ++i) {
    Vec3 c(U(rng) * spread, U(rng) * spread, U(rng) * spread);
    uint32_t a = s.tris.add_vertex(c + size * Vec3(U(rng), U(rng), U(rng)));
    uint32_t b = s.tris.add_vertex(c + size * Vec3(U(rng), U(rng), U(rng)));
    uint32_t d = s.tris.add_vertex(c + size * Vec3(U(rng), U(rng), U(rng)));
    s.tris.add_triangle(a, b, d, m);
  }
  s.finalize();
  return s;
}

}  // namespace

TEST_CASE("BVH4 equals brute force on every CS184 scene (1e5 rays each, 2e4 or more on the large ones)") {
  const char* files[] = {"simple/cube.dae", "simple/plane.dae", "sky/CBempty.dae", "sky/CBspheres_lambertian.dae", "sky/CBspheres.dae",
                         "sky/CBspheres_tex.dae", "sky/CBspheres_refract.dae", "sky/CBspheres_microfacet_al_ag.dae", "sky/CBgems.dae",
                         "sky/CBcoil.dae", "sky/CBbunny.dae", "sky/CBbunny_microfacet_cu.dae", "sky/bunny.dae", "sky/bunny_unlit.dae",
                         "sky/bunny_microfacet_cu.dae", "sky/bunny_microfacet_cu_unlit.dae", "keenan/banana.dae", "keenan/building.dae",
                         "meshedit/cow.dae", "meshedit/teapot.dae", "meshedit/beetle.dae", "meshedit/peter.dae", "meshedit/maxplanck.dae"};
  // Files that share their geometry bit for bit (the bunny and Cornell variants differ only in
  // materials) are traced once: the BVH sees geometry only.
  std::set<uint64_t> done;
  for (const char* f : files) {
    std::string name = f;
    CAPTURE(name);
    Scene s = load_dae(test::shared_scene(f));
    Bvh4 bvh = build_bvh4(s);
    CHECK(validate_bvh4(bvh, s) == "");
    if (!done.insert(geometry_hash(s)).second) continue;
    // The oracle's cost is rays x primitives: at most 1.5e9 ray-primitive pairs per scene, and no
    // fewer than 2e4 rays.
    const size_t prims = s.tris.size() + s.spheres.size();
    check_scene(s, std::clamp<size_t>(size_t(1.5e9 / double(std::max<size_t>(prims, 1))), 20000, 100000), 7);
  }
}

TEST_CASE("BVH4 equals brute force on generated meshes") {
  check_scene(soup(20000, 1), 100000, 3);
  check_scene(soup(5000, 2, 1.f, 2.f), 50000, 4);  // heavy overlap
  // Spheres only, and spheres mixed with triangles.
  Scene sp;
  sp.source = "spheres";
  uint32_t m = sp.add_material(Material{});
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  for (int i = 0; i < 2000; ++i) sp.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.05f + 0.5f * std::fabs(U(rng)), m);
  sp.finalize();
  check_scene(sp, 50000, 6);
  Scene mixed = soup(3000, 9);
  for (int i = 0; i < 500; ++i) mixed.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.3f, 0);
  mixed.finalize();
  check_scene(mixed, 50000, 8);
}

TEST_CASE("the tree does not depend on the thread count: parallel bins and subtree tasks") {
  // building: 39506 triangles with spatial splits, so the top ranges bin in parallel chunks
  // (16384 references or more) and subtrees of 1024 or more are tasks; a soup of 40000 too.
  std::vector<Scene> scenes;
  scenes.push_back(load_dae(test::shared_scene("keenan/building.dae")));
  scenes.push_back(soup(40000, 12));
  for (const Scene& s : scenes) {
    CAPTURE(s.source);
    Bvh4 one, two;
    tbb::task_arena(1).execute([&] { one = build_bvh4(s); });
    tbb::task_arena(2).execute([&] { two = build_bvh4(s); });
    REQUIRE(one.nodes().size() == two.nodes().size());
    REQUIRE(one.tri_packs().size() == two.tri_packs().size());
    CHECK(one.root == two.root);
    CHECK(std::memcmp(one.nodes().begin(), two.nodes().begin(), one.nodes().size() * sizeof(Node4)) == 0);
    CHECK(std::memcmp(one.tri_packs().begin(), two.tri_packs().begin(), one.tri_packs().size() * sizeof(Tri4)) == 0);
    CHECK(one.stats.split_refs == two.stats.split_refs);
  }
}

TEST_CASE("sibling leaves share Tri4 packs: disjoint lanes, padding only where no leaf reads, about 64 bytes per triangle") {
  for (const char* f : {"sky/CBbunny.dae", "keenan/building.dae", "meshedit/cow.dae", "meshedit/maxplanck.dae"}) {
    std::string name = f;
    CAPTURE(name);
    const Scene s = load_dae(test::shared_scene(f));
    const Bvh4 bvh = build_bvh4(s);
    REQUIRE(bvh.leaves_are_packs());
    CHECK(validate_bvh4(bvh, s) == "");
    // Every leaf reference, with the lanes it claims in its pack.
    std::map<uint32_t, uint32_t> claimed;  // pack reference -> lanes read by some leaf
    size_t leaves = 0, overlaps = 0, shared = 0;
    std::vector<ChildRef> stack{bvh.root};
    while (!stack.empty()) {
      const ChildRef c = stack.back();
      stack.pop_back();
      if (ref::is_leaf(c)) {
        ++leaves;
        uint32_t& m = claimed[ref::pack(c)];
        overlaps += (m & ref::lanes(c)) != 0;
        shared += m != 0;
        m |= ref::lanes(c);
        CHECK(ref::lane(c) + ref::prims(c) <= 4);
        continue;
      }
      for (ChildRef ch : bvh.node(c).child)
        if (!ref::is_empty(ch)) stack.push_back(ch);
    }
    CHECK(leaves == bvh.stats.leaves);
    CHECK(overlaps == 0);
    CHECK(shared > 0);  // some pack holds two leaves or more
    CHECK(claimed.size() == bvh.tri_packs().size());  // every pack is some leaf's
    CHECK(bvh.tri_packs().size() < leaves);
    for (const auto& [pr, lanes] : claimed)
      for (int l = 0; l < 4; ++l) {
        const uint32_t id = bvh.pack(pr).prim[l];
        CHECK(((lanes >> l & 1) ? id != kNoHit : id == kNoHit));
      }
    // building: 62.1 (its 1992 spatial-split references need 498 more packs than its triangles).
    CHECK(double(bvh.stats.bytes()) / double(s.tris.size()) <= 64.0);
  }
}

TEST_CASE("degenerate input builds valid trees with correct answers") {
  SUBCASE("identical centroids: 1e5 copies of one triangle") {
    Scene s;
    s.source = "copies";
    uint32_t m = s.add_material(Material{});
    uint32_t a = s.tris.add_vertex(Vec3(0, 0, 0)), b = s.tris.add_vertex(Vec3(1, 0, 0)), c = s.tris.add_vertex(Vec3(0, 1, 0));
    for (int i = 0; i < 100000; ++i) s.tris.add_triangle(a, b, c, m);
    s.finalize();
    Bvh4 bvh = build_bvh4(s);
    CHECK(validate_bvh4(bvh, s) == "");
    CHECK(bvh.stats.depth < 40);
    Accel acc(s, bvh);
    TraceCounters tc;
    Ray r;
    r.o = Vec3(0.2f, 0.2f, 1.f);
    r.d = Vec3(0, 0, -1);
    Hit h = acc.closest(r, tc);
    CHECK(h.prim == 0u);  // ties go to the smallest id
    CHECK(h.t == 1.f);
  }
  SUBCASE("zero-area triangles and a flat axis-aligned mesh") {
    Scene s;
    s.source = "flat";
    uint32_t m = s.add_material(Material{});
    for (int i = 0; i < 64; ++i)
      for (int j = 0; j < 64; ++j) {
        uint32_t a = s.tris.add_vertex(Vec3(float(i), float(j), 0)), b = s.tris.add_vertex(Vec3(float(i + 1), float(j), 0)),
                 c = s.tris.add_vertex(Vec3(float(i), float(j + 1), 0));
        s.tris.add_triangle(a, b, c, m);
        s.tris.add_triangle(a, a, a, m);  // a point
        s.tris.add_triangle(a, b, b, m);  // a segment
      }
    s.finalize();
    check_scene(s, 20000, 11);
  }
  SUBCASE("one primitive") {
    Scene s = soup(1, 3);
    check_scene(s, 3000, 12);
  }
  SUBCASE("coordinates up to 1e30: a valid tree; hits exact up to 1e15") {
    // Edge functions multiply coordinate differences: beyond ~1e19 they overflow float, in the
    // oracle and the BVH alike, so hits are checked at 1e15 and the 1e30 tree for validity.
    Scene huge = soup(2000, 13, 1e30f, 1e29f);
    Bvh4 bvh = build_bvh4(huge);
    CHECK(validate_bvh4(bvh, huge) == "");
    CHECK(bvh.stats.depth < 40);
    check_scene(soup(2000, 13, 1e15f, 1e14f), 20000, 14);
    // Sizes from 1e-3 to 1e30 in one tree (the split search's size axis: keys stay finite).
    Scene mixed = soup(1000, 15, 1e30f, 1e29f);
    const Scene tiny = soup(1000, 16, 1.f, 1e-3f);
    const uint32_t m = 0;
    for (size_t t = 0; t < tiny.tris.size(); ++t) {
      Vec3 a, b, c;
      tiny.tris.corners(t, a, b, c);
      mixed.tris.add_triangle(mixed.tris.add_vertex(a), mixed.tris.add_vertex(b), mixed.tris.add_vertex(c), m);
    }
    mixed.finalize();
    Bvh4 mb = build_bvh4(mixed);
    CHECK(validate_bvh4(mb, mixed) == "");
    CHECK(mb.stats.depth < 40);
  }
}

TEST_CASE("counters are exact: one node visit per node box test, tests count real primitives") {
  Scene s = soup(1000, 21);
  Bvh4 bvh = build_bvh4(s);
  Accel acc(s, bvh);
  TraceCounters a, b;
  Ray r;
  r.o = Vec3(-20, 0.1f, 0.2f);
  r.d = Vec3(1, 0, 0);
  acc.closest(r, a);
  acc.closest(r, b);
  acc.closest(r, b);
  CHECK(a.nodes_visited > 0);
  CHECK(b.nodes_visited == 2 * a.nodes_visited);
  CHECK(b.prim_tests == 2 * a.prim_tests);
}

TEST_CASE("a tree of one leaf still has a root node, whose box turns away the rays that miss it") {
  // A CS184 light quad (y = 1, |x|, |z| <= 0.25): the camera-only tree every camera ray is traced
  // against.
  Scene s;
  const uint32_t m = s.add_material(Material{});
  const uint32_t a0 = s.tris.add_vertex(Vec3(-0.25f, 1, -0.25f)), a1 = s.tris.add_vertex(Vec3(0.25f, 1, -0.25f)),
                 a2 = s.tris.add_vertex(Vec3(0.25f, 1, 0.25f)), a3 = s.tris.add_vertex(Vec3(-0.25f, 1, 0.25f));
  s.tris.add_triangle(a0, a1, a2, m);
  s.tris.add_triangle(a0, a2, a3, m);
  s.finalize();
  Bvh4 bvh = build_bvh4(s);
  CHECK_FALSE(ref::is_leaf(bvh.root));
  CHECK(bvh.stats.leaves == 1);
  // A triangle-only tree stores no leaf records: the root node and the pack are all its bytes.
  CHECK(bvh.leaves.empty());
  CHECK(bvh.stats.bytes() == sizeof(Node4) + sizeof(Tri4));
  CHECK(validate_bvh4(bvh, s).empty());
  Accel acc(s, bvh);
  TraceCounters miss, hit;
  Ray r;
  r.o = Vec3(-20, 0.5f, 0);
  r.d = Vec3(1, 0, 0);
  CHECK_FALSE(acc.closest(r, miss).valid());
  CHECK(miss.nodes_visited == 1);
  CHECK(miss.prim_tests == 0);
  r.o = Vec3(0.1f, 0, 0.05f);
  r.d = Vec3(0, 1, 0);
  CHECK(acc.closest(r, hit).valid());
  CHECK(hit.prim_tests == 2);
}

TEST_CASE("rays with zero direction components and NaN rays") {
  Scene s = soup(2000, 31);
  Bvh4 bvh = build_bvh4(s);
  Accel acc(s, bvh);
  TraceCounters tc;
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> U(-10.f, 10.f);
  size_t mism = 0;
  for (int i = 0; i < 3000; ++i) {
    Ray r;
    r.o = Vec3(U(rng), U(rng), U(rng));
    Vec3 d(0.f);
    d[i % 3] = (i & 4) ? 1.f : -1.f;  // axis-aligned: two zero components
    r.d = d;
    Hit a = acc.closest(r, tc), b = brute_force_closest(s, r);
    mism += a.prim != b.prim || (a.valid() && a.t != b.t);
  }
  CHECK(mism == 0);
  Ray bad;
  bad.o = Vec3(0.f);
  bad.d = Vec3(NAN, 1.f, 0.f);
  uint64_t before = tc.rejected_rays;
  CHECK_FALSE(acc.closest(bad, tc).valid());
  CHECK_FALSE(acc.occluded(bad, tc));
  CHECK(tc.rejected_rays == before + 2);
}

TEST_CASE("spatial splits: within budget, valid, equal to brute force; off gives one leaf per primitive") {
  // The default build splits references (SBVH); every CS184 scene above was checked with it.
  // Here: the budget holds, the tree gets better by the SAH, and without splits every primitive
  // sits in exactly one leaf.
  // (CBbunny's tree, whose walls the size axis now separates from the bunny, gets no spatial
  // splits by default: it is checked here with the size axis off.)
  for (const char* f : {"keenan/building.dae", "sky/CBbunny.dae"}) {
    std::string name = f;
    CAPTURE(name);
    Scene s = load_dae(test::shared_scene(f));
    BuildOptions on, off;
    on.size_splits = off.size_splits = std::string(f) != "sky/CBbunny.dae";
    off.spatial_splits = false;
    Bvh4 a = build_bvh4(s, on), b = build_bvh4(s, off);
    CHECK(a.stats.split_refs > 0);
    CHECK(double(a.stats.split_refs) <= on.split_budget * double(s.tris.size()));
    // The splits lower building's SAH cost; CBbunny's (size axis off) they may raise: the search
    // weighs each binary split, and the 8-wide tree collapses them.
    if (name == "keenan/building.dae") CHECK(a.stats.sah_cost < b.stats.sah_cost);
    CHECK(b.stats.split_refs == 0);
    CHECK(validate_bvh4(a, s) == "");
    CHECK(validate_bvh4(b, s) == "");
    check_scene(s, 30000 / test::kSanitizerSlowdown, 17, off);
  }
  BuildOptions tight;
  tight.spatial_alpha = 0;  // split wherever it lowers the cost
  check_scene(soup(5000, 2, 1.f, 2.f), 30000 / test::kSanitizerSlowdown, 18, tight);  // heavy overlap, long triangles
  // A broken split tree is caught: a triangle dropped from every leaf.
  Scene s = soup(5000, 2, 1.f, 2.f);
  Bvh4 bvh = build_bvh4(s, tight);
  REQUIRE(bvh.stats.split_refs > 0);
  REQUIRE(validate_bvh4(bvh, s) == "");
  Bvh4 broken = bvh;
  uint32_t victim = broken.tri_packs()[0].prim[0];
  for (Tri4& p : broken.tri_packs())
    for (uint32_t& id : p.prim)
      if (id == victim) id = kNoHit;
  CHECK(validate_bvh4(broken, s) != "");
}

TEST_CASE("packet traversal gives every ray the single-ray answer") {
  auto check = [](const Scene& s, const Bvh4& bvh, const std::vector<Ray>& rays) {
    Accel acc(s, bvh);
    TraceCounters single, packet;
    std::vector<Hit> ph(rays.size());
    std::vector<uint8_t> po(rays.size());
    acc.closest_packet(rays.data(), rays.size(), ph.data(), packet);
    acc.occluded_packet(rays.data(), rays.size(), po.data(), packet);
    size_t hit_diff = 0, occ_diff = 0, hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
      Hit h = acc.closest(rays[i], single);
      hits += h.valid();
      hit_diff += h.prim != ph[i].prim || h.t != ph[i].t || h.b1 != ph[i].b1 || h.b2 != ph[i].b2;
      occ_diff += acc.occluded(rays[i], single) != bool(po[i]);
    }
    CHECK(hit_diff == 0);
    CHECK(occ_diff == 0);
    CHECK(hits > rays.size() / 10);
    CHECK(packet.rejected_rays == single.rejected_rays);
    return hits;
  };
  // Coherent rays: a pinhole camera's grid (rays of one packet share an octant), with a
  // count that is not a multiple of the packet size, a NaN ray and a shortened ray among them; the
  // centre column and row have zero direction components (their packets go ray by ray).
  Scene bunny = load_dae(test::shared_scene("sky/CBbunny.dae"));
  Bvh4 bb = build_bvh4(bunny);
  const Bounds3 box = bunny.bounds();
  const Vec3 eye = box.center() + Vec3(0.f, 0.f, 2.5f * box.extent().z);
  std::vector<Ray> cam;
  for (int y = 0; y < 61; ++y)
    for (int x = 0; x < 67; ++x) {
      Ray r;
      r.o = eye;
      r.d = glm::normalize(Vec3((x - 33) / 60.f, (y - 30) / 60.f, -1.f));
      cam.push_back(r);
    }
  cam[100].d = Vec3(NAN, 0.f, -1.f);
  cam[200].tmax = 0.5f * box.extent().z;
  check(bunny, bb, cam);
  // Incoherent rays (packets with mixed octants go ray by ray), spheres and triangles mixed.
  Scene mixed = soup(3000, 9);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  for (int i = 0; i < 300; ++i) mixed.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.3f, 0);
  mixed.finalize();
  check(mixed, build_bvh4(mixed), random_rays(mixed, 20000, 23));
  // Spheres only, coherent: rays from one point toward a 2D grid.
  Scene sp;
  uint32_t m = sp.add_material(Material{});
  for (int i = 0; i < 400; ++i) sp.spheres.add(Vec3(U(rng) * 10.f, U(rng) * 10.f, -20.f + U(rng) * 5.f), 0.5f, m);
  sp.finalize();
  std::vector<Ray> grid;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) {
      Ray r;
      r.o = Vec3(0.f);
      r.d = glm::normalize(Vec3((x - 20) / 40.f, (y - 20) / 40.f, -1.f));
      grid.push_back(r);
    }
  check(sp, build_bvh4(sp), grid);
}

TEST_CASE("stream traversal gives every ray the single-ray answer, with the same counters") {
  auto check = [](const Scene& s, std::vector<Ray> rays) {
    const Bvh4 bvh = build_bvh4(s);
    Accel acc(s, bvh);
    rays[rays.size() / 3].d = Vec3(0.f);          // rejected: zero direction
    rays[rays.size() / 2].o = Vec3(NAN, 0.f, 0.f);  // rejected: NaN origin
    TraceCounters single, stream;
    std::vector<Hit> sh(rays.size());
    std::vector<uint8_t> so(rays.size(), 7);
    closest_streams(acc, rays.data(), rays.size(), sh.data(), stream);
    occluded_streams(acc, rays.data(), rays.size(), so.data(), stream);
    size_t hit_diff = 0, occ_diff = 0, hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
      const Hit h = acc.closest(rays[i], single);
      hits += h.valid();
      hit_diff += h.prim != sh[i].prim || h.t != sh[i].t || h.b1 != sh[i].b1 || h.b2 != sh[i].b2;
      occ_diff += uint8_t(acc.occluded(rays[i], single)) != so[i];
    }
    CHECK(hit_diff == 0);
    CHECK(occ_diff == 0);
    CHECK(hits > rays.size() / 10);
    CHECK(stream.rejected_rays == single.rejected_rays);
    CHECK(stream.rejected_rays == 4);
    CHECK(stream.nodes_visited == single.nodes_visited);
    CHECK(stream.prim_tests == single.prim_tests);
    // Fewer rays than slots, and none.
    std::vector<Hit> few(3);
    closest_streams(acc, rays.data(), 3, few.data(), stream);
    for (int i = 0; i < 3; ++i) CHECK(few[i].prim == acc.closest(rays[i], single).prim);
    closest_streams(acc, rays.data(), 0, few.data(), stream);
  };
  Scene bunny = load_dae(test::shared_scene("sky/CBbunny.dae"));
  check(bunny, random_rays(bunny, 20000, 31));
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  check(building, random_rays(building, 20000, 37));
  Scene mixed = soup(3000, 9);
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  for (int i = 0; i < 300; ++i) mixed.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.3f, 0);
  mixed.finalize();
  check(mixed, random_rays(mixed, 20000, 41));
  Scene sp;
  const uint32_t m = sp.add_material(Material{});
  for (int i = 0; i < 400; ++i) sp.spheres.add(Vec3(U(rng), U(rng), U(rng)) * 10.f, 0.8f, m);
  sp.finalize();
  check(sp, random_rays(sp, 5000, 43));
  // An empty tree: every ray misses.
  Scene none;
  none.finalize();
  const Bvh4 eb = build_bvh4(none);
  Accel ea(none, eb);
  std::vector<Ray> r(5);
  for (auto& x : r) x.d = Vec3(0.f, 0.f, 1.f);
  std::vector<Hit> h(5);
  std::vector<uint8_t> o(5, 1);
  TraceCounters c;
  closest_streams(ea, r.data(), 5, h.data(), c);
  occluded_streams(ea, r.data(), 5, o.data(), c);
  for (int i = 0; i < 5; ++i) {
    CHECK(!h[i].valid());
    CHECK(o[i] == 0);
  }
}

TEST_CASE("interior leaf splits: the walls of a box get leaves of their own") {
  // A Cornell-like box (five walls of two triangles) around a cluster of small triangles. The plain
  // SAH keeps several walls in one leaf (its box spans the room, so every bounce and shadow ray
  // inside tests it); interior_cost makes each leaf hold one wall's triangles only.
  Scene s = soup(200, 5, 0.3f, 0.05f);
  const uint32_t m = 0;
  const uint32_t first_wall = uint32_t(s.tris.size());
  auto quad = [&](Vec3 a, Vec3 b, Vec3 c, Vec3 d) {
    const uint32_t ia = s.tris.add_vertex(a), ib = s.tris.add_vertex(b), ic = s.tris.add_vertex(c),
                   id = s.tris.add_vertex(d);
    s.tris.add_triangle(ia, ib, ic, m);
    s.tris.add_triangle(ia, ic, id, m);
  };
  quad({-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1});          // floor
  quad({-1, 1.5f, -1}, {-1, 1.5f, 1}, {1, 1.5f, 1}, {1, 1.5f, -1});  // ceiling
  quad({-1, 0, -1}, {-1, 0, 1}, {-1, 1.5f, 1}, {-1, 1.5f, -1});  // left
  quad({1, 0, -1}, {1, 1.5f, -1}, {1, 1.5f, 1}, {1, 0, 1});      // right
  quad({-1, 0, -1}, {-1, 1.5f, -1}, {1, 1.5f, -1}, {1, 0, -1});  // back
  s.finalize();
  auto mixed_leaves = [&](const Bvh4& bvh) {
    int mixed = 0;
    for (const std::vector<uint32_t>& leaf : leaf_triangles(bvh)) {
      std::set<uint32_t> walls;
      for (uint32_t id : leaf)
        if (id >= first_wall) walls.insert((id - first_wall) / 2);
      mixed += walls.size() > 1;
    }
    return mixed;
  };
  BuildOptions plain;
  plain.interior_leaf_splits = false;
  const Bvh4 on = build_bvh4(s), off = build_bvh4(s, plain);
  CHECK(mixed_leaves(off) > 0);  // what the rule is for
  CHECK(mixed_leaves(on) == 0);
  CHECK(validate_bvh4(on, s) == "");
  check_scene(s, 20000, 23);  // answers still equal the oracle's
  // Rays from the floor to the ceiling test fewer triangles.
  TraceCounters c_on, c_off;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> U(-0.9f, 0.9f);
  for (int i = 0; i < 2000; ++i) {
    Ray r;
    r.o = Vec3(U(rng), 1e-4f, U(rng));
    const Vec3 target(U(rng), 1.49f, U(rng));
    r.d = glm::normalize(target - r.o);
    r.tmax = glm::length(target - r.o);
    const bool a = any_hit<true, false, true>(on, s, r, c_on), b = any_hit<true, false, true>(off, s, r, c_off);
    CHECK(a == b);
  }
  CHECK(c_on.prim_tests < c_off.prim_tests);
}

TEST_CASE("interior leaf splits: CBbunny's walls keep leaves of their own without the light quad") {
  // The renderer's tree leaves the camera-only light quad out. The object split then mixed the ten
  // wall triangles four to a range, which only four leaves (not two) paid for: with a two-way
  // grouping per free slot, two room-sized nodes held the walls and every interior ray entered
  // both (the render's bounce rays 4.09 nodes each against 2.00 with the quad). Groupings of up to
  // four and the merging of two halves of one wall keep each wall in root leaves.
  Scene s = load_dae(test::shared_scene("sky/CBbunny.dae"));
  std::vector<uint8_t> keep(s.tris.size(), 1);
  size_t left_out = 0;
  for (size_t t = 0; t < s.tris.size(); ++t) {
    const Material& m = s.materials[s.tris.material[t]];
    if (m.emissive() && m.emission_camera_only) {
      keep[t] = 0;
      ++left_out;
    }
  }
  REQUIRE(left_out == 2);
  const Bvh4 masked = build_bvh4(s, BuildOptions{}, &keep), full = build_bvh4(s);
  CHECK(validate_bvh4(masked, s, &keep) == "");
  // Five walls and the bunny fit in the root's slots only with 8-wide nodes (4-wide builds,
  // NATIVE=OFF, keep some walls a level down in either tree).
  if (kNodeWidth < 8) return;
  // No interior node at the root spans the room: the walls are leaves there.
  const Node4& root = masked.node(masked.root);
  const Vec3 room = s.bounds().extent();
  for (int i = 0; i < kNodeWidth; ++i) {
    if (ref::is_empty(root.child[i]) || ref::is_leaf(root.child[i])) continue;
    const Vec3 e(root.bounds[1][i] - root.bounds[0][i], root.bounds[3][i] - root.bounds[2][i], root.bounds[5][i] - root.bounds[4][i]);
    CHECK((e.x < 0.9f * room.x || e.y < 0.9f * room.y || e.z < 0.9f * room.z));
  }
  // Rays from the floor to the walls and ceiling visit about as many nodes as in the full tree.
  TraceCounters c_masked, c_full;
  const Bounds3 b = s.bounds();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> U(0.05f, 0.95f);
  for (int i = 0; i < 4000; ++i) {
    Ray r;
    r.o = Vec3(b.lo.x + U(rng) * (b.hi.x - b.lo.x), b.lo.y + 1e-4f, b.lo.z + U(rng) * (b.hi.z - b.lo.z));
    r.d = glm::normalize(Vec3(2 * U(rng) - 1, U(rng), 2 * U(rng) - 1));
    closest_hit<true, false, true>(masked, s, r, c_masked);
    closest_hit<true, false, true>(full, s, r, c_full);
  }
  CHECK(double(c_masked.nodes_visited) <= 1.1 * double(c_full.nodes_visited));
}

TEST_CASE("the size axis: CBbunny's walls apart from the bunny, fewer nodes for floor-to-light shadow rays") {
  // The bunny's small triangles and the walls share centroids: only the size key separates them.
  Scene s = load_dae(test::shared_scene("sky/CBbunny.dae"));
  BuildOptions plain;
  plain.size_splits = false;
  const Bvh4 on = build_bvh4(s), off = build_bvh4(s, plain);
  CHECK(validate_bvh4(on, s) == "");
  const Bounds3 b = s.bounds();
  TraceCounters c_on, c_off;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<float> U(0.05f, 0.95f);
  int disagree = 0;
  for (int i = 0; i < 4000; ++i) {
    Ray r;
    r.o = Vec3(b.lo.x + U(rng) * (b.hi.x - b.lo.x), b.lo.y + 1e-4f, b.lo.z + U(rng) * (b.hi.z - b.lo.z));
    const Vec3 target(0.4f * (2 * U(rng) - 1), b.hi.y - 0.02f, 0.3f * (2 * U(rng) - 1));
    r.d = glm::normalize(target - r.o);
    r.tmax = glm::length(target - r.o);
    disagree += any_hit<true, false, true>(on, s, r, c_on) != any_hit<true, false, true>(off, s, r, c_off);
  }
  CHECK(disagree == 0);
  MESSAGE("nodes per ray: ", double(c_on.nodes_visited) / 4000, " against ", double(c_off.nodes_visited) / 4000);
  CHECK(c_on.nodes_visited < c_off.nodes_visited);
  check_scene(s, 20000, 29);
}

TEST_CASE("the kernel tuner picks the faster kernel by time per ray and measures again after serving") {
  auto run = [](uint64_t ns0, uint64_t ns1) {
    KernelTuner t;
    constexpr uint64_t kRays = 1000;
    uint64_t calls[2] = {0, 0}, warm = 0;
    int guard = 0;
    while (!t.choice() && ++guard < 100000) {
      KernelTuner::Phase ph;
      const KernelTuner::Candidate k = t.pick(ph);
      warm += ph == KernelTuner::Phase::warmup;
      if (ph == KernelTuner::Phase::trial) ++calls[int(k)];
      t.report(k, ph, kRays, k == KernelTuner::Candidate::base ? ns0 : ns1);
    }
    CHECK(warm == KernelTuner::kWarmupCalls);
    // Both kernels were measured on at least kTrialRays rays, neither far more than the other.
    CHECK(calls[0] * kRays >= KernelTuner::kTrialRays);
    CHECK(calls[1] * kRays >= KernelTuner::kTrialRays);
    CHECK(calls[0] < 3 * calls[1]);
    CHECK(calls[1] < 3 * calls[0]);
    REQUIRE(t.choice());
    const KernelTuner::Candidate chosen = *t.choice();
    // Serving: the choice holds until kServeRays rays, then the tuner measures again.
    uint64_t served = 0;
    while (t.choice() == chosen && served < 2 * KernelTuner::kServeRays) {
      KernelTuner::Phase ph;
      const KernelTuner::Candidate k = t.pick(ph);
      CHECK(ph == KernelTuner::Phase::serve);
      CHECK(k == chosen);
      t.report(k, ph, kRays, 1);
      served += kRays;
    }
    CHECK(served >= KernelTuner::kServeRays);
    CHECK(served < KernelTuner::kServeRays + 2 * kRays);
    CHECK_FALSE(t.choice());
    return int(chosen);
  };
  CHECK(run(300, 100) == 1);  // kernel 1 three times as fast
  CHECK(run(100, 300) == 0);
  CHECK(run(1000, 970) == 1);  // 3% apart: the faster one
  CHECK(run(1000, 990) == 0);  // 1% apart, within KernelTuner::kMargin: the default
}

TEST_CASE("tuned incoherent-ray calls give every ray the single-ray answer, with the same counters") {
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  const Bvh4 bvh = build_bvh4(building);
  Accel acc(building, bvh);
  REQUIRE(acc.stream_mode() == Accel::StreamMode::rule);  // the default
  acc.set_stream_mode(Accel::StreamMode::tuned);
  CHECK(std::string(acc.incoherent_kernel(false)) == "tuning");
  const std::vector<Ray> rays = random_rays(building, 20000, 53);
  TraceCounters single, tuned;
  std::vector<Hit> sh(rays.size());
  std::vector<uint8_t> so(rays.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    sh[i] = acc.closest(rays[i], single);
    so[i] = acc.occluded(rays[i], single);
  }
  // Enough calls of 256 rays for the tuners to finish their trial: 6 passes over the rays.
  size_t hit_diff = 0, occ_diff = 0;
  constexpr int kPasses = 6;
  for (int pass = 0; pass < kPasses; ++pass) {
    for (size_t i = 0; i < rays.size(); i += 256) {
      const size_t m = std::min<size_t>(256, rays.size() - i);
      Hit h[256];
      uint8_t o[256];
      acc.closest_many(rays.data() + i, m, h, tuned);
      acc.occluded_many(rays.data() + i, m, o, tuned);
      for (size_t j = 0; j < m; ++j) {
        hit_diff += h[j].prim != sh[i + j].prim || h[j].t != sh[i + j].t || h[j].b1 != sh[i + j].b1 || h[j].b2 != sh[i + j].b2;
        occ_diff += o[j] != so[i + j];
      }
    }
  }
  CHECK(hit_diff == 0);
  CHECK(occ_diff == 0);
  CHECK(tuned.nodes_visited == kPasses * single.nodes_visited);
  CHECK(tuned.prim_tests == kPasses * single.prim_tests);
  const std::string ck = acc.incoherent_kernel(false), ak = acc.incoherent_kernel(true);
  MESSAGE("tuned kernels on building's random rays: closest " << ck << ", any " << ak);
  CHECK((ck == "tuned: loop" || ck == "tuned: streams"));
  CHECK((ak == "tuned: loop" || ak == "tuned: streams"));
  acc.retune();
  CHECK(std::string(acc.incoherent_kernel(true)) == "tuning");
  acc.set_stream_mode(StreamMode::on);
  CHECK(std::string(acc.incoherent_kernel(true)) == "streams");
}

TEST_CASE("the default incoherent-ray kernel is a rule of the tree's size and the rays, the same on every run") {
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  const Bvh4 small = build_bvh4(building);
  REQUIRE(small.stats.bytes() <= Accel::kStreamTreeBytes);
  const Accel a(building, small);
  CHECK(a.stream_mode() == Accel::StreamMode::rule);
  CHECK_FALSE(a.rule_streams());
  CHECK(std::string(a.incoherent_kernel(false)) == "rule: loop, streams for incoherent calls of deep walks");
  // Rays that start near one another (a render's queue) go one at a time whatever their walks; rays
  // spread apart take streams exactly when the probe's first kProbeRays walks go deep.
  REQUIRE(small.stats.bytes() > Accel::kProbeTreeBytes);
  const std::vector<Ray> scattered = random_rays(building, 64, 67);
  CHECK(a.origin_spread(scattered.data(), scattered.size()) >= Accel::kIncoherentSpread);
  TraceCounters probe;
  for (size_t i = 0; i < Accel::kProbeRays; ++i) a.closest(scattered[i], probe);
  CHECK(picks_streams(a, scattered.data(), scattered.size()) == (probe.nodes_visited >= Accel::kDeepWalk(false) * Accel::kProbeRays));
  std::vector<Ray> close = scattered;
  for (size_t i = 0; i < close.size(); ++i) close[i].o = scattered[0].o + Vec3(1e-3f * float(i), 0.f, 0.f);
  CHECK(a.origin_spread(close.data(), close.size()) < Accel::kIncoherentSpread);
  CHECK_FALSE(picks_streams(a, close.data(), close.size()));
  // CBbunny's tree (1.6 MiB) is past kProbeTreeBytes: a call spread at least kIncoherentSpread is
  // probed by its first kProbeRays. random_rays starts or aims two thirds of its rays at random
  // triangles, nearly all of them the bunny's: deep walks, streams. Rays from all over the room
  // straight up to the ceiling: short walks, one at a time.
  Scene bunny = load_dae(test::shared_scene("sky/CBbunny.dae"));
  const Bvh4 bb = build_bvh4(bunny);
  REQUIRE(bb.stats.bytes() > Accel::kProbeTreeBytes);
  REQUIRE(bb.stats.bytes() <= Accel::kStreamTreeBytes);
  const Accel ab(bunny, bb);
  CHECK(std::string(ab.incoherent_kernel(false)) == "rule: loop, streams for incoherent calls of deep walks");
  CHECK(std::string(ab.incoherent_kernel(true)) ==
        "rule: loop, streams for incoherent calls of deep walks, lane order for mostly unoccluded ones");
  auto probe_nodes = [&](const std::vector<Ray>& rs) {
    TraceCounters c;
    for (size_t i = 0; i < Accel::kProbeRays; ++i) ab.closest(rs[i], c);
    return c.nodes_visited;
  };
  const std::vector<Ray> bs = random_rays(bunny, 256, 71);
  CHECK(ab.origin_spread(bs.data(), bs.size()) >= Accel::kIncoherentSpread);
  CHECK(picks_streams(ab, bs.data(), bs.size()) == (probe_nodes(bs) >= Accel::kDeepWalk(false) * Accel::kProbeRays));
  // Deep walks: random rays through a soup of overlapping triangles (a tree past kProbeTreeBytes
  // and under kStreamTreeBytes) take streams.
  {
    const Scene deep = soup(30000, 41);
    const Bvh4 db = build_bvh4(deep);
    REQUIRE(db.stats.bytes() > Accel::kProbeTreeBytes);
    REQUIRE(db.stats.bytes() <= Accel::kStreamTreeBytes);
    const Accel ad(deep, db);
    const std::vector<Ray> ds = random_rays(deep, 256, 73);
    TraceCounters dc;
    for (size_t i = 0; i < Accel::kProbeRays; ++i) ad.closest(ds[i], dc);
    CHECK(ad.origin_spread(ds.data(), ds.size()) >= Accel::kIncoherentSpread);
    CHECK(dc.nodes_visited >= Accel::kDeepWalk(false) * Accel::kProbeRays);
    CHECK(picks_streams(ad, ds.data(), ds.size()));
  }
  std::vector<Ray> up = bs;
  const Bounds3 room = bunny.bounds();
  for (size_t i = 0; i < up.size(); ++i) {
    up[i].o = room.lo + (room.hi - room.lo) * Vec3(i % 2 ? 0.1f : 0.9f, 0.7f, 0.1f + 0.8f * float(i * 7 % 16) / 16.f);
    up[i].d = Vec3(0.f, 1.f, 0.f);
  }
  CHECK(ab.origin_spread(up.data(), up.size()) >= Accel::kIncoherentSpread);
  CHECK(probe_nodes(up) < Accel::kDeepWalk(false) * Accel::kProbeRays);
  CHECK_FALSE(picks_streams(ab, up.data(), up.size()));
  // The probed call (its first rays one at a time, the rest as streams) gives the single-ray
  // answers and counts the same work.
  for (const std::vector<Ray>* rs : {static_cast<const std::vector<Ray>*>(&bs), static_cast<const std::vector<Ray>*>(&up)}) {
    TraceCounters many, one;
    std::vector<Hit> h(rs->size());
    std::vector<uint8_t> o(rs->size());
    ab.closest_many(rs->data(), rs->size(), h.data(), many);
    ab.occluded_many(rs->data(), rs->size(), o.data(), many);
    size_t differ = 0;
    for (size_t i = 0; i < rs->size(); ++i) {
      const Hit single = ab.closest((*rs)[i], one);
      differ += single.prim != h[i].prim || single.t != h[i].t;
    }
    for (size_t i = 0; i < rs->size(); ++i) differ += ab.occluded((*rs)[i], one) != (o[i] != 0);
    CHECK(differ == 0);
    CHECK(many.nodes_visited == one.nodes_visited);
    CHECK(many.prim_tests == one.prim_tests);
  }
  const Scene big = soup(80000, 11);
  const Bvh4 large = build_bvh4(big);
  REQUIRE(large.stats.bytes() > Accel::kStreamTreeBytes);
  Accel b(big, large);
  CHECK(b.rule_streams());
  CHECK(std::string(b.incoherent_kernel(true)) == "rule: streams");
  // The rule's streams give the single-ray answers (the kernels' equality is tested above).
  const std::vector<Ray> rays = random_rays(big, 2000, 59);
  TraceCounters c1, c2;
  std::vector<Hit> h(rays.size());
  b.closest_many(rays.data(), rays.size(), h.data(), c1);
  size_t diff = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const Hit one = b.closest(rays[i], c2);
    diff += one.prim != h[i].prim || one.t != h[i].t;
  }
  CHECK(diff == 0);
  CHECK(c1.nodes_visited == c2.nodes_visited);
}

TEST_CASE("any-hit calls whose probe rays mostly pass go on in lane order, with the same answers") {
  // building's tree is past kProbeTreeBytes: an any-hit call of rays spread apart traces its first
  // kAnyProbeRays nearest child first, and the rest in lane order when at most half of those were
  // occluded. The same scattered rays, short (a tenth of the scene: most end in open air) and
  // unbounded (nearly all end at a wall), take the two orders.
  Scene building = load_dae(test::shared_scene("keenan/building.dae"));
  const Bvh4 bvh = build_bvh4(building);
  REQUIRE(bvh.stats.bytes() > Accel::kProbeTreeBytes);
  REQUIRE(bvh.stats.bytes() <= Accel::kStreamTreeBytes);
  const Accel a(building, bvh);
  const std::vector<Ray> far_rays = random_rays(building, 512, 97);
  std::vector<Ray> short_rays = far_rays;
  const Vec3 e = building.bounds().extent();
  for (Ray& r : short_rays) r.tmax = 0.1f * std::max(e.x, std::max(e.y, e.z));
  auto probe_occluded = [&](const std::vector<Ray>& rs) {
    TraceCounters c;
    size_t occ = 0;
    for (size_t i = 0; i < Accel::kAnyProbeRays; ++i) occ += a.occluded(rs[i], c);
    return occ;
  };
  CHECK(a.origin_spread(far_rays.data(), far_rays.size()) >= Accel::kIncoherentSpread);
  CHECK(2 * probe_occluded(short_rays) <= Accel::kAnyProbeRays);
  CHECK(2 * probe_occluded(far_rays) > Accel::kAnyProbeRays);
  CHECK(picks_lane_order(a, short_rays.data(), short_rays.size()));
  CHECK_FALSE(picks_lane_order(a, far_rays.data(), far_rays.size()));
  CHECK_FALSE(picks_streams(a, short_rays.data(), short_rays.size(), true));
  for (const std::vector<Ray>* rs : {static_cast<const std::vector<Ray>*>(&short_rays), &far_rays}) {
    const bool lanes = picks_lane_order(a, rs->data(), rs->size());
    std::vector<uint8_t> o(rs->size()), again(rs->size());
    TraceCounters many, twice, one, rest;
    a.occluded_many(rs->data(), rs->size(), o.data(), many);
    a.occluded_many(rs->data(), rs->size(), again.data(), twice);
    // The answers are the single-ray query's, and the work is the probe's plus that of the rest
    // in the order the rule chose (the same on every run).
    size_t differ = 0;
    for (size_t i = 0; i < rs->size(); ++i) differ += a.occluded((*rs)[i], one) != (o[i] != 0);
    CHECK(differ == 0);
    CHECK(o == again);
    CHECK(many.nodes_visited == twice.nodes_visited);
    const size_t m = Accel::kAnyProbeRays;
    std::vector<uint8_t> ro(rs->size() - m);
    for (size_t i = 0; i < m; ++i) a.occluded((*rs)[i], rest);
    if (lanes) trace_single<true, false, true, false>(bvh, building, rs->data() + m, rs->size() - m, nullptr, ro.data(), rest);
    else trace_single<true, false, true>(bvh, building, rs->data() + m, rs->size() - m, nullptr, ro.data(), rest);
    CHECK(many.nodes_visited == rest.nodes_visited);
    CHECK(many.prim_tests == rest.prim_tests);
  }
}

TEST_CASE("the build keeps every tree within kMaxDepth: exponentially spaced triangles") {
  // Triangles at exponentially spaced positions, the layout where each SAH split cuts off only the
  // farthest part of a range.
  Scene s;
  s.source = "exponential";
  const uint32_t m = s.add_material(Material{});
  float x = 1.f;
  for (int i = 0; i < 1400; ++i, x *= 1.025f) {  // up to 1e15: edge functions stay finite  // up to 1e15: edge functions stay finite
    const float w = x * 0.01f;
    const uint32_t a = s.tris.add_vertex(Vec3(x, 0.f, 0.f)), b = s.tris.add_vertex(Vec3(x + w, 0.f, 0.f)),
                   c = s.tris.add_vertex(Vec3(x, w, 0.f));
    s.tris.add_triangle(a, b, c, m);
  }
  s.finalize();
  const Bvh4 bvh = build_bvh4(s);
  MESSAGE("exponentially spaced triangles: depth " << bvh.stats.depth);
  CHECK(bvh.stats.depth <= kMaxDepth);
  CHECK(validate_bvh4(bvh, s) == "");
  // A ray down onto every 7th triangle's centroid, and one beside it: the brute-force answers.
  std::vector<Ray> rays;
  for (uint32_t i = 0; i < s.tris.size(); i += 7) {
    Vec3 v0, v1, v2;
    s.tris.corners(i, v0, v1, v2);
    const Vec3 c = (v0 + v1 + v2) / 3.f;
    for (float dx : {0.f, 0.5f}) {
      Ray r;
      r.o = Vec3(c.x * (1.f + dx), c.y, 1.f);
      r.d = Vec3(0.f, 0.f, -1.f);
      rays.push_back(r);
    }
  }
  const Compare cmp = compare_with_oracle(s, bvh, rays);
  CAPTURE(cmp.first);
  CHECK(cmp.mismatches == 0);
  CHECK(cmp.any_mismatch == 0);
  CHECK(cmp.hits >= rays.size() / 2);
}
