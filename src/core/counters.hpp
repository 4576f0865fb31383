#pragma once
// Performance counters: one plain struct per thread (no shared atomics in the hot loop), merged
// once at the end, so totals are exact under any thread count.
#include <tbb/enumerable_thread_specific.h>

#include <chrono>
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
  /// Wall time per wavefront stage (nanoseconds, summed over this thread's tiles).
  enum Stage { kGenerate, kIntersect, kShade, kShadow, kRoulette, kAccumulate, kAdaptive, kStageCount };
  uint64_t stage_ns[kStageCount] = {};
  static const char* stage_name(int s) {
    static const char* names[kStageCount] = {"generate", "intersect", "shade", "shadow", "roulette", "accumulate", "adaptive"};
    return names[s];
  }
  uint64_t rays() const { return camera_rays + bounce_rays + shadow_rays; }
  TraceCounters& operator+=(const TraceCounters& o) {
    camera_rays += o.camera_rays;
    bounce_rays += o.bounce_rays;
    shadow_rays += o.shadow_rays;
    nodes_visited += o.nodes_visited;
    prim_tests += o.prim_tests;
    nonfinite_samples += o.nonfinite_samples;
    rejected_rays += o.rejected_rays;
    for (int i = 0; i < kStageCount; ++i) stage_ns[i] += o.stage_ns[i];
    return *this;
  }
};

/// Wall-clock seconds since t0 (steady clock).
inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Adds the scope's wall time to one stage's counter.
class StageTimer {
 public:
  StageTimer(TraceCounters& c, TraceCounters::Stage s) : c_(c), s_(s), t0_(std::chrono::steady_clock::now()) {}
  ~StageTimer() {
    c_.stage_ns[s_] += uint64_t(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0_).count());
  }

 private:
  TraceCounters& c_;
  TraceCounters::Stage s_;
  std::chrono::steady_clock::time_point t0_;
};

using ThreadCounters = tbb::enumerable_thread_specific<TraceCounters>;

inline TraceCounters merge(ThreadCounters& tc) {
  TraceCounters total;
  for (auto& c : tc) total += c;
  return total;
}

}  // namespace pt
