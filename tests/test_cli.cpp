// The CLI end to end: help, log lines, and every bad input -> one clear message, non-zero exit,
// no image written.
#include "io/exr.hpp"
#include "io/image.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

using namespace pt;

namespace {

struct Case {
  std::string dir, out;
  Case() : dir(test::temp_dir()), out(dir + "/out.png") {}
  test::RunResult run(const std::string& scene_and_flags) { return test::run_cli("--quiet -r 16 12 -f " + out + " " + scene_and_flags); }
  std::string write(const std::string& name, const std::string& text) {
    test::write_text(dir + "/" + name, text);
    return dir + "/" + name;
  }
};

void expect_failure(Case& c, const test::RunResult& r, const std::vector<std::string>& needles) {
  CAPTURE(r.output);
  CHECK(r.exit_code != 0);
  CHECK(r.exit_code != -1);  // exited, did not crash
  for (auto& n : needles) CHECK(r.output.find(n) != std::string::npos);
  CHECK(r.output.find("error") != std::string::npos);
  CHECK_FALSE(test::file_exists(c.out));
  CHECK_FALSE(test::file_exists(c.out + ".tmp"));
}

}  // namespace

TEST_CASE("-h prints usage listing every flag and exits 0") {
  auto r = test::run_cli("-h");
  CHECK(r.exit_code == 0);
  for (const char* f : {"-s ",  "-l ",       "-t ",         "-m ",           "-o ",     "-e ",        "-b ",     "-d ",   "-f ",
                        "-r ",  "-c ",       "-a ",         "-H ",           "-p ",     "-h",         "--mode",  "--hdr", "--stats-json",
                        "--rr", "--tonemap", "--look-from", "--file-camera", "--quiet", "--allocate", "--config"}) {
    // A flag is listed as "-s INT" or, with a long name beside it, "-s, --spp INT".
    std::string flag = f;
    if (flag.back() == ' ') flag.pop_back();
    CAPTURE(flag);
    CHECK((r.output.find(flag + " ") != std::string::npos || r.output.find(flag + ",") != std::string::npos));
  }
}

TEST_CASE("a normal render prints the course's log lines in order") {
  Case c;
  auto r = test::run_cli("--no-progress -t 2 -r 32 24 -s 2 -f " + c.out + " " + test::source_path("scenes/cornell_spheres.dae"));
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  const char* lines[] = {"[PathTracer] Input scene file: ",
                         "[PathTracer] Rendering using 2 threads",
                         "[PathTracer] Collecting primitives... Done! (",
                         "[PathTracer] Building BVH from ",
                         "[PathTracer] Rendering... 100%! (",
                         "[PathTracer] BVH traced ",
                         "[PathTracer] Average speed ",
                         "[PathTracer] Averaged ",
                         "[PathTracer] Saving to file: ",
                         "[PathTracer] Job completed."};
  size_t at = 0;
  for (const char* l : lines) {
    CAPTURE(l);
    size_t p = r.output.find(l, at);
    CHECK(p != std::string::npos);
    if (p != std::string::npos) at = p;
  }
  CHECK(test::file_exists(c.out));
}

TEST_CASE("bad input: missing file") {
  Case c;
  expect_failure(c, c.run(c.dir + "/nope.dae"), {"nope.dae", "cannot open"});
}

TEST_CASE("bad input: unreadable file (a folder)") {
  Case c;
  std::string d = c.dir + "/folder.dae";
  ::mkdir(d.c_str(), 0755);
  expect_failure(c, c.run(d), {"folder.dae", "not a regular file"});
}

TEST_CASE("bad input: not XML") {
  Case c;
  expect_failure(c, c.run(c.write("junk.dae", "\x01\x02 this is <<< not xml")), {"junk.dae", "holds text, not COLLADA"});
  // XML that breaks off: the line named is one the file has.
  Case cut;
  expect_failure(cut, cut.run(cut.write("cut.dae", "<?xml version=\"1.0\"?>\n<COLLADA>\n  <asset>\n")), {"cut.dae:3:", "not valid XML"});
}

