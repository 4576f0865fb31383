#include "render/stages.hpp"

namespace pt {

void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays, TraceCounters& c) {
  hits.clear();
  hits.reserve_slots(rays.size());
  for (size_t i0 = 0; i0 < rays.size(); i0 += kRayChunk)
    intersect_chunk(ctx, rays, i0, std::min(kRayChunk, rays.size() - i0), hits, camera_rays, c);
}

void intersect_chunk(const StageContext& ctx, const RayQueue& rays, size_t i0, size_t m, HitQueue& hits, bool camera_rays,
                     TraceCounters& c) {
  // Camera rays of neighbouring pixels and samples are coherent: packets (unless --packets off).
  // Bounce rays go to the tree's incoherent kernel (streams or one ray at a time).
  Ray r[kRayChunk];
  gather_rays(rays, i0, m, r);
  {
    Hit h[kRayChunk];
    if (!camera_rays) {
      ctx.tree.closest_many(r, m, h, c);
      c.bounce_rays += m;
    } else if (ctx.settings->packets) {
      trace_closest_camera_packet(ctx, r, m, h, c);
    } else {
      for (size_t j = 0; j < m; ++j) h[j] = trace_closest(ctx, r[j], true, c);
    }
    // The caller reserved the rows: the answers go straight into them (no capacity check per
    // hit, and the rows' pointers loaded once).
    hits.count = std::max(hits.count, i0 + m);
    float* __restrict t = hits.t.data() + i0;
    uint32_t* __restrict prim = hits.prim.data() + i0;
    float* __restrict b1 = hits.b1.data() + i0;
    float* __restrict b2 = hits.b2.data() + i0;
    for (size_t j = 0; j < m; ++j) {
      t[j] = h[j].t;
      prim[j] = h[j].prim;
      b1[j] = h[j].b1;
      b2[j] = h[j].b2;
    }
  }
  // The hits' materials from the triangles' records, and their vertices prefetched for the
  // shade stage that reads them next (the loads of the records do not wait on one another, so
  // their misses overlap).
  const TriangleIndex* index = ctx.tri_index.data();
  const float* vertices = ctx.shading_vertices.data();
  const uint32_t vf = ctx.vertex_floats();
  const uint32_t* prim = hits.prim.data() + i0;
  uint32_t* material = hits.material.data() + i0;
  for (size_t j = 0; j < m; ++j) {
    const uint32_t p = prim[j];
    if (p == kNoHit || PrimId{p}.is_sphere()) {
      material[j] = ctx.material_of(p);
      continue;
    }
    const TriangleIndex& t = index[p];
    material[j] = t.material;
    for (uint32_t c = 0; c < 3; ++c) __builtin_prefetch(vertices + size_t(t.v[c]) * vf);
  }
}

}  // namespace pt
