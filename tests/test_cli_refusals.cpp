// What the command line cannot mean is refused before any work, with a one-line error that names
// the flag as typed (or the config file and line); legal but contradictory flags warn. Every input
// file is opened and checked before the scene is parsed, and a file of another format than its
// extension says is named as such. A closed pipe ends the log, not the render.
#include "io/exr.hpp"
#include "io/image.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {

const std::string kScene = test::source_path("scenes/cornell_spheres.dae");

struct Case {
  std::string dir = test::temp_dir(), out = dir + "/out.png";
  test::RunResult run(const std::string& flags) { return test::run_cli("--quiet -r 16 12 -f " + out + " " + flags); }
  std::string write(const std::string& name, const std::string& text) {
    test::write_text(dir + "/" + name, text);
    return dir + "/" + name;
  }
};

/// Exits non-zero without a crash, with one "error:" line holding every needle, nothing rendered
/// and nothing written.
void refused(Case& c, const test::RunResult& r, const std::vector<std::string>& needles) {
  CAPTURE(r.output);
  CHECK(r.exit_code == 1);
  for (const std::string& n : needles) CHECK(r.output.find(n) != std::string::npos);
  CHECK(r.output.find("error: ") != std::string::npos);
  CHECK(r.output.find("Rendering") == std::string::npos);
  CHECK_FALSE(test::file_exists(c.out));
}

}  // namespace

TEST_CASE("-r with its height forgotten is refused, naming -r") {
  Case c;
  refused(c, test::run_cli("--quiet -r 320 -f " + c.out + " " + kScene), {"-r: expected 2 values (W H), got 1: '320'"});
  Case c2;
  refused(c2, test::run_cli("--quiet -f " + c2.out + " -r 320 " + kScene), {"-r: expected an integer, got '" + kScene + "'"});
  Case c3;
  refused(c3, c3.run("--look-from 0 1 --look-at 0 0 0 " + kScene), {"--look-from: expected 3 values (X Y Z), got 2"});
}

TEST_CASE("a mistyped flag is named, the nearest real one suggested, and the scene not called unexpected") {
  Case c;
  auto r = c.run("--sampels 4 " + kScene);
  refused(c, r, {"unknown option '--sampels'; did you mean --sampler?"});
  CHECK(r.output.find(kScene) == std::string::npos);
  Case c2;
  refused(c2, c2.run("--seeed 4 " + kScene), {"unknown option '--seeed'; did you mean --seed?"});
  Case c3;
  refused(c3, c3.run("--zzzzzzzz " + kScene), {"unknown option '--zzzzzzzz'"});
  Case c4;
  refused(c4, c4.run(kScene + " " + kScene), {"one scene file is rendered at a time, got 2"});
}

TEST_CASE("a bad value is reported under the flag as typed") {
  Case c;
  auto r = c.run("-s -1 " + kScene);
  refused(c, r, {"-s: -1 is out of range"});
  CHECK(r.output.find("--spp") == std::string::npos);
  Case c2;
  refused(c2, c2.run("--spp 0 " + kScene), {"--spp: 0 is out of range"});
}

TEST_CASE("a choice takes its names only, not the numbers its enum holds, and the log shows the name typed") {
  for (const char* v : {"1", "nromals", "Path"}) {
    CAPTURE(v);
    Case c;
    refused(c, c.run(std::string("--mode ") + v + " " + kScene),
            {"--mode: expected path, normals, bvh-cost or bvh-boxes, got '" + std::string(v) + "'"});
  }
  Case c;
  refused(c, c.run("--filter 0 " + kScene), {"--filter: expected box or bh, got '0'"});
  Case ok;
  // The Settings line (logged without --quiet; the log stops at the first line).
  auto r = test::run_cli("-r 16 12 -f " + ok.out + " --filter blackman-harris --packets camera+shadow --mis off " + kScene);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("mis=\"off\" filter=\"blackman-harris\" packets=\"camera+shadow\"") != std::string::npos);
}

TEST_CASE("-o takes 0 or 1 only") {
  for (const char* v : {"2", "7", "-1"}) {
    CAPTURE(v);
    Case c;
    refused(c, c.run(std::string("-o ") + v + " " + kScene), {"-o: " + std::string(v) + " is out of range [0, 1]"});
  }
  Case ok;
  CHECK(ok.run("-o 0 -m 2 " + kScene).exit_code == 0);
}

TEST_CASE("--guide-specular takes a probability in [0, 0.95], --env-sampling its three names") {
  for (const char* v : {"2", "-0.1", "0.96"}) {
    CAPTURE(v);
    Case c;
    refused(c, c.run(std::string("--guide-specular ") + v + " " + kScene),
            {"--guide-specular: " + std::string(v) + " is out of range [0, 0.95]"});
  }
  Case c;
  refused(c, c.run("--guide-specular nan " + kScene), {"--guide-specular: expected a number, got 'nan'"});
  Case c2;
  refused(c2, c2.run("--env-sampling cosine " + kScene), {"--env-sampling: expected importance, product or uniform, got 'cosine'"});
  Case ok;
  CHECK(ok.run("--guide-specular 0 " + kScene).exit_code == 0);
}

