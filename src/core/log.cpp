#include "core/log.hpp"

namespace pt {

namespace {
bool g_quiet = false;
}

void set_log_quiet(bool quiet) { g_quiet = quiet; }
bool log_quiet() { return g_quiet; }

void log_line(const char* fmt, ...) {
  if (g_quiet) return;
  std::fputs("[PathTracer] ", stdout);
  va_list ap;
  va_start(ap, fmt);
  std::vfprintf(stdout, fmt, ap);
  va_end(ap);
  std::fputc('\n', stdout);
  // A reader that went away (`| head -1`: EPIPE, SIGPIPE being ignored) ends the log, not the
  // render: the image is still written and the exit status is the render's.
  if (std::fflush(stdout) != 0 || std::ferror(stdout)) g_quiet = true;
}

}  // namespace pt
