#include "render/stages.hpp"

namespace pt {

void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays,
                     TraceCounters& c) {
  hits.clear();
  hits.reserve_slots(rays.size());
  const size_t n = rays.size();
  for (size_t i = 0; i < n; ++i) {
    const Hit h = trace_closest(ctx, rays.ray(i), camera_rays, c);
    const size_t k = hits.grow_one();
    hits.t[k] = h.t;
    hits.prim[k] = h.prim;
    hits.b1[k] = h.b1;
    hits.b2[k] = h.b2;
  }
}

}  // namespace pt