TEST_CASE("an output whose extension names no format written is refused before the render") {
  for (const char* name : {"out.bmp", "out", "out.tiff"}) {
    CAPTURE(name);
    Case c;
    const std::string path = c.dir + "/" + name;
    auto r = test::run_cli("--quiet -r 16 12 -f " + path + " " + kScene);
    refused(c, r, {"-f " + path, "PNG (.png), JPEG (.jpg, .jpeg) or OpenEXR (.exr)"});
    CHECK_FALSE(test::file_exists(path));
  }
  Case c;
  refused(c, c.run("--hdr " + c.dir + "/x.hdr " + kScene), {"--hdr " + c.dir + "/x.hdr", "PFM (.pfm) or OpenEXR (.exr)"});
  Case jpg;
  CHECK(test::run_cli("--quiet -r 16 12 -f " + jpg.dir + "/x.JPG " + kScene).exit_code == 0);
}

TEST_CASE("-f naming a folder is refused before the render") {
  Case c;
  const std::string d = c.dir + "/out.png";
  ::mkdir(d.c_str(), 0755);
  auto r = test::run_cli("--quiet -r 16 12 -f " + d + " " + kScene);
  CAPTURE(r.output);
  CHECK(r.exit_code == 1);
  CHECK(r.output.find(d + ": cannot write output: it is a folder") != std::string::npos);
  CHECK(r.output.find("Rendering") == std::string::npos);
}

TEST_CASE("-H with an explicit --mis on warns and renders") {
  Case c;
  auto r = c.run("-H --mis on " + kScene);
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("warning: -H samples the hemisphere uniformly") != std::string::npos);
  CHECK(test::file_exists(c.out));
  Case quiet;
  auto r2 = quiet.run("-H " + kScene);
  CHECK(r2.output.find("warning") == std::string::npos);
}

TEST_CASE("--config: unknown keys and sections are errors with the file and line; values are checked per line") {
  struct Bad {
    const char* file;
    const char* text;
    const char* message;  ///< after "FILE:"
  };
  const Bad cases[] = {
      {"typo.toml", "# settings\ns = 2\nsppp = 4\n", ":3: unknown key 'sppp'; did you mean spp?"},
      {"sect.toml", "s = 2\n[render]\nm = 2\n", ":2: sections are not options: [render]"},
      {"bad.toml", "r = [20, 10]\nm = deep\n", ":2: m: expected an integer, got 'deep'"},
      {"short.toml", "r = [20]\n", ":1: -r: expected 2 values"},
      {"switch.toml", "H = maybe\n", ":1: H is a switch: true or false"},
      {"junk.toml", "just words\n", ":1: expected `key = value`"},
  };
  for (const Bad& b : cases) {
    CAPTURE(b.file);
    Case c;
    const std::string path = c.write(b.file, b.text);
    refused(c, c.run("--config " + path + " " + kScene), {path + b.message});
  }
  // A switch and a quoted value work; the command line still wins.
  Case ok;
  const std::string good = ok.write("good.toml", "H = true\nfilter = \"bh\" # Blackman-Harris\ns = 2\n");
  auto r = test::run_cli("--no-progress -r 16 12 -s 3 --config " + good + " -f " + ok.out + " " + kScene);
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("H=true") != std::string::npos);
  CHECK(r.output.find("spp=3") != std::string::npos);
}

TEST_CASE("scene files of another format than their extension, or empty, are named as such") {
  Case c;
  refused(c, c.run(c.write("mesh.dae", "# an OBJ\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")),
          {"mesh.dae: the file holds OBJ text, not COLLADA"});
  Case c2;
  refused(c2, c2.run(c2.write("empty.dae", "")), {"empty.dae: the file is empty"});
  Case c3;
  refused(c3, c3.run(c3.write("blank.dae", "\n  \n")), {"blank.dae: the file is empty"});
  Case c4;
  refused(c4, c4.run(c4.write("scene.obj", test::read_text(kScene))), {"scene.obj: the file holds XML, not OBJ text"});
  Case c5;
  refused(c5, c5.run(c5.write("empty.obj", "")), {"empty.obj: the file is empty"});
}

TEST_CASE("input files are opened and checked before the scene is parsed") {
  // The scene is broken too: each error must be the input file's, found first.
  Case c;
  const std::string broken = c.write("broken.dae", "<COLLADA><oops");
  const std::string empty = c.write("empty.exr", "");
  refused(c, c.run("-e " + empty + " " + broken), {"empty.exr: the file is empty; an OpenEXR image was expected"});
  Case c2;
  const std::string png = c2.write("map.exr", "\x89PNG\r\n\x1a\n not really");
  refused(c2, c2.run("-e " + png + " " + broken), {"map.exr: the file holds a PNG image, not an OpenEXR image"});
  Case c3;
  refused(c3, c3.run("--resume " + c3.dir + "/none.bin " + broken), {"none.bin: cannot open file"});
  Case c4;
  refused(c4, c4.run("-c " + c4.write("cam.txt", "") + " " + broken), {"cam.txt: the file is empty"});
  Case c5;
  refused(c5, c5.run("--reference " + c5.write("ref.pfm", "P6\n1 1\n255\nabc") + " " + broken),
          {"ref.pfm: the file holds text, not a PFM image"});
}

