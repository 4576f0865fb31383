// COLLADA loader: every CS184 file loads with the counts of the scene set's README table.
#include "core/error.hpp"
#include "scene/scene.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <map>

using namespace pt;

namespace {

struct Expect {
  const char* file;
  size_t triangles, spheres;
  std::vector<LightKind> lights;
};

int count_kind(const Scene& s, LightKind k) {
  int n = 0;
  for (auto& l : s.lights) n += l.kind == k;
  return n;
}

bool has_material(const Scene& s, MaterialKind k) {
  for (auto& m : s.materials)
    if (m.kind == k) return true;
  return false;
}

}  // namespace

TEST_CASE("every CS184 scene loads with the README's counts") {
  // The README counts CBspheres* as 14 primitives: 12 triangles (walls + light quad) and 2 spheres.
  // CBspheres_refract's light-quad node is commented out in the file: 10 triangles.
  const std::vector<Expect> table = {
      {"simple/cube.dae", 12, 0, {LightKind::Point}},
      {"simple/plane.dae", 2, 0, {LightKind::Point}},
      {"sky/CBempty.dae", 12, 0, {LightKind::Point}},
      {"sky/CBspheres_lambertian.dae", 12, 2, {LightKind::Area}},
      {"sky/CBspheres.dae", 12, 2, {LightKind::Area}},
      {"sky/CBspheres_tex.dae", 12, 2, {LightKind::Area}},
      {"sky/CBspheres_refract.dae", 10, 2, {LightKind::Area}},
      {"sky/CBspheres_microfacet_al_ag.dae", 12, 2, {LightKind::Area}},
      {"sky/CBgems.dae", 252, 0, {LightKind::Area}},
      {"sky/CBcoil.dae", 7884, 0, {LightKind::Area}},
      {"sky/CBbunny.dae", 28588, 0, {LightKind::Area}},
      {"sky/CBbunny_microfacet_cu.dae", 28588, 0, {LightKind::Area}},
      {"sky/bunny.dae", 33696, 0, {LightKind::Ambient}},
      {"sky/bunny_unlit.dae", 33696, 0, {LightKind::Ambient}},
      {"sky/bunny_microfacet_cu.dae", 33696, 0, {LightKind::Ambient}},
      {"sky/bunny_microfacet_cu_unlit.dae", 33696, 0, {LightKind::Ambient}},
      {"keenan/banana.dae", 2458, 0, {LightKind::Ambient, LightKind::Directional}},
      {"keenan/building.dae", 39506, 0, {LightKind::Ambient, LightKind::Directional}},
      {"meshedit/cow.dae", 5856, 0, {LightKind::Directional}},
      {"meshedit/teapot.dae", 2464, 0, {LightKind::Directional}},
      {"meshedit/beetle.dae", 7558, 0, {LightKind::Directional}},
      {"meshedit/peter.dae", 40018, 0, {LightKind::Directional}},
      {"meshedit/maxplanck.dae", 50801, 0, {LightKind::Directional}},
  };
  CHECK(table.size() == 23);
  for (const Expect& e : table) {
    CAPTURE(e.file);
    Scene s = load_dae(test::shared_scene(e.file));
    CHECK(s.tris.size() == e.triangles);
    CHECK(s.spheres.size() == e.spheres);
    std::map<LightKind, int> want;
    for (auto k : e.lights) ++want[k];
    CHECK(s.lights.size() == e.lights.size());
    for (auto [k, n] : want) CHECK(count_kind(s, k) == n);
    CHECK(s.camera.present);
    CHECK(s.features.triangles == (e.triangles > 0));
    CHECK(s.features.spheres == (e.spheres > 0));
  }
}

