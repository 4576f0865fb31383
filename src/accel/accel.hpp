#pragma once
// Accel: the scene's ray queries (closest hit, any hit; one ray, packets, streams) with kernels
// bound once from what the tree holds. The one face of accel/ that render/ uses.
#include "accel/stream_mode.hpp"
#include "accel/brute.hpp"
#include "accel/kernel_tuner.hpp"
#include "accel/packet.hpp"
#include "accel/stream.hpp"
#include "accel/walk.hpp"

#include <algorithm>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <vector>

namespace pt {

/// The packet groups and stream slots of the kernels Accel binds.
inline constexpr int kAccelPacketGroups = 4, kAccelStreamSlots = 16;

/// The kernels Accel binds, for one kind of tree (Tris, Spheres), compiled once in
/// accel/kernels.cpp (X = template) and declared everywhere else (X = extern template): every
/// program runs the same machine code, and the register allocation of a walk's loop, on which its
/// speed depends (perf/README.md), no longer varies with the translation unit that builds an
/// Accel.
#define PT_ACCEL_KERNELS(X, T, S)                                                                                                    \
  X Hit closest_hit<T, S, true>(const Bvh&, const Scene&, const Ray&, TraceCounters&);                                               \
  X bool any_hit<T, S, true>(const Bvh&, const Scene&, const Ray&, TraceCounters&);                                                  \
  X void trace_packet<T, S, false, kAccelPacketGroups>(const Bvh&, const Scene&, const Ray*, int, Hit*, uint8_t*, TraceCounters&);   \
  X void trace_packet<T, S, true, kAccelPacketGroups>(const Bvh&, const Scene&, const Ray*, int, Hit*, uint8_t*, TraceCounters&);    \
  X void trace_stream<T, S, false, kAccelStreamSlots>(const Bvh&, const Scene&, const Ray*, size_t, Hit*, uint8_t*, TraceCounters&); \
  X void trace_stream<T, S, true, kAccelStreamSlots>(const Bvh&, const Scene&, const Ray*, size_t, Hit*, uint8_t*, TraceCounters&);  \
  X void trace_single<T, S, false>(const Bvh&, const Scene&, const Ray*, size_t, Hit*, uint8_t*, TraceCounters&);                    \
  X void trace_single<T, S, true>(const Bvh&, const Scene&, const Ray*, size_t, Hit*, uint8_t*, TraceCounters&);                     \
  X void trace_single<T, S, true, false>(const Bvh&, const Scene&, const Ray*, size_t, Hit*, uint8_t*, TraceCounters&);
// clang-format off
#define PT_ACCEL_ALL_KERNELS(X) \
  PT_ACCEL_KERNELS(X, true, false) PT_ACCEL_KERNELS(X, false, true) PT_ACCEL_KERNELS(X, true, true)
// clang-format on
#ifndef PT_ACCEL_KERNELS_HERE
PT_ACCEL_ALL_KERNELS(extern template)
#endif

/// The scene's ray queries with kernels chosen once from what the BVH holds.
class Accel {
 public:
  /// The kernels: compiled for the primitive kinds the tree holds, or always the triangle+sphere
  /// one (--generic-kernels, to measure what specialization saves).
  enum class Kernels { specialized, generic };
  /// How a ray finds its primitives: the tree walk, or every ray against every primitive (--accel
  /// none; brute.hpp).
  enum class Search { tree, brute_force };
  Accel(const Scene& scene, const Bvh& bvh, Kernels kernels = Kernels::specialized, Search search = Search::tree)
      : scene_(&scene), bvh_(&bvh), brute_(search == Search::brute_force) {
    const bool generic = kernels == Kernels::generic;
    if (bvh.leaves_are_packs() && bvh.stats.leaves < bvh.tri_packs().size())
      throw std::logic_error("triangle-only BVH must hold each leaf in one pack");
    // Kernels compiled for the one primitive kind a tree holds; both kinds otherwise (and generic).
    if (!generic && bvh.has_tris && !bvh.has_spheres)
      bind<true, false>();
    else if (!generic && bvh.has_spheres && !bvh.has_tris)
      bind<false, true>();
    else
      bind<true, true>();
    rule_streams_ = bvh.stats.bytes() > kStreamTreeBytes;
    rule_probe_ = bvh.stats.bytes() > kProbeTreeBytes;
  }
  /// Rays per packet: groups of 4 lanes.
  static constexpr int kPacketGroups = kAccelPacketGroups;
  static constexpr int kPacketRays = 4 * kPacketGroups;
  /// Rays in flight per thread in the stream kernels.
  static constexpr int kStreamSlots = kAccelStreamSlots;
  /// How closest_many / occluded_many trace incoherent rays: one at a time (off), as streams (on),
  /// by the tree-size rule (rule, the default: streams when the tree exceeds kStreamTreeBytes), or
  /// tuned: whichever of the two measures faster on the calls at hand (KernelTuner, one per kind of
  /// query; one ray at a time is its default, streams its kernel 1), which makes the code that runs
  /// depend on timing noise. Streams hide memory latency and win where each ray's nodes miss the
  /// caches (large trees, rays in random order: perf/README.md); one ray at a time wins where
  /// consecutive rays share their nodes (a render's tile) or walks are short.
  using StreamMode = pt::StreamMode;  // accel/stream_mode.hpp
  /// The rule: streams for trees over kStreamTreeBytes; on trees over kProbeTreeBytes, for calls
  /// whose rays start far apart (origin_spread at least kIncoherentSpread: rays in random order,
  /// whose nodes miss the caches) and go deep (the probe below); one ray at a time otherwise. The
  /// CS184 meshes' trees (up to 3 MiB) render faster one ray at a time (in open scenes a render's
  /// queued rays start near one another, spread under 0.2; in a Cornell box most are spread further
  /// but still share their nodes), and with 8-wide nodes so do their random-order RAYS.md sets
  /// (spread 0.2-0.4); streams pay where the walks are deep (perf/README.md). A function of the tree
  /// and the rays alone: the same command runs the same code.
  static constexpr size_t kStreamTreeBytes = size_t(4) << 20;
  static constexpr float kIncoherentSpread = 0.2f;
  /// Between kProbeTreeBytes and kStreamTreeBytes, a call spread at least kIncoherentSpread traces
  /// its first kProbeRays one at a time and counts their node visits: walks of kDeepWalk(any) nodes
  /// or more on average (rays in random order going deep into a tree past the L2) take streams for
  /// the rest of the call; shorter walks stay one at a time. Closest-hit streams pay on deeper
  /// walks than a Cornell box's render rays make (spread as far, most ending at a wall), any-hit
  /// streams on deeper ones still; the thresholds' figures are in perf/README.md. Node counts, not
  /// timings: the same rays take the same kernel on every run.
  ///
  /// An any-hit call's probe (kAnyProbeRays, nearest child first) also picks the order of the
  /// rest: when at most half of its rays are occluded, lane order (push_nearest_first's Nearest =
  /// false). Nearest first saves work only on rays that end at an occluder; an unoccluded ray
  /// visits every node its segment overlaps in any order, and there the horizontal minimum only
  /// lengthens each node's dependent chain (perf/README.md measures both orders).
  static constexpr size_t kProbeTreeBytes = size_t(1) << 20;
  static constexpr size_t kProbeRays = 16, kAnyProbeRays = 32;
  static constexpr size_t probe_rays(bool any) { return any ? kAnyProbeRays : kProbeRays; }
  static constexpr uint64_t kDeepWalkClosest = 5, kDeepWalkAny = 8;
  static constexpr uint64_t kDeepWalk(bool any) { return any ? kDeepWalkAny : kDeepWalkClosest; }
  /// n coherent rays (neighbouring camera rays, shadow rays toward one light) in packets of
  /// kPacketRays; the same answers as closest() / occluded() ray by ray.
  void closest_packet(const Ray* r, size_t n, Hit* out, TraceCounters& c) const {
    for (size_t i = 0; i < n; i += kPacketRays)
      closest_packet_(*bvh_, *scene_, r + i, int(std::min<size_t>(kPacketRays, n - i)), out + i, nullptr, c);
  }
  void occluded_packet(const Ray* r, size_t n, uint8_t* out, TraceCounters& c) const {
    for (size_t i = 0; i < n; i += kPacketRays)
      any_packet_(*bvh_, *scene_, r + i, int(std::min<size_t>(kPacketRays, n - i)), nullptr, out + i, c);
  }
  /// n incoherent rays with the kernel of the stream mode: streams (kStreamSlots at a time,
  /// interleaved: trace_stream) or one ray at a time; the same answers as closest() / occluded().
  void closest_many(const Ray* r, size_t n, Hit* out, TraceCounters& c) const {
    trace_incoherent(false, closest_tuner_, closest_single_, closest_stream_, r, n, out, nullptr, c);
  }
  void occluded_many(const Ray* r, size_t n, uint8_t* out, TraceCounters& c) const {
    trace_incoherent(true, any_tuner_, any_single_, any_stream_, r, n, nullptr, out, c);
  }
  StreamMode stream_mode() const { return mode_; }
  void set_stream_mode(StreamMode m) { mode_ = m; }
  /// Whether the rule picks streams for this tree whatever the rays.
  bool rule_streams() const { return rule_streams_; }
  /// How far apart consecutive rays of a call start, over the tree's size: the mean L1 distance
  /// between the origins of up to kSpreadPairs consecutive pairs at the call's start, over the L1
  /// extent of the tree's box. Deterministic in the rays.
  static constexpr size_t kSpreadPairs = 32;
  float origin_spread(const Ray* r, size_t n) const {
    const size_t m = std::min(n, kSpreadPairs + 1);
    if (m < 2) return 0.f;
    float sum = 0.f;
    for (size_t i = 1; i < m; ++i) {
      const Vec3 d = glm::abs(r[i].o - r[i - 1].o);
      sum += d.x + d.y + d.z;
    }
    const Vec3 e = bvh_->bounds.extent();
    const float ext = e.x + e.y + e.z;
    return ext > 0.f ? sum / (float(m - 1) * ext) : 0.f;
  }
  /// The kernels the rule runs a call's rays on: one at a time (loop), one at a time with any-hit
  /// children in lane order (lanes), or streams.
  enum class Kernel { loop, lanes, streams };
  /// The kernel the rule picks for a call of these n closest-hit (any = false) or any-hit rays
  /// (after its probe, for the calls that make one: the rays past the first probe_rays(any)).
  Kernel rule_kernel(const Ray* r, size_t n, bool any) const {
    switch (rule_for(r, n, any)) {
      case Rule::streams: return Kernel::streams;
      case Rule::single: return Kernel::loop;
      case Rule::probe: break;
    }
    Hit h[kProbeRays];
    uint8_t o[kAnyProbeRays];
    TraceCounters c;
    return probe(any, r, h, o, c);
  }
  /// Starts the tuners' measurement afresh.
  void retune() const {
    closest_tuner_.retune();
    any_tuner_.retune();
  }
  /// The kernel closest_many (any = false) or occluded_many uses now: "streams", "loop", by the rule
  /// "rule: streams", "rule: loop", or tuned "tuned: streams", "tuned: loop", "tuning".
  const char* incoherent_kernel(bool any) const {
    switch (mode_) {
      case StreamMode::on: return "streams";
      case StreamMode::off: return "loop";
      case StreamMode::rule:
        return rule_streams_ ? "rule: streams"
               : rule_probe_ ? (any ? "rule: loop, streams for incoherent calls of deep walks, lane order for mostly unoccluded ones"
                                    : "rule: loop, streams for incoherent calls of deep walks")
                             : "rule: loop";
      case StreamMode::tuned: break;
    }
    const auto k = (any ? any_tuner_ : closest_tuner_).choice();
    return !k ? "tuning" : *k == KernelTuner::Candidate::other ? "tuned: streams" : "tuned: loop";
  }
  Hit closest(const Ray& r, TraceCounters& c) const { return closest_(*bvh_, *scene_, r, c); }
  bool occluded(const Ray& r, TraceCounters& c) const { return any_(*bvh_, *scene_, r, c); }
  const char* kernel_name() const {
    if (brute_) return "none: every primitive";
    static_assert(kNodeWidth == 4 || kNodeWidth == 8, "kernel names for widths 4 and 8");
    static constexpr const char* kNames[2][3] = {{"bvh4 tri4+sphere", "bvh4 tri4", "bvh4 sphere"},
                                                 {"bvh8 tri4+sphere", "bvh8 tri4", "bvh8 sphere"}};
    const char* const* names = kNames[kNodeWidth == 8];
    return closest_ == &closest_hit<true, true, true> ? names[0] : bvh_->has_tris ? names[1] : names[2];
  }
  const Scene& scene() const { return *scene_; }
  const Bvh& bvh() const { return *bvh_; }

