// The debug modes: normal shading of the default scene has real content; bvh-boxes draws the
// tree's boxes level by level.
#include "render/debug_modes.hpp"
#include "render/integrator.hpp"
#include "io/image.hpp"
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
      Hit h = r.context().tree.closest(ray, c);
      Vec3 col = out.image.at(x, y);
      sum += col.x + col.y + col.z;
      sum2 += double(col.x) * col.x + double(col.y) * col.y + double(col.z) * col.z;
      if (!h.valid() || !PrimId{h.prim}.is_sphere()) continue;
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

namespace {
bool inside(const Bounds3& a, const Bounds3& b) {  // a within b
  return a.lo.x >= b.lo.x && a.lo.y >= b.lo.y && a.lo.z >= b.lo.z && a.hi.x <= b.hi.x && a.hi.y <= b.hi.y && a.hi.z <= b.hi.z;
}
}  // namespace

TEST_CASE("bvh-boxes: depth 0 is the tree's box, each level's boxes nest in the level above, past the depth nothing") {
  const Scene scene = load_dae(test::shared_scene("meshedit/cow.dae"));
  const Bvh bvh = build_bvh(scene);
  const BoxOverlay root = boxes_at_depth(bvh, 0);
  REQUIRE(root.boxes.size() == 1);
  CHECK(root.boxes[0].lo == bvh.bounds.lo);
  CHECK(root.boxes[0].hi == bvh.bounds.hi);
  size_t kids = 0;
  for (ChildRef c : bvh.node(bvh.root).child) kids += !ref::is_empty(c);
  CHECK(boxes_at_depth(bvh, 1).boxes.size() == kids);
  // BuildStats::depth counts the levels from 1: boxes lie at depths 0 to depth - 1.
  for (int level = 1; level < bvh.stats.depth; ++level) {
    CAPTURE(level);
    const BoxOverlay up = boxes_at_depth(bvh, level - 1), here = boxes_at_depth(bvh, level);
    CHECK(!here.boxes.empty());
    CHECK(here.colours.size() == here.boxes.size());
    for (const Bounds3& b : here.boxes) {
      bool nested = false;
      for (const Bounds3& p : up.boxes) nested = nested || inside(b, p);
      CHECK(nested);
    }
    // Siblings get different colours.
    for (size_t i = 1; i < here.colours.size(); ++i) CHECK(here.colours[i] != here.colours[i - 1]);
  }
  CHECK(boxes_at_depth(bvh, bvh.stats.depth).boxes.empty());
}

TEST_CASE("bvh-boxes: the CLI draws box edges over the normals; the split rule changes them; refusals and warnings") {
  const std::string dir = test::temp_dir(), cow = test::shared_scene("meshedit/cow.dae");
  const std::string view = " --quiet -t 2 -r 96 72 -s 2 --look-from 2.6 1.0 3.0 --look-at 0 -0.05 0 --vfov 30 ";
  REQUIRE(test::run_cli(view + "--mode normals --hdr " + dir + "/n.pfm -f " + dir + "/n.png " + cow).exit_code == 0);
  REQUIRE(test::run_cli(view + "--mode bvh-boxes --bvh-level 1 --hdr " + dir + "/b.pfm -f " + dir + "/b.png " + cow).exit_code == 0);
  REQUIRE(
      test::run_cli(view + "--mode bvh-boxes --bvh-level 1 --accel median --hdr " + dir + "/m.pfm -f " + dir + "/m.png " + cow).exit_code ==
      0);
  const RgbImage n = read_pfm(dir + "/n.pfm"), b = read_pfm(dir + "/b.pfm"), m = read_pfm(dir + "/m.pfm");
  size_t edges = 0, split_differs = 0;
  for (size_t i = 0; i < n.px.size(); ++i) {
    edges += b.px[i] != n.px[i];
    split_differs += b.px[i] != m.px[i];
  }
  CHECK(edges > 100);              // lines over the background and the mesh
  CHECK(edges < n.px.size() / 2);  // lines, not fills
  CHECK(split_differs > 20);
  auto none = test::run_cli("--quiet -r 16 12 --mode bvh-boxes --accel none -f " + dir + "/x.png " + cow);
  CHECK(none.exit_code == 1);
  CHECK(none.output.find("--mode bvh-boxes draws the BVH's boxes, and --accel none builds none") != std::string::npos);
  auto lone = test::run_cli("--quiet -r 16 12 --bvh-level 2 -f " + dir + "/x.png " + cow);
  CHECK(lone.exit_code == 0);
  CHECK(lone.output.find("--bvh-level does nothing without --mode bvh-boxes") != std::string::npos);
  auto deep = test::run_cli("--quiet -r 16 12 --mode bvh-boxes --bvh-level 40 -f " + dir + "/x.png " + cow);
  CHECK(deep.exit_code == 0);
  CHECK(deep.output.find("--bvh-level 40: the tree has no nodes that deep") != std::string::npos);
}
