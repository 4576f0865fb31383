#include "io/progress.hpp"

#include <cstdio>

namespace pt {

Progress::Progress(bool enabled, bool terminal)
    : enabled_(enabled), terminal_(terminal), start_(std::chrono::steady_clock::now()), last_(start_) {}

void Progress::update(size_t done, size_t total, uint64_t rays) {
  if (!enabled_ || total == 0) return;
  std::unique_lock<std::mutex> lock(m_, std::try_to_lock);
  if (!lock.owns_lock() && done != total) return;
  if (!lock.owns_lock()) lock.lock();
  auto now = std::chrono::steady_clock::now();
  double elapsed = std::chrono::duration<double>(now - start_).count();
  double frac = double(done) / double(total);
  if (terminal_) {
    if (done != total && std::chrono::duration<double>(now - last_).count() < 0.2) return;
    last_ = now;
    double eta = frac > 0 ? elapsed * (1 - frac) / frac : 0;
    int bars = int(frac * 30);
    char bar[31];
    for (int i = 0; i < 30; ++i) bar[i] = i < bars ? '#' : '.';
    bar[30] = 0;
    std::fprintf(stderr, "\r[%s] %3d%%  elapsed %.1fs  ETA %.1fs  %.1f Mrays/s ", bar, int(frac * 100), elapsed, eta,
                 elapsed > 0 ? double(rays) / elapsed / 1e6 : 0.0);
    drew_ = true;
    if (std::fflush(stderr) != 0 || std::ferror(stderr)) enabled_ = false;  // nobody reads it any more
  } else {
    int decile = int(frac * 10);
    if (decile > last_decile_) {
      last_decile_ = decile;
      std::fprintf(stderr, "[PathTracer] progress %d%% (%.1fs, %.1f Mrays/s)\n", decile * 10, elapsed,
                   elapsed > 0 ? double(rays) / elapsed / 1e6 : 0.0);
      if (std::fflush(stderr) != 0 || std::ferror(stderr)) enabled_ = false;
    }
  }
}

void Progress::finish() {
  if (enabled_ && terminal_ && drew_) std::fprintf(stderr, "\n");
}

}  // namespace pt