TEST_CASE("bad input: XML with no scene") {
  Case c;
  test::DaeParts d;
  d.with_scene = false;
  expect_failure(c, c.run(c.write("noscene.dae", test::make_dae(d))), {"noscene.dae", "no scene"});
}

TEST_CASE("bad input: mesh index out of range") {
  Case c;
  test::DaeParts d;
  d.p = "0 1 2 0 2 4";
  expect_failure(c, c.run(c.write("idx.dae", test::make_dae(d))), {"idx.dae:", "position index 4 out of range"});
}

TEST_CASE("bad input: a count that does not match its data") {
  Case c;
  test::DaeParts d;
  d.vcount = "3 3 3";
  expect_failure(c, c.run(c.write("count.dae", test::make_dae(d))), {"count.dae:", "vcount has 3 entries"});
}

TEST_CASE("bad input: NaN or Inf in a coordinate (COLLADA and OBJ)") {
  Case c;
  test::DaeParts d;
  d.positions = "-1 -1 0 1 -1 0 1 1 0 -1 nan 0";
  expect_failure(c, c.run(c.write("nan.dae", test::make_dae(d))), {"nan.dae:", "NaN or Inf"});
  Case c2;
  expect_failure(c2, c2.run(c2.write("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n")), {"nan.obj:3", "NaN or Inf"});
}

TEST_CASE("bad input: a matrix with the wrong number of values") {
  Case c;
  test::DaeParts d;
  d.matrix = "1 0 0 0 0 1 0 0";
  expect_failure(c, c.run(c.write("mat.dae", test::make_dae(d))), {"mat.dae:", "16 values, found 8"});
  // 15 values (CBgems' camera) is padded with a warning and renders.
  Case ok;
  test::DaeParts d15;
  d15.camera_matrix = "1 0 0 0 0 1 0 0 0 0 1 3 0 0 0";
  auto r = ok.run(ok.write("mat15.dae", test::make_dae(d15)));
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("15 values instead of 16; padded") != std::string::npos);
  CHECK(test::file_exists(ok.out));
}

TEST_CASE("bad input: unknown light or material kind warns, falls back, renders") {
  Case c;
  test::DaeParts d;
  d.light = "<laser><color>1 1 1</color></laser>";
  d.effect_extra = "<extra><technique profile=\"CGL\"><velvet/></technique></extra>";
  auto r = c.run(c.write("unknown.dae", test::make_dae(d)));
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("unknown light kind 'laser'; light ignored") != std::string::npos);
  CHECK(r.output.find("unknown CGL material kind 'velvet'") != std::string::npos);
}

TEST_CASE("bad input: an output path that cannot be written is refused before rendering") {
  Case c;
  auto r = test::run_cli("--quiet -r 16 12 -f /nonexistent-dir/out.png " + test::source_path("scenes/cornell_spheres.dae"));
  CAPTURE(r.output);
  CHECK(r.exit_code != 0);
  CHECK(r.output.find("/nonexistent-dir/out.png") != std::string::npos);
  CHECK(r.output.find("cannot write output") != std::string::npos);
  CHECK(r.output.find("Rendering...") == std::string::npos);
  auto r2 =
      test::run_cli("--quiet -r 16 12 -f " + c.out + " --hdr /nonexistent-dir/x.pfm " + test::source_path("scenes/cornell_spheres.dae"));
  CHECK(r2.exit_code != 0);
  CHECK_FALSE(test::file_exists(c.out));
}

TEST_CASE("bad input: resolution or sample count too large") {
  Case c;
  auto r = test::run_cli("-r 1000000 1000000 -f " + c.out + " " + test::source_path("scenes/cornell_spheres.dae"));
  expect_failure(c, r, {"resolution 1000000x1000000", "MiB"});
  Case c2;
  auto r2 = test::run_cli("-s 100000000000 -f " + c2.out + " " + test::source_path("scenes/cornell_spheres.dae"));
  expect_failure(c2, r2, {"-s", "out of range"});
  Case c3;
  auto r3 = test::run_cli("-r 10000 10000 -s 1000000000 -f " + c3.out + " " + test::source_path("scenes/cornell_spheres.dae"));
  expect_failure(c3, r3, {"1e15 samples"});
}