TEST_CASE("lights and materials carry the README's values") {
  Scene cb = load_dae(test::shared_scene("sky/CBspheres_lambertian.dae"));
  REQUIRE(cb.lights.size() == 1);
  const Light& L = cb.lights[0];
  CHECK(L.radiance.x == doctest::Approx(10));
  // Area light 0.6 x 0.8 facing down (-Y after the Z_UP mapping), one-sided.
  CHECK(L.area == doctest::Approx(0.48).epsilon(1e-4));
  CHECK(L.direction.y == doctest::Approx(-1).epsilon(1e-5));
  CHECK(L.position.y == doctest::Approx(1.49).epsilon(1e-4));
  for (size_t i = 0; i < cb.spheres.size(); ++i) CHECK(cb.spheres.r[i] == doctest::Approx(0.3));
  CHECK(cb.materials[cb.spheres.material[0]].albedo.x == doctest::Approx(0.8));
  CHECK(cb.features.emissive_geometry);
  CHECK_FALSE(cb.features.emissive_triangle_lights);  // the CS184 quad is camera-only

  Scene gl = load_dae(test::shared_scene("sky/CBspheres.dae"));
  bool glass_145 = false;
  for (auto& m : gl.materials) glass_145 |= m.kind == MaterialKind::Glass && std::fabs(m.ior - 1.45f) < 1e-6f;
  CHECK(glass_145);
  CHECK(has_material(gl, MaterialKind::Mirror));
  CHECK(has_material(load_dae(test::shared_scene("sky/CBspheres_refract.dae")), MaterialKind::Refraction));
  Scene mf = load_dae(test::shared_scene("sky/CBspheres_microfacet_al_ag.dae"));
  bool al = false;
  for (auto& m : mf.materials) al |= m.kind == MaterialKind::Microfacet && std::fabs(m.alpha - 0.25f) < 1e-6f;
  CHECK(al);
  Scene gems = load_dae(test::shared_scene("sky/CBgems.dae"));
  int glass = 0;
  for (auto& m : gems.materials) glass += m.kind == MaterialKind::Glass;
  CHECK(glass == 3);
  Scene coil = load_dae(test::shared_scene("sky/CBcoil.dae"));
  CHECK(coil.lights[0].radiance.x == doctest::Approx(5));
  bool mirror3 = false;
  for (auto& m : coil.materials) mirror3 |= m.kind == MaterialKind::Mirror && std::fabs(m.reflectance.x - 0.3f) < 1e-6f;
  CHECK(mirror3);
  Scene bunny = load_dae(test::shared_scene("sky/bunny.dae"));
  CHECK(bunny.lights[0].radiance.x == doctest::Approx(1));
  CHECK(bunny.lights[0].direction.y == 1.f);
  Scene unlit = load_dae(test::shared_scene("sky/bunny_unlit.dae"));
  CHECK(unlit.lights[0].radiance.x == 0.f);
  Scene cube = load_dae(test::shared_scene("simple/cube.dae"));
  REQUIRE(cube.materials.size() == 1);
  CHECK(cube.materials[0].albedo.x == doctest::Approx(0.5));  // no binding: diffuse 0.5
  Scene plane = load_dae(test::shared_scene("simple/plane.dae"));
  CHECK(plane.materials[plane.tris.material[0]].albedo.x == doctest::Approx(0.6));
}

TEST_CASE("Z_UP maps (x, y, z) to (-x, z, y)") {
  test::DaeParts d;
  std::string text = test::make_dae(d);
  auto pos = text.find("<up_axis>Y_UP</up_axis>");
  text.replace(pos, 23, "<up_axis>Z_UP</up_axis>");
  // The quad's corner (1, 1, 0) in Z_UP lands at (-1, 0, 1).
  Scene s = load_dae_from_memory(text, "zup.dae");
  bool found = false;
  for (size_t v = 0; v < s.tris.vertex_count(); ++v) {
    Vec3 p = s.tris.vertex(uint32_t(v));
    found |= p.x == -1.f && p.y == 0.f && p.z == 1.f;
  }
  CHECK(found);
}

TEST_CASE("nested nodes compose their matrices") {
  test::DaeParts d;
  std::string text = test::make_dae(d);
  // Wrap the quad node in a parent translating by +5 in x.
  auto at = text.find("<node id=\"quad\">");
  text.insert(at, "<node id=\"parent\"><matrix>1 0 0 5 0 1 0 0 0 0 1 0 0 0 0 1</matrix>");
  auto end = text.find("</node>", at + 70);
  text.insert(end + 7, "</node>");
  Scene s = load_dae_from_memory(text, "nested.dae");
  Bounds3 b = s.bounds();
  CHECK(b.lo.x == doctest::Approx(4));
  CHECK(b.hi.x == doctest::Approx(6));
}

TEST_CASE("CBgems' 15-value camera matrix loads with a warning") {
  clear_warnings();
  Scene s = load_dae(test::shared_scene("sky/CBgems.dae"));
  CHECK(warnings_so_far().find("15 values") != std::string::npos);
  CHECK(s.camera.present);
  CHECK(all_finite(s.camera.view_dir));
}

TEST_CASE("bad COLLADA input names the file and the line") {
  auto expect_error = [](const std::string& text, const std::string& what, int line_min) {
    CAPTURE(what);
    try {
      load_dae_from_memory(text, "bad.dae");
      FAIL("no error");
    } catch (const InputError& e) {
      std::string msg = e.what();
      CAPTURE(msg);
      CHECK(msg.find("bad.dae") != std::string::npos);
      CHECK(msg.find(what) != std::string::npos);
      CHECK(e.loc().line >= line_min);
    }
  };
  expect_error("this is not xml <<<", "not valid XML", 1);
  expect_error("<?xml version=\"1.0\"?><notcollada/>", "not a COLLADA file", 0);
  test::DaeParts noscene;
  noscene.with_scene = false;
  expect_error(test::make_dae(noscene), "no scene", 1);
  test::DaeParts idx;
  idx.p = "0 1 2 0 2 7";
  expect_error(test::make_dae(idx), "out of range", 2);
  test::DaeParts cnt;
  cnt.positions_count = "15";
  expect_error(test::make_dae(cnt), "count=\"15\" but 12 values", 2);
  test::DaeParts pcount;
  pcount.p = "0 1 2 0 2";
  expect_error(test::make_dae(pcount), "expected 6", 2);
  test::DaeParts nan;
  nan.positions = "-1 -1 0 1 nan 0 1 1 0 -1 1 0";
  expect_error(test::make_dae(nan), "NaN or Inf", 2);
  test::DaeParts inf;
  inf.positions = "-1 -1 0 1 -1 0 1 1 inf -1 1 0";
  expect_error(test::make_dae(inf), "NaN or Inf", 2);
  test::DaeParts shortm;
  shortm.matrix = "1 0 0 0 0 1 0 0 0 0";
  expect_error(test::make_dae(shortm), "16 values, found 10", 2);
}

