#pragma once
// Performance counters: one plain struct per thread (no shared atomics in the hot loop), merged
// once at the end, so totals are exact under any thread count.
#include <tbb/enumerable_thread_specific.h>

#include <cstdint>

namespace pt {

struct TraceCounters {
  uint64_t camera_rays = 0;   ///< closest-hit queries from the camera
  uint64_t bounce_rays = 0;   ///< closest-hit queries after a scattering event
  uint64_t shadow_rays = 0;   ///< any-hit queries
  uint64_t nodes_visited = 0; ///< BVH nodes whose child boxes were tested
  uint64_t prim_tests = 0;    ///< ray/primitive intersection tests
  uint64_t nonfinite_samples = 0;
  uint64_t rejected_rays = 0; ///< rays with a NaN/Inf origin or direction, answered as misses
  uint64_t rays() const { return camera_rays + bounce_rays + shadow_rays; }
  TraceCounters& operator+=(const TraceCounters& o) {
    camera_rays += o.camera_rays;
    bounce_rays += o.bounce_rays;
    shadow_rays += o.shadow_rays;
    nodes_visited += o.nodes_visited;
    prim_tests += o.prim_tests;
    nonfinite_samples += o.nonfinite_samples;
    rejected_rays += o.rejected_rays;
    return *this;
  }
};

using ThreadCounters = tbb::enumerable_thread_specific<TraceCounters>;

inline TraceCounters merge(ThreadCounters& tc) {
  TraceCounters total;
  for (auto& c : tc) total += c;
  return total;
}

}  // namespace pt
