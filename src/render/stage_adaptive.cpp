#include "render/stages.hpp"

namespace pt {

void adaptive_stage(const Film& film, const RenderSettings& s, std::vector<uint32_t>& pixels) {
  size_t kept = 0;
  for (uint32_t p : pixels) {
    if (film.n[p] >= uint32_t(s.spp)) continue;
    if (s.adaptive && film.converged(p, s.tolerance)) continue;
    pixels[kept++] = p;
  }
  pixels.resize(kept);
}

}  // namespace pt
