#include "render/stages.hpp"

namespace pt {

void accumulate_stage(const PathQueue& paths, Film& film, TraceCounters& c) {
  for (size_t i = 0; i < paths.size(); ++i) {
    const Vec3 L = paths.radiance(i);
    if (!all_finite(L)) {
      ++c.nonfinite_samples;
      continue;
    }
    film.add(paths.pixel[i], L);
  }
}

}  // namespace pt
