#pragma once
// Performance counters: one plain struct per thread (no shared atomics in the hot loop), merged
// once at the end, so totals are exact under any thread count.
#include <tbb/enumerable_thread_specific.h>

#include <chrono>
#include <cstdint>

namespace pt {

/// The counters, declared once: the sums, the reduction over ranks and the checkpoints iterate
/// this list (with stage_ns after it), so a new counter is one line.
// clang-format off
#define PT_TRACE_COUNTERS(X)                                                        \
  X(camera_rays)       /* closest-hit queries from the camera */                    \
  X(bounce_rays)       /* closest-hit queries after a scattering event */           \
  X(shadow_rays)       /* any-hit queries */                                        \
  X(nodes_visited)     /* BVH nodes whose child boxes were tested */                \
  X(prim_tests)        /* ray/primitive intersection tests */                       \
  X(nonfinite_samples) /* samples dropped for a NaN or Inf radiance */              \
  X(rejected_rays)     /* rays with a NaN/Inf origin or direction, answered as misses */
// clang-format on

struct TraceCounters {
#define PT_COUNTER_DECLARE(name) uint64_t name = 0;
  PT_TRACE_COUNTERS(PT_COUNTER_DECLARE)
#undef PT_COUNTER_DECLARE
  /// Wall time per wavefront stage (nanoseconds, summed over this thread's tiles).
  enum Stage { kGenerate, kIntersect, kShade, kShadow, kRoulette, kAccumulate, kAdaptive, kStageCount };
  uint64_t stage_ns[kStageCount] = {};
  static const char* stage_name(int s) {
    static const char* names[kStageCount] = {"generate", "intersect", "shade", "shadow", "roulette", "accumulate", "adaptive"};
    return names[s];
  }
  uint64_t rays() const { return camera_rays + bounce_rays + shadow_rays; }
  /// f(value) for every counter in the list's order, then the stage times.
  template <class Self, class F>
  static void for_each(Self& c, F&& f) {
#define PT_COUNTER_VISIT(name) f(c.name);
    PT_TRACE_COUNTERS(PT_COUNTER_VISIT)
#undef PT_COUNTER_VISIT
    for (auto& ns : c.stage_ns) f(ns);
  }
  static constexpr size_t kFields = [] {
    size_t n = 0;
#define PT_COUNTER_COUNT(name) ++n;
    PT_TRACE_COUNTERS(PT_COUNTER_COUNT)
#undef PT_COUNTER_COUNT
    return n + size_t(kStageCount);
  }();
  TraceCounters& operator+=(const TraceCounters& o) {
    uint64_t* mine[kFields];
    size_t k = 0;
    for_each(*this, [&](uint64_t& v) { mine[k++] = &v; });
    k = 0;
    for_each(o, [&](uint64_t v) { *mine[k++] += v; });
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
