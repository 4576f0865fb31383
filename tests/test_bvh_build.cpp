// The shape of the built tree: independent of the thread count, leaves sharing triangle packs,
// interior leaf splits and the size axis where they pay, the depth bound.
#include "bvh_test_util.hpp"

#include <tbb/task_arena.h>

#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <set>

using namespace pt;
using namespace pt::test;

TEST_CASE("the tree does not depend on the thread count: parallel bins and subtree tasks") {
  // building: 39506 triangles with spatial splits, so the top ranges bin in parallel chunks
  // (16384 references or more) and subtrees of 1024 or more are tasks; a soup of 40000 too.
  std::vector<Scene> scenes;
  scenes.push_back(load_dae(test::shared_scene("keenan/building.dae")));
  scenes.push_back(soup(40000, 12));
  for (const Scene& s : scenes) {
    CAPTURE(s.source);
    Bvh one, two;
    tbb::task_arena(1).execute([&] { one = build_bvh(s); });
    tbb::task_arena(2).execute([&] { two = build_bvh(s); });
    REQUIRE(one.nodes().size() == two.nodes().size());
    REQUIRE(one.tri_packs().size() == two.tri_packs().size());
    CHECK(one.root == two.root);
    CHECK(std::memcmp(one.nodes().begin(), two.nodes().begin(), one.nodes().size() * sizeof(WideNode)) == 0);
    CHECK(std::memcmp(one.tri_packs().begin(), two.tri_packs().begin(), one.tri_packs().size() * sizeof(Tri4)) == 0);
    CHECK(one.stats.split_refs == two.stats.split_refs);
  }
}

TEST_CASE("sibling leaves share Tri4 packs: disjoint lanes, padding only where no leaf reads, about 64 bytes per triangle") {
  for (const char* f : {"sky/CBbunny.dae", "keenan/building.dae", "meshedit/cow.dae", "meshedit/maxplanck.dae"}) {
    std::string name = f;
    CAPTURE(name);
    const Scene s = load_dae(test::shared_scene(f));
    const Bvh bvh = build_bvh(s);
    REQUIRE(bvh.leaves_are_packs());
    CHECK(validate_bvh(bvh, s) == "");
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
    CHECK(shared > 0);                                // some pack holds two leaves or more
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

TEST_CASE("interior leaf splits: the walls of a box get leaves of their own") {
  // A Cornell-like box (five walls of two triangles) around a cluster of small triangles. The plain
  // SAH keeps several walls in one leaf (its box spans the room, so every bounce and shadow ray
  // inside tests it); interior_cost makes each leaf hold one wall's triangles only.
  Scene s = soup(200, 5, 0.3f, 0.05f);
  const uint32_t m = 0;
  const uint32_t first_wall = uint32_t(s.tris.size());
  auto quad = [&](Vec3 a, Vec3 b, Vec3 c, Vec3 d) {
    const uint32_t ia = s.tris.add_vertex(a), ib = s.tris.add_vertex(b), ic = s.tris.add_vertex(c), id = s.tris.add_vertex(d);
    s.tris.add_triangle(ia, ib, ic, m);
    s.tris.add_triangle(ia, ic, id, m);
  };
  quad({-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1});              // floor
  quad({-1, 1.5f, -1}, {-1, 1.5f, 1}, {1, 1.5f, 1}, {1, 1.5f, -1});  // ceiling
  quad({-1, 0, -1}, {-1, 0, 1}, {-1, 1.5f, 1}, {-1, 1.5f, -1});      // left
  quad({1, 0, -1}, {1, 1.5f, -1}, {1, 1.5f, 1}, {1, 0, 1});          // right
  quad({-1, 0, -1}, {-1, 1.5f, -1}, {1, 1.5f, -1}, {1, 0, -1});      // back
  s.finalize();
  auto mixed_leaves = [&](const Bvh& bvh) {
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
  const Bvh on = build_bvh(s), off = build_bvh(s, plain);
  CHECK(mixed_leaves(off) > 0);  // what the rule is for
  CHECK(mixed_leaves(on) == 0);
  CHECK(validate_bvh(on, s) == "");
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
  const Bvh masked = build_bvh(s, BuildOptions{}, &keep), full = build_bvh(s);
  CHECK(validate_bvh(masked, s, &keep) == "");
  // Five walls and the bunny fit in the root's slots only with 8-wide nodes (4-wide builds,
  // NATIVE=OFF, keep some walls a level down in either tree).
  if (kNodeWidth < 8) return;
  // No interior node at the root spans the room: the walls are leaves there.
  const WideNode& root = masked.node(masked.root);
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
  const Bvh on = build_bvh(s), off = build_bvh(s, plain);
  CHECK(validate_bvh(on, s) == "");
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
  const Bvh bvh = build_bvh(s);
  MESSAGE("exponentially spaced triangles: depth " << bvh.stats.depth);
  CHECK(bvh.stats.depth <= kMaxDepth);
  CHECK(validate_bvh(bvh, s) == "");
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
