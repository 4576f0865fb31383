// BVH against the brute-force oracle: same primitive, same t, for 2e4 to 1e5 random rays per scene;
// tree invariants; any-hit agrees with closest-hit inside [tmin, tmax]; degenerate inputs.
#include "bvh_test_util.hpp"

#include <tbb/task_arena.h>

#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <set>

using namespace pt;
using namespace pt::test;

TEST_CASE("BVH equals brute force on every CS184 scene (1e5 rays each, 2e4 or more on the large ones)") {
  const char* files[] = {"simple/cube.dae",
                         "simple/plane.dae",
                         "sky/CBempty.dae",
                         "sky/CBspheres_lambertian.dae",
                         "sky/CBspheres.dae",
                         "sky/CBspheres_tex.dae",
                         "sky/CBspheres_refract.dae",
                         "sky/CBspheres_microfacet_al_ag.dae",
                         "sky/CBgems.dae",
                         "sky/CBcoil.dae",
                         "sky/CBbunny.dae",
                         "sky/CBbunny_microfacet_cu.dae",
                         "sky/bunny.dae",
                         "sky/bunny_unlit.dae",
                         "sky/bunny_microfacet_cu.dae",
                         "sky/bunny_microfacet_cu_unlit.dae",
                         "keenan/banana.dae",
                         "keenan/building.dae",
                         "meshedit/cow.dae",
                         "meshedit/teapot.dae",
                         "meshedit/beetle.dae",
                         "meshedit/peter.dae",
                         "meshedit/maxplanck.dae"};
  // Files that share their geometry bit for bit (the bunny and Cornell variants differ only in
  // materials) are traced once: the BVH sees geometry only.
  std::set<uint64_t> done;
  for (const char* f : files) {
    std::string name = f;
    CAPTURE(name);
    Scene s = load_dae(test::shared_scene(f));
    Bvh bvh = build_bvh(s);
    CHECK(validate_bvh(bvh, s) == "");
    if (!done.insert(geometry_hash(s)).second) continue;
    // The oracle's cost is rays x primitives: at most 1.5e9 ray-primitive pairs per scene, and no
    // fewer than 2e4 rays.
    const size_t prims = s.tris.size() + s.spheres.size();
    check_scene(s, std::clamp<size_t>(size_t(1.5e9 / double(std::max<size_t>(prims, 1))), 20000, 100000), 7);
  }
}

TEST_CASE("BVH equals brute force on generated meshes") {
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

TEST_CASE("degenerate input builds valid trees with correct answers") {
  SUBCASE("identical centroids: 1e5 copies of one triangle") {
    Scene s;
    s.source = "copies";
    uint32_t m = s.add_material(Material{});
    uint32_t a = s.tris.add_vertex(Vec3(0, 0, 0)), b = s.tris.add_vertex(Vec3(1, 0, 0)), c = s.tris.add_vertex(Vec3(0, 1, 0));
    for (int i = 0; i < 100000; ++i) s.tris.add_triangle(a, b, c, m);
    s.finalize();
    Bvh bvh = build_bvh(s);
    CHECK(validate_bvh(bvh, s) == "");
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
    Bvh bvh = build_bvh(huge);
    CHECK(validate_bvh(bvh, huge) == "");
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
    Bvh mb = build_bvh(mixed);
    CHECK(validate_bvh(mb, mixed) == "");
    CHECK(mb.stats.depth < 40);
  }
}

TEST_CASE("counters are exact: one node visit per node box test, tests count real primitives") {
  Scene s = soup(1000, 21);
  Bvh bvh = build_bvh(s);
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
  Bvh bvh = build_bvh(s);
  CHECK_FALSE(ref::is_leaf(bvh.root));
  CHECK(bvh.stats.leaves == 1);
  // A triangle-only tree stores no leaf records: the root node and the pack are all its bytes.
  CHECK(bvh.leaves.empty());
  CHECK(bvh.stats.bytes() == sizeof(WideNode) + sizeof(Tri4));
  CHECK(validate_bvh(bvh, s).empty());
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
  Bvh bvh = build_bvh(s);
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
    Bvh a = build_bvh(s, on), b = build_bvh(s, off);
    CHECK(a.stats.split_refs > 0);
    CHECK(double(a.stats.split_refs) <= on.split_budget * double(s.tris.size()));
    // The splits lower building's SAH cost; CBbunny's (size axis off) they may raise: the search
    // weighs each binary split, and the 8-wide tree collapses them.
    if (name == "keenan/building.dae") CHECK(a.stats.sah_cost < b.stats.sah_cost);
    CHECK(b.stats.split_refs == 0);
    CHECK(validate_bvh(a, s) == "");
    CHECK(validate_bvh(b, s) == "");
    check_scene(s, 30000 / test::kSanitizerSlowdown, 17, off);
  }
  BuildOptions tight;
  tight.spatial_alpha = 0;                                                            // split wherever it lowers the cost
  check_scene(soup(5000, 2, 1.f, 2.f), 30000 / test::kSanitizerSlowdown, 18, tight);  // heavy overlap, long triangles
  // A broken split tree is caught: a triangle dropped from every leaf.
  Scene s = soup(5000, 2, 1.f, 2.f);
  Bvh bvh = build_bvh(s, tight);
  REQUIRE(bvh.stats.split_refs > 0);
  REQUIRE(validate_bvh(bvh, s) == "");
  Bvh broken = bvh;
  uint32_t victim = broken.tri_packs()[0].prim[0];
  for (Tri4& p : broken.tri_packs())
    for (uint32_t& id : p.prim)
      if (id == victim) id = kNoHit;
  CHECK(validate_bvh(broken, s) != "");
}
