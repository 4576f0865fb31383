#include "core/error.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <sys/stat.h>
#include <mutex>

namespace pt {

namespace {
std::mutex g_mutex;
std::string g_warnings;
}  // namespace

void require_regular_file(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw InputError(FileLoc{path, 0, ""}, std::string("cannot open file: ") + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw InputError(FileLoc{path, 0, ""}, "not a regular file");
}

bool g_warnings_silent = false;

void warn(const std::string& msg) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_warnings += msg + "\n";
  if (!g_warnings_silent) std::fprintf(stderr, "[PathTracer] warning: %s\n", msg.c_str());
}
void set_warnings_silent(bool silent) { g_warnings_silent = silent; }
const std::string& warnings_so_far() { return g_warnings; }
void clear_warnings() {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_warnings.clear();
}

}  // namespace pt