TEST_CASE("bad usage: unknown flag, missing value, bad number") {
  for (const char* a : {"--frobnicate x.dae", "-s", "-s abc x.dae", "-r 10 x.dae", "--mode fancy x.dae", "", "--allocate sometimes x.dae",
                        "--allocate error -a 8 0.05 x.dae"}) {
    CAPTURE(a);
    auto r = test::run_cli(a);
    CHECK(r.exit_code != 0);
    CHECK(r.output.find("error") != std::string::npos);
  }
}

TEST_CASE("--config reads the same options from a TOML file; the command line wins; the log lists them") {
  Case c;
  const std::string cfg = c.write("render.toml", "# a render\nr = [20, 10]\ns = 2\nm = 2\nseed = 7\nfilter = \"bh\"\n");
  auto r = test::run_cli("--no-progress -s 3 --config " + cfg + " -f " + c.out + " " + test::source_path("scenes/cornell_spheres.dae"));
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK(test::file_exists(c.out));
  const size_t at = r.output.find("[PathTracer] Settings: ");
  REQUIRE(at != std::string::npos);
  const std::string line = r.output.substr(at, r.output.find('\n', at) - at);
  CAPTURE(line);
  for (const char* kv : {"r=[20, 10]", "spp=3", "max-depth=2", "seed=7", "filter=\"bh\""}) CHECK(line.find(kv) != std::string::npos);
  int w = 0, h = 0;
  CHECK(test::png_size(c.out, w, h));
  CHECK(w == 20);
  CHECK(h == 10);
  // A bad value inside the file is named like one on the command line; a missing file is named.
  const std::string bad = c.write("bad.toml", "s = many\n");
  Case c2;
  expect_failure(c2, test::run_cli("--config " + bad + " -f " + c2.out + " " + test::source_path("scenes/cornell_spheres.dae")),
                 {"bad.toml:1", "s: expected an integer, got 'many'"});
  Case c3;
  expect_failure(c3,
                 test::run_cli("--config " + c3.dir + "/none.toml -f " + c3.out + " " + test::source_path("scenes/cornell_spheres.dae")),
                 {"none.toml"});
}

TEST_CASE("--stats-json writes valid JSON whatever the scene path holds") {
  Case c;
  const std::string odd = c.dir + "/we\"ird\\name.dae";
  test::write_text(odd, test::read_text(test::source_path("scenes/cornell_spheres.dae")));
  const std::string json = c.dir + "/stats.json";
  auto r = test::run_cli({"--quiet", "-r", "16", "12", "-f", c.out, "--stats-json", json, odd});
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json j = nlohmann::json::parse(test::read_text(json));
  CHECK(j["scene"] == odd);
  CHECK(j["rays"].get<uint64_t>() > 0);
  CHECK(j["width"] == 16);
  CHECK(j["incoherent_kernel"].get<std::string>().find("loop") != std::string::npos);
  CHECK(j["bvh"]["depth"].get<int>() > 0);
}

TEST_CASE("bad usage: -p outside the image is refused") {
  Case c;
  expect_failure(c, c.run("-p 16 0 4 4 " + test::source_path("scenes/cornell_spheres.dae")), {"-p 16 0 4 4", "outside the 16x12 image"});
  Case c2;
  expect_failure(c2, c2.run("-p 0 0 0 4 " + test::source_path("scenes/cornell_spheres.dae")), {"-p"});
}

TEST_CASE("bad input: a point light whose attenuation is negative or all zero is refused with its place") {
  Case c;
  test::DaeParts d;
  d.light =
      "<point><color>1 1 1</color><constant_attenuation>0</constant_attenuation><linear_attenuation>0</linear_attenuation>"
      "<quadratic_attenuation>0</quadratic_attenuation></point>";
  expect_failure(c, c.run(c.write("atten.dae", test::make_dae(d))), {"atten.dae:", "attenuation"});
  Case ok;
  auto r = ok.run("--point-falloff none " + test::source_path("scenes/cornell_spheres.dae"));
  CHECK(r.exit_code == 0);
  Case bad;
  expect_failure(bad, bad.run("--point-falloff sometimes " + test::source_path("scenes/cornell_spheres.dae")), {"--point-falloff"});
}