TEST_CASE("a camera file whose matrix is not a rotation is refused with its line") {
  Case c;
  // Row 4 holds the camera-to-world matrix: a shear (columns 45 degrees apart), then a mirror.
  const std::string sheared = c.write("sheared.txt", "60 45 1.33 0.1 100\n0 0 5 0 0 0\n0 0 5 1 100\n1 0 0 1 1 0 0 0 1\n1 1 1\n4.7 0\n");
  refused(c, c.run("-c " + sheared + " " + kScene), {"sheared.txt:4: the camera-to-world matrix is not a rotation"});
  Case c2;
  const std::string mirror = c2.write("mirror.txt", "60 45 1.33 0.1 100\n0 0 5 0 0 0\n0 0 5 1 100\n-1 0 0 0 1 0 0 0 1\n1 1 1\n4.7 0\n");
  refused(c2, c2.run("-c " + mirror + " " + kScene), {"mirror.txt:4: the camera-to-world matrix is not a rotation", "determinant -1"});
  Case ok;
  const std::string cam = ok.write("cam.txt", "60 45 1.33 0.1 100\n0 0 5 0 0 0\n0 0 5 1 100\n1 0 0 0 1 0 0 0 1\n1 1 1\n4.7 0\n");
  CHECK(ok.run("-c " + cam + " " + kScene).exit_code == 0);
}

TEST_CASE("environment maps: a negative texel is refused with its pixel and channel; a black map warns that it is black") {
  Case c;
  RgbImage neg(8, 4);
  for (Vec3& p : neg.px) p = Vec3(-1.f);
  write_exr(c.dir + "/neg.exr", neg, ExrPixel::Float, {});
  refused(c, c.run("-e " + c.dir + "/neg.exr " + test::shared_scene("sky/bunny_unlit.dae")),
          {"neg.exr: pixel (0, 0) channel R is -1: radiance must not be negative"});
  Case one;
  RgbImage spot(8, 4);
  for (Vec3& p : spot.px) p = Vec3(0.5f);
  spot.at(5, 2).z = -0.2f;  // far below ringing's reach of 5% of 0.5
  write_exr(one.dir + "/spot.exr", spot, ExrPixel::Float, {});
  refused(one, one.run("-e " + one.dir + "/spot.exr " + kScene), {"spot.exr: pixel (5, 2) channel B is -0.2"});
  Case black;
  write_exr(black.dir + "/black.exr", RgbImage(8, 4), ExrPixel::Float, {});
  auto r = black.run("-e " + black.dir + "/black.exr " + test::shared_scene("sky/bunny_unlit.dae"));
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(r.output.find("black.exr: the environment map is black everywhere") != std::string::npos);
  CHECK(r.output.find("and its environment map is black") != std::string::npos);
  CHECK(r.output.find("no environment map") == std::string::npos);
}

TEST_CASE("every shipped environment map reads: its codec's ringing below zero is not refused") {
  for (const char* m : {"city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset"}) {
    CAPTURE(m);
    const RgbImage img = read_radiance_image(test::shared_path(std::string("envmaps/") + m + ".exr"));
    float lo = 0.f;
    for (const Vec3& p : img.px) lo = std::fmin(lo, std::fmin(p.x, std::fmin(p.y, p.z)));
    CHECK(lo == 0.f);
  }
}

TEST_CASE("-a and --allocate error log the mean samples per pixel") {
  Case c;
  auto r = test::run_cli("--no-progress -r 16 12 -s 64 -a 8 0.05 -f " + c.out + " " + kScene);
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  const size_t at = r.output.find("[PathTracer] Samples per pixel: mean ");
  REQUIRE(at != std::string::npos);
  const double mean = std::strtod(r.output.c_str() + at + std::strlen("[PathTracer] Samples per pixel: mean "), nullptr);
  CHECK(mean >= 8.0);
  CHECK(mean <= 64.0);
  CHECK(r.output.find("(-s 64, -a)") != std::string::npos);
  Case e;
  auto r2 = test::run_cli("--no-progress -r 16 12 -s 16 --allocate error -f " + e.out + " " + kScene);
  CHECK(r2.output.find("Samples per pixel: mean 16.00") != std::string::npos);
}

TEST_CASE("a closed pipe on the log ends the log, not the render") {
  Case c;
  const std::string cmd =
      std::string("set -o pipefail; ") + PT_PATHTRACER_BIN + " -t 2 -r 40 30 -s 32 -f " + c.out + " " + kScene + " | head -1";
  auto r = test::run_cli("", ("bash -c " + test::shell_quote(cmd)).c_str());
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);  // pipefail: the renderer's own status
  CHECK(r.output.find("[PathTracer] Input scene file") != std::string::npos);
  int w = 0, h = 0;
  CHECK(test::png_size(c.out, w, h));
  CHECK(w == 40);
}
