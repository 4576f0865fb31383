// --checkpoint / --resume end to end: a render killed (SIGKILL) at random moments and resumed ends
// with the bytes of an uninterrupted one, in every mode; SIGTERM writes a checkpoint and an image
// and exits non-zero; corrupted, cut and mismatched checkpoints are refused and overwrite nothing.
#include "render/checkpoint.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <random>

using namespace pt;

namespace {

const std::string kScene = test::source_path("scenes/cornell_spheres.dae");

/// Sample counts over test::kSanitizerSlowdown: the renders last about as long in the sanitizer
/// build, so the kills land in them alike.
std::string spp(int n) { return "-s " + std::to_string(n / test::kSanitizerSlowdown) + " "; }

struct Mode {
  const char* name;
  std::string flags;
};
const std::vector<Mode> kModes = {
    {"uniform", spp(192) + "-m 4"}, {"-a", spp(256) + "-m 4 -a 16 0.05"},    {"--allocate error", spp(64) + "-m 4 --allocate error"},
    {"-H", spp(128) + "-m 3 -H"},   {"-p", spp(256) + "-m 4 -p 10 8 30 20"},
};

/// Runs `flags` to completion, killing it with SIGKILL after `delays` seconds each time and
/// resuming from the checkpoint (or starting again while none was written yet).
test::RunResult run_with_kills(const std::string& flags, const std::string& ck, const std::vector<double>& delays) {
  test::RunResult r;
  for (size_t k = 0;; ++k) {
    const bool have = test::file_exists(ck);
    const std::string args = flags + " --checkpoint " + ck + " --checkpoint-every 0.02" + (have ? " --resume " + ck : "");
    if (k < delays.size()) {
      const std::string bin = "timeout -s KILL " + std::to_string(delays[k]) + " " + PT_PATHTRACER_BIN;
      r = test::run_cli(args, bin.c_str());
      if (r.exit_code == 0) return r;  // finished before the kill
      REQUIRE(r.exit_code == 137);     // killed by SIGKILL (timeout's 128 + 9)
      continue;
    }
    return test::run_cli(args);
  }
}

}  // namespace

TEST_CASE("checkpoint: a render killed at random moments and resumed gives the uninterrupted bytes, in every mode") {
  std::mt19937 rng(20261217);
  std::uniform_real_distribution<double> U(0.05, 0.6);
  for (const Mode& m : kModes) {
    const std::string dir = test::temp_dir();
    const std::string common = "--quiet -t 2 -r 64 48 " + m.flags + " " + kScene;
    auto ref = test::run_cli(common + " -f " + dir + "/ref.png --hdr " + dir + "/ref.pfm");
    REQUIRE(ref.exit_code == 0);
    const std::vector<double> delays = {U(rng), U(rng), U(rng)};
    auto r = run_with_kills(common + " -f " + dir + "/out.png --hdr " + dir + "/out.pfm", dir + "/ck.bin", delays);
    CAPTURE(m.name);
    CAPTURE(r.output);
    REQUIRE(r.exit_code == 0);
    CHECK(test::read_text(dir + "/out.pfm") == test::read_text(dir + "/ref.pfm"));
    CHECK(test::read_text(dir + "/out.png") == test::read_text(dir + "/ref.png"));
  }
}

TEST_CASE("checkpoint: SIGTERM writes the checkpoint and an image of what is done, exits 143; --resume with -t 1 finishes it") {
  const std::string dir = test::temp_dir();
  const std::string common = "-t 2 -r 64 48 " + spp(4096) + "-m 4 " + kScene;
  auto ref = test::run_cli("--quiet " + common + " --hdr " + dir + "/ref.pfm -f " + dir + "/ref.png");
  REQUIRE(ref.exit_code == 0);
  const std::string bin = std::string("timeout --preserve-status -s TERM 0.5 ") + PT_PATHTRACER_BIN;
  auto r = test::run_cli("--no-progress " + common + " --checkpoint " + dir + "/ck.bin --hdr " + dir + "/part.pfm -f " + dir + "/part.png",
                         bin.c_str());
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 143);
  CHECK(r.output.find("stopped by SIGTERM") != std::string::npos);
  CHECK(test::file_exists(dir + "/ck.bin"));
  CHECK(test::file_exists(dir + "/part.png"));
  CHECK(test::read_text(dir + "/part.pfm") != test::read_text(dir + "/ref.pfm"));
  auto done = test::run_cli("--quiet -t 1 -r 64 48 " + spp(4096) + "-m 4 " + kScene + " --resume " + dir + "/ck.bin --hdr " + dir +
                            "/out.pfm -f " + dir + "/out.png");
  CAPTURE(done.output);
  REQUIRE(done.exit_code == 0);
  CHECK(test::read_text(dir + "/out.pfm") == test::read_text(dir + "/ref.pfm"));
}

