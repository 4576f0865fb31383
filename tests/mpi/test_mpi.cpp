// pathtracer-mpi on loopback: 1, 2 and 3 ranks give the single process's bytes (PNG, PFM, EXR) and
// counters in every mode; a job killed and resumed with another rank count ends with the same
// bytes; a rank that dies ends the job with a message that names it.
#include "test_util.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

using namespace pt;

namespace {

const std::string kScene = test::source_path("scenes/cornell_spheres.dae");

std::string mpirun(int ranks) {
  return std::string(PT_MPIEXEC) + " --allow-run-as-root --oversubscribe --mca btl_vader_single_copy_mechanism none -np " +
         std::to_string(ranks) + " " + PT_PATHTRACER_MPI_BIN;
}

struct Mode {
  const char* name;
  std::string flags;
};

}  // namespace

TEST_CASE("MPI: 1, 2 and 3 ranks give the single process's bytes and counters in every mode") {
  const std::string dir = test::temp_dir();
  // A reference for the progressive mode's error rows.
  REQUIRE(test::run_cli("--quiet -t 2 -r 48 36 -s 64 -m 3 " + kScene + " --hdr " + dir + "/reference.pfm").exit_code == 0);
  const std::vector<Mode> modes = {
      {"uniform", "-s 32 -m 4"},
      {"-a", "-s 64 -m 4 -a 8 0.05"},
      {"--allocate error", "-s 32 -m 4 --allocate error"},
      {"progressive --reference", "-s 16 -m 3 --reference " + dir + "/reference.pfm"},
      {"-H", "-s 16 -m 3 -H"},
      {"-p", "-s 32 -m 4 -p 5 4 30 20"},
  };
  for (const Mode& m : modes) {
    const std::string common = "--quiet -r 48 36 " + m.flags + " " + kScene;
    auto one = test::run_cli("-t 2 " + common + " -f " + dir + "/one.png --hdr " + dir + "/one.pfm --stats-json " + dir + "/one.json");
    CAPTURE(m.name);
    REQUIRE(one.exit_code == 0);
    const auto j1 = nlohmann::json::parse(test::read_text(dir + "/one.json"));
    for (int ranks : {1, 2, 3}) {
      CAPTURE(ranks);
      auto r = test::run_cli("-t 1 " + common + " -f " + dir + "/mpi.png --hdr " + dir + "/mpi.pfm --stats-json " + dir + "/mpi.json",
                             mpirun(ranks).c_str());
      CAPTURE(r.output);
      REQUIRE(r.exit_code == 0);
      CHECK(test::read_text(dir + "/mpi.pfm") == test::read_text(dir + "/one.pfm"));
      CHECK(test::read_text(dir + "/mpi.png") == test::read_text(dir + "/one.png"));
      const auto j = nlohmann::json::parse(test::read_text(dir + "/mpi.json"));
      CHECK(j["rays"] == j1["rays"]);
      CHECK(j["primitive_tests"] == j1["primitive_tests"]);
      CHECK(j["nodes_visited"] == j1["nodes_visited"]);
      CHECK(j["samples"] == j1["samples"]);
      CHECK(j["ranks"] == ranks);
    }
  }
}

TEST_CASE("MPI: the EXR bytes of one process, and the log written once, by rank 0") {
  // The EXR header records the options given (-t and the output path among them): the same
  // command in two folders, one process and three ranks.
  const std::string a = test::temp_dir(), b = test::temp_dir();
  const std::string flags = " -t 1 -r 32 24 -s 8 -m 2 " + kScene + " -f out.exr";
  auto one = test::run_cli("--no-progress" + flags, ("cd " + a + " && " + PT_PATHTRACER_BIN).c_str());
  REQUIRE(one.exit_code == 0);
  auto r = test::run_cli("--no-progress" + flags, ("cd " + b + " && " + mpirun(3)).c_str());
  CAPTURE(r.output);
  REQUIRE(r.exit_code == 0);
  CHECK(test::read_text(b + "/out.exr") == test::read_text(a + "/out.exr"));
  CHECK(test::read_text(a + "/out.exr").size() > 100);
  size_t lines = 0;
  for (size_t at = r.output.find("BVH traced"); at != std::string::npos; at = r.output.find("BVH traced", at + 1)) ++lines;
  CHECK(lines == 1);
  CHECK(r.output.find("million rays per second by rank: 0:") != std::string::npos);
}

TEST_CASE("MPI: killed (SIGKILL) and resumed with another rank count, the bytes of an uninterrupted render") {
  const std::string dir = test::temp_dir();
  const std::string common = "--quiet -t 1 -r 64 48 -s 384 -m 4 " + kScene;
  REQUIRE(test::run_cli("-t 2 " + common + " --hdr " + dir + "/ref.pfm").exit_code == 0);
  const std::string ck = dir + "/ck.bin";
  const std::string killed = "timeout -s KILL 1.5 " + mpirun(2);
  auto first = test::run_cli(common + " --checkpoint " + ck + " --checkpoint-every 0.05 --hdr " + dir + "/out.pfm", killed.c_str());
  CAPTURE(first.output);
  if (first.exit_code != 0) {
    REQUIRE(test::file_exists(ck));
    auto resumed = test::run_cli(common + " --resume " + ck + " --checkpoint " + ck + " --hdr " + dir + "/out.pfm", mpirun(3).c_str());
    CAPTURE(resumed.output);
    REQUIRE(resumed.exit_code == 0);
  }
  CHECK(test::read_text(dir + "/out.pfm") == test::read_text(dir + "/ref.pfm"));
}

