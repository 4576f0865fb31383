// Every input under tests/fuzz/regressions (seeds, and each crash or hang the fuzzers found, after
// its fix) is loaded again: it must load or fail with InputError, never crash or throw anything else.
#include "core/error.hpp"
#include "scene/camera.hpp"
#include "test_util.hpp"

#include <dirent.h>
#include <doctest/doctest.h>

#include <algorithm>
#include <fstream>
#include <sstream>

using namespace pt;

namespace {
std::vector<std::string> files_in(const std::string& dir) {
  std::vector<std::string> out;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') out.push_back(dir + "/" + e->d_name);
    ::closedir(d);
  }
  std::sort(out.begin(), out.end());
  return out;
}
std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
}  // namespace

TEST_CASE("fuzz regression inputs load or fail cleanly") {
  const std::string root = test::source_path("tests/fuzz/regressions");
  size_t n = 0, loaded = 0;
  for (const char* kind : {"dae", "obj", "camera"}) {
    for (const std::string& f : files_in(root + "/" + kind)) {
      CAPTURE(f);
      ++n;
      const std::string text = slurp(f);
      try {
        if (std::string(kind) == "dae")
          load_dae_from_memory(text, f);
        else if (std::string(kind) == "obj")
          load_obj_from_memory(text, f, "/nonexistent");
        else
          parse_camera_settings(text, f, 64, 48);
        ++loaded;
      } catch (const InputError& e) {
        CHECK(std::string(e.what()).find(f) != std::string::npos);  // the message names the input
      }
    }
  }
  MESSAGE(n << " regression inputs, " << loaded << " load, the rest fail with InputError");
  CHECK(n >= 3);
}
