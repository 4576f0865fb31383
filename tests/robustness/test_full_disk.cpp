// Full disks lose nothing that was saved: on a 64 KiB tmpfs (mount needs root, as CI runs), a
// checkpoint that cannot be written keeps the last good one, warns, and the render goes on and
// tries again; outputs that cannot be written end the run non-zero naming the checkpoint to
// resume from; every output kind is the complete file or none, never a temporary left behind.
#include "io/exr.hpp"
#include "io/image.hpp"
#include "render/checkpoint.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>
#include <nlohmann/json.hpp>

#include <dirent.h>
#include <sys/mount.h>
#include <unistd.h>

using namespace pt;

namespace {

const std::string kScene = test::source_path("scenes/cornell_spheres.dae");

/// A 64 KiB tmpfs, unmounted when the test ends; `ok` is false where mounting is not allowed.
struct SmallDisk {
  std::string dir;
  bool ok = false;
  SmallDisk() : dir(test::temp_dir() + "/disk") {
    ::mkdir(dir.c_str(), 0755);
    ok = ::geteuid() == 0 && ::mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=64k") == 0;
  }
  ~SmallDisk() {
    if (ok) ::umount(dir.c_str());
  }
  /// Fills the disk until `free_bytes` are left (to a page).
  void fill(size_t free_bytes) {
    const std::string path = dir + "/filler";
    std::remove(path.c_str());
    std::FILE* f = std::fopen(path.c_str(), "wb");
    REQUIRE(f);
    const size_t n = 64 * 1024 - free_bytes;
    const std::vector<char> zeros(n + 1, 0);
    if (n) std::fwrite(zeros.data(), 1, n, f);
    std::fclose(f);
  }
  std::vector<std::string> files() const {
    std::vector<std::string> out;
    if (DIR* d = ::opendir(dir.c_str())) {
      while (dirent* e = ::readdir(d))
        if (e->d_name[0] != '.') out.push_back(e->d_name);
      ::closedir(d);
    }
    return out;
  }
  bool has_temporary() const {
    for (const std::string& f : files())
      if (f.find(".tmp") != std::string::npos) return true;
    return false;
  }
};

#define REQUIRE_DISK(d)                                                \
  if (!(d).ok) {                                                       \
    MESSAGE("skipped: mounting a tmpfs needs root (CI runs as root)"); \
    CHECK(::geteuid() != 0);                                           \
    return;                                                            \
  }

size_t count(const std::string& hay, const std::string& needle) {
  size_t n = 0;
  for (size_t at = hay.find(needle); at != std::string::npos; at = hay.find(needle, at + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("full disk: a checkpoint that cannot be written warns, and the render goes on, trying again at each interval") {
  SmallDisk disk;
  REQUIRE_DISK(disk);
  disk.fill(0);
  const std::string out = test::temp_dir() + "/out.png";
  auto r = test::run_cli("--no-progress -t 2 -r 64 48 -s 64 -m 3 --checkpoint " + disk.dir + "/ck.bin --checkpoint-every 0.001 -f " + out +
                         " " + kScene);
  CAPTURE(r.output);
  CHECK(r.exit_code == 0);
  CHECK(test::file_exists(out));
  // Every pass end is due at this interval: the render tried at each one (and at its end).
  CHECK(count(r.output,
              "ck.bin: cannot write checkpoint: No space left on device; no checkpoint has been written yet; the render goes on") >= 2);
  CHECK(disk.files() == std::vector<std::string>{"filler"});
}

TEST_CASE("full disk: the last good checkpoint stays in place, and a run whose outputs fail names it; resuming it finishes") {
  SmallDisk disk;
  REQUIRE_DISK(disk);
  const std::string dir = test::temp_dir(), ck = disk.dir + "/ck.bin";
  const std::string common = "--quiet -t 2 -r 16 12 -s 64 -m 3 " + kScene;
  REQUIRE(test::run_cli(common + " --hdr " + dir + "/ref.pfm -f " + dir + "/ref.png").exit_code == 0);
  // A good checkpoint of the whole render, written while there was room.
  auto first = test::run_cli(common + " --checkpoint " + ck + " -f " + disk.dir + "/first.png");
  REQUIRE(first.exit_code == 0);
  std::remove((disk.dir + "/first.png").c_str());
  const std::string good = test::read_text(ck);
  REQUIRE(good.size() > 100);
  disk.fill(good.size() + 4096);  // the checkpoint and a page: no room for a second copy
  auto r =
      test::run_cli(common + " --resume " + ck + " --checkpoint " + ck + " -f " + disk.dir + "/out.png --hdr " + disk.dir + "/out.pfm");
  CAPTURE(r.output);
  CHECK(r.exit_code == 1);
  CHECK(r.output.find("the last good checkpoint, " + ck) != std::string::npos);
  CHECK(r.output.find("out.pfm: cannot write PFM: No space left on device") != std::string::npos);
  CHECK(r.output.find("its work is saved in " + ck + ": --resume " + ck) != std::string::npos);
  CHECK(test::read_text(ck) == good);
  CHECK_FALSE(disk.has_temporary());
  // With room again, the command it names writes the uninterrupted render's bytes.
  disk.fill(64 * 1024);
  auto done = test::run_cli(common + " --resume " + ck + " --checkpoint " + ck + " -f " + dir + "/out.png --hdr " + dir + "/out.pfm");
  CAPTURE(done.output);
  CHECK(done.exit_code == 0);
  CHECK(test::read_text(dir + "/out.pfm") == test::read_text(dir + "/ref.pfm"));
  CHECK(test::read_text(dir + "/out.png") == test::read_text(dir + "/ref.png"));
}

TEST_CASE("full disk: every output kind is the complete file or none, never a temporary") {
  SmallDisk disk;
  REQUIRE_DISK(disk);
  const std::string dir = test::temp_dir();
  const std::string common = "--quiet -t 2 -r 40 30 -s 8 -m 2 " + kScene;
  REQUIRE(test::run_cli(common + " --hdr " + dir + "/ref.pfm").exit_code == 0);
  const std::string d = disk.dir;
  for (size_t free_kib : {0, 4, 12, 24, 40, 56}) {
    CAPTURE(free_kib);
    disk.fill(free_kib * 1024);
    for (const std::string image : {"o.png", "o.exr"}) {
      for (const char* f : {"o.png", "o.pfm", "o.exr", "s.json", "e.csv", "ck.bin"}) std::remove((d + "/" + f).c_str());
      auto r = test::run_cli(common + " -f " + d + "/" + image + " --hdr " + d + "/o.pfm --stats-json " + d + "/s.json --reference " + dir +
                             "/ref.pfm --error-log " + d + "/e.csv --checkpoint " + d + "/ck.bin");
      CAPTURE(r.output);
      CHECK(r.exit_code != -1);  // exited, did not crash
      CHECK_FALSE(disk.has_temporary());
      bool all = true;
      if (test::file_exists(d + "/o.png")) {
        int w = 0, h = 0;
        CHECK(test::png_size(d + "/o.png", w, h));
        CHECK(w == 40);
      } else
        all = all && image != "o.png";
      if (test::file_exists(d + "/o.exr"))
        CHECK(read_exr(d + "/o.exr").width == 40);
      else
        all = all && image != "o.exr";
      if (test::file_exists(d + "/o.pfm"))
        CHECK(read_pfm(d + "/o.pfm").height == 30);
      else
        all = false;
      if (test::file_exists(d + "/s.json"))
        CHECK(nlohmann::json::parse(test::read_text(d + "/s.json"))["width"] == 40);
      else
        all = false;
      if (test::file_exists(d + "/e.csv"))
        CHECK(test::read_text(d + "/e.csv").find("seconds,spp,rays") == 0);
      else
        all = false;
      if (test::file_exists(d + "/ck.bin")) CHECK(RenderState::parse(test::read_text(d + "/ck.bin"), "ck.bin").film.width == 40);
      // Every output written: exit 0; any missing: non-zero, with the reason.
      CHECK((r.exit_code == 0) == all);
      if (!all) CHECK(r.output.find("No space left on device") != std::string::npos);
    }
  }
}