TEST_CASE("MPI: a rank that dies ends the job with a message naming it, not a hang") {
  const std::string dir = test::temp_dir();
  // Rank 1 is killed 1 s in; mpirun must end the job and say which process died.
  const std::string cmd = "( " + mpirun(2) + " --quiet -t 1 -r 64 48 -s 100000 -m 4 " + kScene + " -f " + dir +
                          "/x.png & sleep 1.5; pkill -KILL -n -f 'pathtracer-mpi.*" + dir + "'; wait %1 )";
  auto r = test::run_cli("", (std::string("timeout 60 bash -c ") + test::shell_quote(cmd)).c_str());
  CAPTURE(r.output);
  CHECK(r.exit_code != 0);
  CHECK(r.exit_code != 124);  // not the timeout: the job ended by itself
  CHECK((r.output.find("rank") != std::string::npos || r.output.find("process") != std::string::npos));
  CHECK_FALSE(test::file_exists(dir + "/x.png"));
}

namespace {
/// An MPMD job: one rank with `a`, the others (`more` of them) with `b`.
test::RunResult mpmd(const std::string& a, const std::string& b, int more = 1) {
  const std::string bin = std::string(PT_PATHTRACER_MPI_BIN);
  const std::string cmd = std::string(PT_MPIEXEC) +
                          " --allow-run-as-root --oversubscribe --mca btl_vader_single_copy_mechanism none -np 1 " + bin + " " + a +
                          " : -np " + std::to_string(more) + " " + bin + " " + b;
  return test::run_cli("", ("timeout 60 " + cmd).c_str());
}
}  // namespace

TEST_CASE("MPI: ranks given different scenes, settings or maps refuse the job before any tile, naming the ranks and what differs") {
  const std::string dir = test::temp_dir();
  const std::string out = " -f " + dir + "/x.png --hdr " + dir + "/x.pfm ";
  const std::string common = "--quiet -t 1 -r 32 24 -s 8" + out;
  struct Mismatch {
    const char* name;
    std::string a, b;
    std::vector<std::string> needles;
  };
  const std::string lamb = test::shared_scene("sky/CBspheres_lambertian.dae"), bunny = test::shared_scene("sky/CBbunny.dae");
  const std::vector<Mismatch> cases = {
      {"scene",
       common + lamb,
       common + bunny,
       {"rank 1 differs from rank 0: the scene file's bytes differ: rank 0 " + lamb + ", rank 1 " + bunny}},
      {"-s", common + kScene, common + "-s 16 " + kScene, {"rank 1 differs from rank 0: -s: rank 0 8, rank 1 16"}},
      {"-m and --seed", common + kScene, common + "-m 3 --seed 2 " + kScene, {"-m: rank 0 1, rank 1 3; --seed: rank 0 0, rank 1 2"}},
      {"map",
       common + "-e " + test::shared_path("envmaps/city.exr") + " " + kScene,
       common + "-e " + test::shared_path("envmaps/courtyard.exr") + " " + kScene,
       {"the environment map's bytes differ"}},
  };
  for (const Mismatch& m : cases) {
    CAPTURE(m.name);
    for (int more : {1, 2}) {
      auto r = mpmd(m.a, m.b, more);
      CAPTURE(r.output);
      CHECK(r.exit_code != 0);
      CHECK(r.exit_code != 124);  // ended by itself
      CHECK(r.output.find("error: the ranks were given different renders, so none is rendered") != std::string::npos);
      for (const std::string& n : m.needles) CHECK(r.output.find(n) != std::string::npos);
      if (more == 2) CHECK(r.output.find("rank 2 differs from rank 0") != std::string::npos);
      CHECK_FALSE(test::file_exists(dir + "/x.png"));
      CHECK_FALSE(test::file_exists(dir + "/x.pfm"));
    }
  }
  // When to stop: passes end together, so the ranks must agree on --time.
  auto timed = mpmd(common + "--time 30 " + kScene, common + kScene);
  CAPTURE(timed.output);
  CHECK(timed.exit_code != 0);
  CHECK(timed.output.find("--time: rank 0 30, rank 1 none") != std::string::npos);
  CHECK_FALSE(test::file_exists(dir + "/x.png"));
  // Settings that do not change the image (-t, the output path, --quiet) may differ.
  auto ok = mpmd(common + "-t 2 " + kScene, "--no-progress -t 1 -r 32 24 -s 8 -f " + dir + "/other.png " + kScene);
  CAPTURE(ok.output);
  CHECK(ok.exit_code == 0);
  CHECK(test::file_exists(dir + "/x.png"));
}

TEST_CASE("MPI: --checkpoint on some ranks only: rank 0's decides, and the bytes are the single process's") {
  const std::string dir = test::temp_dir();
  const std::string common = "--quiet -t 1 -r 48 36 -s 64 -m 3 " + kScene;
  REQUIRE(test::run_cli("-t 2 " + common + " --hdr " + dir + "/one.pfm").exit_code == 0);
  for (int with_on_rank0 : {1, 0}) {
    CAPTURE(with_on_rank0);
    const std::string ck = " --checkpoint " + dir + "/ck.bin --checkpoint-every 0.001";
    std::remove((dir + "/ck.bin").c_str());
    auto r = mpmd(common + " --hdr " + dir + "/mpi.pfm" + (with_on_rank0 ? ck : ""), common + (with_on_rank0 ? "" : ck), 2);
    CAPTURE(r.output);
    REQUIRE(r.exit_code == 0);
    CHECK(test::read_text(dir + "/mpi.pfm") == test::read_text(dir + "/one.pfm"));
    CHECK(test::file_exists(dir + "/ck.bin") == bool(with_on_rank0));
  }
}
