#include "render/vertex_rules.hpp"

namespace pt {

void roulette_stage(const StageContext& ctx, RayQueue& next, PathQueue& paths) {
  size_t kept = 0;
  for (size_t i = 0; i < next.size(); ++i) {
    if (!roulette_survives(ctx, next.path[i], paths)) continue;
    if (kept != i) next.move_element(i, kept);
    ++kept;
  }
  next.count = kept;
}

}  // namespace pt