TEST_CASE("bad usage: --min-depth above -m is refused") {
  Case c;
  expect_failure(c, c.run("-m 2 --min-depth 3 " + test::source_path("scenes/cornell_spheres.dae")), {"--min-depth 3", "-m 2"});
  Case ok;
  CHECK(ok.run("-m 3 --min-depth 2 " + test::source_path("scenes/cornell_spheres.dae")).exit_code == 0);
}

TEST_CASE("bad input: values past single precision are refused with their line; a framing that overflows is named") {
  Case c;
  test::DaeParts d;
  d.light = "<point><color>1e39 1 1</color></point>";
  expect_failure(c, c.run(c.write("hot.dae", test::make_dae(d))), {"hot.dae:", "beyond single precision"});
  // A sphere of radius 1e38 fits a float, but the scene's diagonal and the camera backed off from
  // it do not: said so, not rendered black.
  Case c2;
  test::DaeParts big;
  big.effect_extra = "";
  std::string dae = test::make_dae(big);
  const std::string sphere =
      "<geometry id=\"ball\"><extra><technique profile=\"CGL\"><sphere><radius>1e38</radius></sphere></technique></extra></geometry>\n";
  dae.insert(dae.find("  </library_geometries>"), "    " + sphere);
  dae.insert(dae.find("    <node id=\"cam\">"),
             "    <node id=\"b\"><matrix>1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</matrix><instance_geometry url=\"#ball\"/></node>\n");
  expect_failure(c2, c2.run(c2.write("huge.dae", dae)), {"huge.dae", "framing", "overflows"});
}

TEST_CASE("a scene with no light renders black with a warning that says so") {
  Case c;
  auto r = c.run(test::shared_scene("sky/bunny_unlit.dae"));
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("bunny_unlit.dae: the scene has no light") != std::string::npos);
  Case lit;
  auto r2 = lit.run(test::source_path("scenes/cornell_spheres.dae"));
  CHECK(r2.output.find("has no light") == std::string::npos);
}

TEST_CASE("-e lights an unlit scene; the warning goes; a missing or malformed map is refused") {
  Case c;
  auto r = c.run("-s 4 -e " + test::shared_path("envmaps/courtyard.exr") + " " + test::shared_scene("sky/bunny_unlit.dae"));
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("has no light") == std::string::npos);
  CHECK(test::file_exists(c.out));
  Case missing;
  expect_failure(missing, missing.run("-e " + missing.dir + "/none.exr " + test::shared_scene("sky/bunny_unlit.dae")),
                 {"none.exr", "cannot open"});
  Case garbage;
  const std::string bad = garbage.write("bad.exr", "this is not an EXR file");
  expect_failure(garbage, garbage.run("-e " + bad + " " + test::shared_scene("sky/bunny_unlit.dae")), {"bad.exr"});
  Case hdr_bad;
  const std::string bad_hdr = hdr_bad.write("bad.hdr", "#?RADIANCE\nnot really\n");
  expect_failure(hdr_bad, hdr_bad.run("-e " + bad_hdr + " " + test::shared_scene("sky/bunny_unlit.dae")), {"bad.hdr", "Radiance"});
  Case other;
  const std::string png = other.write("map.png", "x");
  expect_failure(other, other.run("-e " + png + " " + test::shared_scene("sky/bunny_unlit.dae")), {"map.png", ".exr", ".hdr"});
}

