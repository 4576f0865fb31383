#include "io/error.hpp"

#include <cstdio>
#include <mutex>

namespace pt {

namespace {
std::mutex g_mutex;
std::string g_warnings;
}  // namespace

void warn(const std::string& msg) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_warnings += msg + "\n";
  std::fprintf(stderr, "[PathTracer] warning: %s\n", msg.c_str());
}
const std::string& warnings_so_far() { return g_warnings; }
void clear_warnings() {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_warnings.clear();
}

}  // namespace pt