TEST_CASE("unknown light and material kinds warn and fall back") {
  clear_warnings();
  test::DaeParts d;
  d.light = "<laser><color>1 1 1</color></laser>";
  Scene s = load_dae_from_memory(test::make_dae(d), "laser.dae");
  CHECK(s.lights.empty());
  CHECK(warnings_so_far().find("unknown light kind 'laser'") != std::string::npos);
  clear_warnings();
  test::DaeParts m;
  m.effect_extra = "<extra><technique profile=\"CGL\"><velvet><sheen>1</sheen></velvet></technique></extra>";
  Scene s2 = load_dae_from_memory(test::make_dae(m), "velvet.dae");
  CHECK(warnings_so_far().find("unknown CGL material kind 'velvet'") != std::string::npos);
  CHECK(s2.materials[0].kind == MaterialKind::Diffuse);
  CHECK(s2.materials[0].albedo.x == doctest::Approx(0.5));
  clear_warnings();
  test::DaeParts spot;
  spot.light = "<spot><color>1 1 1</color></spot>";
  Scene s3 = load_dae_from_memory(test::make_dae(spot), "spot.dae");
  CHECK(s3.lights.empty());
  CHECK(warnings_so_far().find("spot lights are not supported") != std::string::npos);
}

TEST_CASE("deeply nested nodes load without recursion; nesting past the limit and instance_node cycles are refused") {
  auto nested = [](size_t depth) {
    std::string s =
        "<?xml version=\"1.0\"?>\n<COLLADA xmlns=\"http://www.collada.org/2005/11/COLLADASchema\" version=\"1.4.1\">\n"
        "<asset><up_axis>Y_UP</up_axis></asset>\n<library_geometries><geometry id=\"g\"><mesh>"
        "<source id=\"p\"><float_array id=\"pa\" count=\"9\">0 0 0 1 0 0 0 1 0</float_array><technique_common>"
        "<accessor source=\"#pa\" count=\"3\" stride=\"3\"/></technique_common></source>"
        "<vertices id=\"v\"><input semantic=\"POSITION\" source=\"#p\"/></vertices>"
        "<triangles count=\"1\"><input semantic=\"VERTEX\" source=\"#v\" offset=\"0\"/><p>0 1 2</p></triangles>"
        "</mesh></geometry></library_geometries>\n<library_visual_scenes><visual_scene id=\"S\">\n";
    for (size_t i = 0; i < depth; ++i) s += "<node>";
    s += "<instance_geometry url=\"#g\"/>";
    for (size_t i = 0; i < depth; ++i) s += "</node>";
    s += "\n</visual_scene></library_visual_scenes>\n<scene><instance_visual_scene url=\"#S\"/></scene>\n</COLLADA>\n";
    return s;
  };
  // 20,000 levels crashed the recursive walk (its stack overflowed); now it loads.
  const Scene deep = load_dae_from_memory(nested(20000), "deep.dae");
  CHECK(deep.tris.size() == 1);
  try {
    load_dae_from_memory(nested(100001), "deeper.dae");
    FAIL("nesting past the limit loaded");
  } catch (const InputError& e) {
    const std::string m = e.what();
    CHECK(m.find("deeper.dae:") != std::string::npos);
    CHECK(m.find("nests more than 100000 nodes deep") != std::string::npos);
  }
  const std::string cycle = test::read_text(test::source_path("tests/fuzz/regressions/dae/instance_node_cycle.dae"));
  try {
    load_dae_from_memory(cycle, "cycle.dae");
    FAIL("an instance_node cycle loaded");
  } catch (const InputError& e) {
    const std::string m = e.what();
    CHECK(m.find("cycle.dae:") != std::string::npos);
    CHECK(m.find("a cycle") != std::string::npos);
  }
}

TEST_CASE("glass with a roughness renders smooth, and the file is told so; roughness 0 says nothing") {
  clear_warnings();
  test::DaeParts d;
  d.effect_extra = "<extra><technique profile=\"CGL\"><glass><ior>1.5</ior><roughness>0.3</roughness></glass></technique></extra>";
  const Scene s = load_dae_from_memory(test::make_dae(d), "rough.dae");
  CHECK(s.materials.back().kind == MaterialKind::Glass);
  CHECK(warnings_so_far().find("rough.dae:") != std::string::npos);
  CHECK(warnings_so_far().find("roughness 0.300000 is not modelled: the surface renders as a smooth dielectric") != std::string::npos);
  clear_warnings();
  d.effect_extra = "<extra><technique profile=\"CGL\"><refraction><roughness>0</roughness></refraction></technique></extra>";
  load_dae_from_memory(test::make_dae(d), "smooth.dae");
  CHECK(warnings_so_far().find("roughness") == std::string::npos);
}
