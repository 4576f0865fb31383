#include "render/stages.hpp"

namespace pt {

void accumulate_stage(const PathQueue& paths, Film& film, TraceCounters& c) {
  // Run by run of one pixel's paths (the queue is pixel-major): a run's accepted samples in order,
  // as accumulate_sample adds them one at a time.
  constexpr size_t kRun = 64;  // samples held at once
  Vec3 run[kRun];
  const size_t n = paths.size();
  for (size_t i = 0; i < n;) {
    const uint32_t p = paths.pixel[i];
    size_t k = 0;
    for (; i < n && paths.pixel[i] == p && k < kRun; ++i) {
      const Vec3 L = paths.radiance(i);
      if (sample_accepted(L, c)) run[k++] = L;
    }
    film.add_run(p, run, k);
  }
}

}  // namespace pt
