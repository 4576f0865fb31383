#include "render/stages.hpp"

namespace pt {

void accumulate_stage(const PathQueue& paths, Film& film, TraceCounters& c) {
  for (size_t i = 0; i < paths.size(); ++i) accumulate_sample(film, paths.pixel[i], paths.radiance(i), c);
}

}  // namespace pt