TEST_CASE("-e reads a Radiance .hdr map: a constant map of 0.5 is the background") {
  Case c;
  // 4 x 2 flat RGBE pixels of (0.5, 0.5, 0.5): mantissa 128, exponent 128 (0.5 * 2^(128-128)).
  std::string hdr = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 4\n";
  for (int i = 0; i < 8; ++i) hdr += std::string("\x80\x80\x80\x80", 4);
  const std::string map = c.write("grey.hdr", hdr);
  const std::string pfm = c.dir + "/out.pfm";
  // Looking straight up, away from the bunny: every pixel sees the sky.
  auto r = c.run("-s 2 -e " + map + " --hdr " + pfm + " --look-from 0 100 0 --look-at 0 200 0 --up 1 0 0 " +
                 test::shared_scene("sky/bunny_unlit.dae"));
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  const RgbImage img = read_pfm(pfm);
  for (const Vec3& p : img.px) CHECK(p.x == doctest::Approx(0.5f));
}

TEST_CASE("-f NAME.exr writes linear radiance with the settings in the header; --hdr NAME.exr too") {
  Case c;
  const std::string exr = c.dir + "/out.exr", pfm = c.dir + "/out.pfm", half = c.dir + "/half.exr";
  auto r = test::run_cli("--quiet -r 16 12 -s 4 -f " + exr + " --hdr " + pfm + " " + test::source_path("scenes/cornell_spheres.dae"));
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  const RgbImage a = read_exr(exr), b = read_pfm(pfm);
  REQUIRE(a.width == 16);
  REQUIRE(a.height == 12);
  CHECK(a.px == b.px);  // float EXR: the same bits as the PFM
  CHECK(test::read_text(exr).find("pt:settings") != std::string::npos);
  CHECK(test::read_text(exr).find("spp=4") != std::string::npos);
  auto r2 = test::run_cli("--quiet -r 16 12 -s 4 -f " + c.out + " --exr-pixel half --hdr " + half + " " +
                          test::source_path("scenes/cornell_spheres.dae"));
  REQUIRE(r2.exit_code == 0);
  const RgbImage h = read_exr(half);
  for (size_t i = 0; i < h.px.size(); ++i) CHECK(h.px[i].y == doctest::Approx(b.px[i].y).epsilon(1e-3));
  CHECK(test::file_size(half) < test::file_size(exr));
}

namespace {
/// An open-fronted OBJ box [-1, 1]^3 (no +z wall) with a light quad under the ceiling whose
/// counter-clockwise side faces up, toward the ceiling.
std::string box_with_upward_light() {
  return "mtllib box.mtl\n"
         "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
         "v -0.3 0.99 -0.3\nv 0.3 0.99 -0.3\nv 0.3 0.99 0.3\nv -0.3 0.99 0.3\n"
         "usemtl white\n"
         "f 1 2 3 4\nf 1 5 6 2\nf 4 3 7 8\nf 1 4 8 5\nf 2 6 7 3\n"
         "usemtl lamp\n"
         "f 9 12 11 10\n";
}
}  // namespace

TEST_CASE("OBJ Ke emits from both sides by default; --one-sided-emitters a front only, with a warning when it faces away") {
  Case c;
  c.write("box.mtl", "newmtl white\nKd 0.8 0.8 0.8\nnewmtl lamp\nKd 0 0 0\nKe 10 10 10\n");
  const std::string obj = c.write("box.obj", box_with_upward_light());
  const std::string pfm = c.dir + "/two.pfm", pfm1 = c.dir + "/one.pfm";
  auto r = c.run("-s 16 -m 2 --hdr " + pfm + " " + obj);
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK(r.output.find("faces away") == std::string::npos);
  const RgbImage two = read_pfm(pfm);
  double sum2 = 0;
  for (const Vec3& p : two.px) sum2 += luminance(p);
  CHECK(sum2 / double(two.px.size()) > 0.05);  // the box is lit
  auto r1 = c.run("-s 16 -m 2 --one-sided-emitters --hdr " + pfm1 + " " + obj);
  CAPTURE(r1.output);
  REQUIRE(r1.exit_code == 0);
  CHECK(r1.output.find("emitter 'lamp' faces away from everything it could light") != std::string::npos);
  const RgbImage one = read_pfm(pfm1);
  double sum1 = 0;
  for (const Vec3& p : one.px) sum1 += luminance(p);
  CHECK(sum1 < 0.1 * sum2);  // dark: only light that the ceiling above the lamp passes on
}