 private:
  const Scene* scene_;
  const Bvh* bvh_;
  bool brute_ = false;
  StreamMode mode_ = StreamMode::rule;
  bool rule_streams_ = false, rule_probe_ = false;
  /// The rule's choice for a call before any ray is traced: streams, one at a time, or the probe.
  enum class Rule { streams, single, probe };
  Rule rule_for(const Ray* r, size_t n, bool any) const {
    if (rule_streams_) return Rule::streams;
    if (!rule_probe_ || origin_spread(r, n) < kIncoherentSpread) return Rule::single;
    return n > probe_rays(any) ? Rule::probe : Rule::single;
  }
  /// Traces a call's probe rays (its first probe_rays(any); rule_for has checked that the call has
  /// more) one at a time into hits (closest hit) or occ (any hit), counting into c, and picks the
  /// kernel for the rest: streams where the walks go deep (kDeepWalk(any) nodes per ray), else for
  /// any-hit calls lane order where at most half of the rays were occluded.
  Kernel probe(bool any, const Ray* r, Hit* hits, uint8_t* occ, TraceCounters& c) const {
    const size_t m = probe_rays(any);
    const uint64_t before = c.nodes_visited;
    (any ? any_single_ : closest_single_)(*bvh_, *scene_, r, m, any ? nullptr : hits, any ? occ : nullptr, c);
    if (c.nodes_visited - before >= kDeepWalk(any) * m) return Kernel::streams;
    if (!any) return Kernel::loop;
    size_t occluded = 0;
    for (size_t i = 0; i < m; ++i) occluded += occ[i] != 0;
    return 2 * occluded <= m ? Kernel::lanes : Kernel::loop;
  }
  KernelTuner closest_tuner_, any_tuner_;
  Hit (*closest_)(const Bvh&, const Scene&, const Ray&, TraceCounters&) = nullptr;
  bool (*any_)(const Bvh&, const Scene&, const Ray&, TraceCounters&) = nullptr;
  using PacketFn = void (*)(const Bvh&, const Scene&, const Ray*, int, Hit*, uint8_t*, TraceCounters&);
  PacketFn closest_packet_ = nullptr, any_packet_ = nullptr;
  using StreamFn = void (*)(const Bvh&, const Scene&, const Ray*, size_t, Hit*, uint8_t*, TraceCounters&);
  StreamFn closest_stream_ = nullptr, any_stream_ = nullptr, closest_single_ = nullptr, any_single_ = nullptr;
  StreamFn any_lanes_ = nullptr;  ///< any hit one ray at a time, children in lane order
  template <class F>
  void trace_incoherent(bool any, const KernelTuner& tuner, F single, F stream, const Ray* r, size_t n, Hit* hits, uint8_t* occ,
                        TraceCounters& c) const {
    if (mode_ == StreamMode::rule) {
      const Rule rule = rule_for(r, n, any);
      if (rule != Rule::probe) {
        (rule == Rule::streams ? stream : single)(*bvh_, *scene_, r, n, hits, occ, c);
        return;
      }
      // The probe's rays are the call's first: their answers and work count as the call's.
      const size_t m = probe_rays(any);
      const Kernel k = probe(any, r, hits, occ, c);
      const F rest = k == Kernel::streams ? stream : k == Kernel::lanes ? any_lanes_ : single;
      rest(*bvh_, *scene_, r + m, n - m, hits ? hits + m : nullptr, occ ? occ + m : nullptr, c);
      return;
    }
    if (mode_ != StreamMode::tuned) {
      (mode_ == StreamMode::on ? stream : single)(*bvh_, *scene_, r, n, hits, occ, c);
      return;
    }
    KernelTuner::Phase phase;
    const KernelTuner::Candidate k = tuner.pick(phase);  // base: one ray at a time; other: streams
    const auto t0 = std::chrono::steady_clock::now();
    (k == KernelTuner::Candidate::other ? stream : single)(*bvh_, *scene_, r, n, hits, occ, c);
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
    tuner.report(k, phase, n, uint64_t(std::max<int64_t>(0, ns)));
  }
  template <bool Tris, bool Spheres>
  void bind() {
    if (brute_) {
      closest_ = &brute_closest<Tris, Spheres>;
      any_ = &brute_any<Tris, Spheres>;
      closest_packet_ = &brute_packet<Tris, Spheres, false>;
      any_packet_ = &brute_packet<Tris, Spheres, true>;
      closest_stream_ = closest_single_ = &brute_many<Tris, Spheres, false>;
      any_stream_ = any_single_ = any_lanes_ = &brute_many<Tris, Spheres, true>;
      return;
    }
    closest_ = &closest_hit<Tris, Spheres, true>;
    any_ = &any_hit<Tris, Spheres, true>;
    closest_packet_ = &trace_packet<Tris, Spheres, false, kPacketGroups>;
    any_packet_ = &trace_packet<Tris, Spheres, true, kPacketGroups>;
    closest_stream_ = &trace_stream<Tris, Spheres, false, kStreamSlots>;
    any_stream_ = &trace_stream<Tris, Spheres, true, kStreamSlots>;
    closest_single_ = &trace_single<Tris, Spheres, false>;
    any_single_ = &trace_single<Tris, Spheres, true>;
    any_lanes_ = &trace_single<Tris, Spheres, true, false>;
  }
};

}  // namespace pt