TEST_CASE("checkpoint: corrupted, cut, foreign and mismatched checkpoints are refused; nothing is overwritten") {
  const std::string dir = test::temp_dir();
  const std::string ck = dir + "/ck.bin";
  const std::string common = "--quiet -t 2 -r 32 24 -s 16 -m 2 " + kScene;
  REQUIRE(test::run_cli(common + " --checkpoint " + ck + " --checkpoint-every 0.001 -f " + dir + "/a.png").exit_code == 0);
  const std::string good = test::read_text(ck);
  REQUIRE(good.size() > 64);
  auto refused = [&](const std::string& file, const std::string& flags, const std::string& needle) {
    const std::string out = dir + "/refused.png";
    auto r = test::run_cli(flags + " --resume " + file + " --checkpoint " + file + " -f " + out);
    CAPTURE(r.output);
    CHECK(r.exit_code == 1);
    CHECK(r.output.find(needle) != std::string::npos);
    CHECK(r.output.find(file) != std::string::npos);
    CHECK_FALSE(test::file_exists(out));
  };
  std::string flipped = good;
  flipped[flipped.size() / 2] ^= 0x40;
  test::write_text(dir + "/flipped.bin", flipped);
  refused(dir + "/flipped.bin", common, "corrupted");
  CHECK(test::read_text(dir + "/flipped.bin") == flipped);  // left as it was
  test::write_text(dir + "/cut.bin", good.substr(0, good.size() / 3));
  refused(dir + "/cut.bin", common, "corrupted or cut short");
  test::write_text(dir + "/foreign.bin", "not a checkpoint at all, just text");
  refused(dir + "/foreign.bin", common, "not a pathtracer checkpoint");
  // Each difference is named, with both values.
  refused(ck, "--quiet -t 2 -r 32 24 -s 32 -m 2 " + kScene, "-s: checkpoint 16, this command 32");
  refused(ck, "--quiet -t 2 -r 32 24 -s 16 -m 2 -p 0 0 8 8 " + kScene, "-p: checkpoint whole image, this command 0 0 8 8");
  refused(ck, "--quiet -t 2 -r 32 24 -s 16 -m 2 -a 8 0.05 " + kScene, "-a: checkpoint off, this command 8 0.05");
  refused(ck, "--quiet -t 2 -r 40 24 -s 16 -m 2 " + kScene, "-r: checkpoint 32 24, this command 40 24");
  refused(ck, "--quiet -t 2 -r 32 24 -s 16 -m 3 --seed 5 " + kScene,
          "-m: checkpoint 2, this command 3; --seed: checkpoint 0, this command 5");
  refused(ck, "--quiet -t 2 -r 32 24 -s 16 -m 2 -e " + test::shared_path("envmaps/courtyard.exr") + " " + kScene,
          "-e: checkpoint none, this command");
  refused(ck, "--quiet -t 2 -r 32 24 -s 16 -m 2 " + test::shared_scene("sky/CBspheres_lambertian.dae"), "the scene file's bytes differ");
  // The same path with other bytes (an edited scene).
  const std::string edited = dir + "/edited.dae";
  test::write_text(edited, test::read_text(kScene));
  const std::string ck2 = dir + "/ck2.bin";
  REQUIRE(test::run_cli(common.substr(0, common.size() - kScene.size()) + edited + " --checkpoint " + ck2 + " -f " + dir + "/b.png")
              .exit_code == 0);
  test::write_text(edited, test::read_text(kScene) + "<!-- edited -->\n");
  refused(ck2, "--quiet -t 2 -r 32 24 -s 16 -m 2 " + edited, "the scene file " + edited + " has other bytes");
  // Another build: the key's build id differs (a checkpoint of this one, its id changed).
  RenderState st = RenderState::parse(good, ck);
  st.key.build = "0123456789ab GNU 11.0 Release";
  test::write_text(dir + "/other_build.bin", st.serialize());
  refused(dir + "/other_build.bin", common, "another build: checkpoint '0123456789ab GNU 11.0 Release', this command '");
  // An older format.
  std::string old = good;
  old[7] = '1';
  test::write_text(dir + "/old.bin", old);
  refused(dir + "/old.bin", common, "format PTCKPT01, written by another build");
  test::write_text(dir + "/empty.bin", "");
  refused(dir + "/empty.bin", common, "the checkpoint file is empty");
  CHECK(test::read_text(ck) == good);
  refused(dir + "/none.bin", common, "none.bin");
}
