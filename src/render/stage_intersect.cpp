#include "render/stages.hpp"

namespace pt {

void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays,
                     TraceCounters& c) {
  hits.clear();
  hits.reserve_slots(rays.size());
  const size_t n = rays.size();
  for (size_t i = 0; i < n; ++i) {
    const Ray r = rays.ray(i);
    Hit h = ctx.accel->closest(r, c);
    if (camera_rays && ctx.camera_only) {
      Ray r2 = r;
      r2.tmax = h.valid() ? h.t : r.tmax;
      Hit h2 = ctx.camera_only->closest(r2, c);
      if (h2.valid() && closer(h2.t, h2.prim, h)) h = h2;
    }
    const size_t k = hits.grow_one();
    hits.t[k] = h.t;
    hits.prim[k] = h.prim;
    hits.b1[k] = h.b1;
    hits.b2[k] = h.b2;
  }
  if (camera_rays) c.camera_rays += n;
  else c.bounce_rays += n;
}

}  // namespace pt
