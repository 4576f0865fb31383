#pragma once
// The wavefront stages (DESIGN.md, data flow 3). Each is a function of its input queues and a
// read-only context: no hidden state, so each can be unit-tested alone.
#include "accel/accel.hpp"
#include "core/counters.hpp"
#include "render/bsdf.hpp"
#include "render/film.hpp"
#include "render/guiding.hpp"
#include "render/lights.hpp"
#include "render/queues.hpp"
#include "render/settings.hpp"
#include "scene/camera.hpp"

#include <algorithm>
#include <cstddef>
#include <mutex>
#include <vector>

namespace pt {

/// A render's queries on the scene's tree, call by call (TreeQueries::record): bench_render
/// replays them on the kernels alone and on Embree, which separates traversal from the rest of
/// the render on the render's own rays. Benchmarks only: recording takes a lock per call and
/// keeps every ray.
struct RayLog {
  /// closest_packet, closest_many (and closest, one ray per call), occluded_packet, occluded_many
  /// (and occluded).
  enum class Query : uint8_t { ClosestPacket, ClosestMany, OccludedPacket, OccludedMany };
  struct Call {
    Query query;
    size_t first, count;  ///< rays[first, first + count)
  };
  std::vector<Ray> rays;
  std::vector<Call> calls;
  void add(Query q, const Ray* r, size_t n) {
    std::lock_guard<std::mutex> lock(mutex_);
    calls.push_back(Call{q, rays.size(), n});
    rays.insert(rays.end(), r, r + n);
  }

 private:
  std::mutex mutex_;
};

/// The stages' queries on the scene's tree: the Accel's, each call first recorded into a RayLog
/// while a benchmark asks (Renderer::record_rays). A decorator over the Accel, so that the
/// Accel's query path holds no recording branch; the stages pay one null test per call.
class TreeQueries {
 public:
  TreeQueries() = default;
  explicit TreeQueries(const Accel* accel) : accel_(accel) {}
  /// Records every call from now on into log (null: stops).
  void record(RayLog* log) { log_ = log; }
  const Accel& accel() const { return *accel_; }
  Hit closest(const Ray& r, TraceCounters& c) const {
    note(RayLog::Query::ClosestMany, &r, 1);
    return accel_->closest(r, c);
  }
  bool occluded(const Ray& r, TraceCounters& c) const {
    note(RayLog::Query::OccludedMany, &r, 1);
    return accel_->occluded(r, c);
  }
  void closest_packet(const Ray* r, size_t n, Hit* out, TraceCounters& c) const {
    call(RayLog::Query::ClosestPacket, &Accel::closest_packet, r, n, out, c);
  }
  void occluded_packet(const Ray* r, size_t n, uint8_t* out, TraceCounters& c) const {
    call(RayLog::Query::OccludedPacket, &Accel::occluded_packet, r, n, out, c);
  }
  void closest_many(const Ray* r, size_t n, Hit* out, TraceCounters& c) const {
    call(RayLog::Query::ClosestMany, &Accel::closest_many, r, n, out, c);
  }
  void occluded_many(const Ray* r, size_t n, uint8_t* out, TraceCounters& c) const {
    call(RayLog::Query::OccludedMany, &Accel::occluded_many, r, n, out, c);
  }

 private:
  void note(RayLog::Query q, const Ray* r, size_t n) const {
    if (log_) log_->add(q, r, n);
  }
  /// A call of n rays: noted, then the Accel's query.
  template <class Out>
  void call(RayLog::Query q, void (Accel::*query)(const Ray*, size_t, Out*, TraceCounters&) const, const Ray* r, size_t n, Out* out,
            TraceCounters& c) const {
    note(q, r, n);
    (accel_->*query)(r, n, out, c);
  }
  const Accel* accel_ = nullptr;
  RayLog* log_ = nullptr;
};

/// Light sample k of a vertex (the shade stage draws its numbers at kSlotLightBase + 3k): its
/// unit in LightSet::units and which of the unit's samples it is.
struct LightPair {
  uint32_t unit = 0;
  int index = 0;
};

/// A triangle's vertex indices and material in 16 bytes, four to a cache line. With the shading
/// vertices (each vertex's position, and its normal where the mesh has them, as one run of floats)
/// the shade stage reads a hit's triangle from one line and three runs, where the scene's SoA
/// arrays take three index, nine position and nine normal loads from up to 21 lines.
struct alignas(16) TriangleIndex {
  uint32_t v[3];
  uint32_t material;
};

/// Read-only state shared by the stages of one render.
struct StageContext {
  const Scene* scene = nullptr;
  std::vector<TriangleIndex> tri_index;  ///< per scene triangle
  std::vector<float> shading_vertices;   ///< per scene vertex: x, y, z, then nx, ny, nz where the mesh has normals
  TreeQueries tree;                      ///< everything secondary rays can hit
  const Accel* camera_only = nullptr;    ///< camera-only emitters (CS184 light quads); may be null
  const LightSet* lights = nullptr;
  const Camera* camera = nullptr;
  const RenderSettings* settings = nullptr;
  std::vector<ShadingMaterial> materials;
  std::vector<LightPair> light_pairs;  ///< a vertex's next-event samples, unit by unit
  int probe_count = 1;                 ///< -H: hemisphere samples per shading point
  bool direct_enabled = true;          ///< false when nothing can be light-sampled
  bool any_emissive = false;           ///< some material emits (the shade stage then lists its emitters)
  GuideTargets guide;                  ///< the spheres diffuse bounces aim at (--guide-specular)
  /// Floats per vertex of shading_vertices: 6 with vertex normals, else 3.
  uint32_t vertex_floats() const { return scene->tris.has_normals() ? 6 : 3; }
  /// The material of the primitive a ray hit (0 for a miss: its albedo is read, never used).
  uint32_t material_of(uint32_t prim) const {
    if (prim == kNoHit) return 0;
    const PrimId id{prim};
    return id.is_sphere() ? scene->spheres.material[id.index()] : tri_index[prim].material;
  }
};

/// The rules that decide which bounce's light is recorded (-m, -o, --min-depth): bounce 0 is the
/// emission a camera ray sees, bounce 1 direct light, and so on.
inline bool bounce_recorded(const RenderSettings& s, int bounce) {
  return s.accumulate_bounces ? (bounce >= s.min_depth && bounce <= s.max_depth) : bounce == s.max_depth;
}

/// Sample-stream slots of one bounce (PixelSampler::get1/get2(bounce, slot); a 2D pair uses slot and slot + 1).
enum RandSlot : uint32_t {
  kSlotPixelX = 0,
  kSlotPixelY,
  kSlotLensU,
  kSlotLensV,
  kSlotBsdf0,
  kSlotBsdf1,
  kSlotBsdf2,
  kSlotRoulette,
  kSlotLightBase
};

/// The ray that looks for camera-only emitters in front of camera ray r's closest hit h, and the
/// merge of what it finds (add_camera_only_hit, and trace_closest_camera_packet's packets).
inline Ray camera_only_ray(const Ray& r, const Hit& h) {
  Ray r2 = r;
  r2.tmax = h.valid() ? h.t : r.tmax;
  return r2;
}
inline void merge_camera_only_hit(const Hit& h2, Hit& h) {
  if (h2.valid() && closer(h2.t, h2.prim, h)) h = h2;
}

/// A camera ray also sees the camera-only emitters in front of its closest hit h.
inline void add_camera_only_hit(const StageContext& ctx, const Ray& r, Hit& h, TraceCounters& c) {
  if (!ctx.camera_only) return;
  merge_camera_only_hit(ctx.camera_only->closest(camera_only_ray(r, h), c), h);
}

/// Closest hit of one ray; camera rays also see the camera-only emitters. Counts the ray.
inline Hit trace_closest(const StageContext& ctx, const Ray& r, bool camera_ray, TraceCounters& c) {
  Hit h = ctx.tree.closest(r, c);
  if (camera_ray) add_camera_only_hit(ctx, r, h, c);
  if (camera_ray)
    ++c.camera_rays;
  else
    ++c.bounce_rays;
  return h;
}

/// Rays per chunk in every stage: the generate and shade stages' SoA batches, and what the intersect
/// and shadow stages hand to a kernel at once (packets split a chunk into Accel::kPacketRays,
/// streams keep Accel::kStreamSlots of it in flight). 512 renders 3-5% faster than 256 on the
/// Cornell boxes, 1024 no faster than 512, 128 6-9% slower (perf/README.md, shade stage).
inline constexpr size_t kRayChunk = 512;

/// Rays [i, i + m) of a SoA queue (RayQueue, ShadowQueue) as Ray structs (tmin 0): four at a time
/// by 4x4 transposes, (ox, oy, oz, dx) into each ray's first 16 bytes and (dy, dz, tmin, tmax) into
/// its last 16; the same values as Queue::ray.
template <class Queue>
void gather_rays(const Queue& q, size_t i, size_t m, Ray* __restrict out) {
  static_assert(sizeof(Ray) == 32 && offsetof(Ray, d) == 12 && offsetof(Ray, tmin) == 24 && offsetof(Ray, tmax) == 28,
                "Ray is the 8 floats o, d, tmin, tmax");
  size_t j = 0;
  for (; j + 4 <= m; j += 4) {
    const size_t k = i + j;
    vfloat4 a = vfloat4::load_unaligned(q.ox.data() + k), b = vfloat4::load_unaligned(q.oy.data() + k),
            c = vfloat4::load_unaligned(q.oz.data() + k), d = vfloat4::load_unaligned(q.dx.data() + k);
    vfloat4 e = vfloat4::load_unaligned(q.dy.data() + k), f = vfloat4::load_unaligned(q.dz.data() + k), g(0.f),
            h = vfloat4::load_unaligned(q.tmax.data() + k);
    transpose4(a, b, c, d);
    transpose4(e, f, g, h);
    float* o = reinterpret_cast<float*>(out + j);
    a.store_unaligned(o);
    e.store_unaligned(o + 4);
    b.store_unaligned(o + 8);
    f.store_unaligned(o + 12);
    c.store_unaligned(o + 16);
    g.store_unaligned(o + 20);
    d.store_unaligned(o + 24);
    h.store_unaligned(o + 28);
  }
  for (; j < m; ++j) out[j] = q.ray(i + j);
}

/// Calls f(first, count, rays) for the queue's rays in consecutive chunks of at most kRayChunk
/// (gathered from the SoA queue).
template <class Queue, class F>
void for_each_ray_chunk(const Queue& q, F&& f) {
  constexpr size_t P = kRayChunk;
  Ray r[P];
  const size_t n = q.size();
  for (size_t i = 0; i < n; i += P) {
    const size_t m = std::min(P, n - i);
    gather_rays(q, i, m, r);
    f(i, m, r);
  }
}

/// Closest hits of n camera rays at once (a coherent packet: Accel::closest_packet), the same
/// answers as trace_closest ray by ray. Counts the rays.
inline void trace_closest_camera_packet(const StageContext& ctx, const Ray* r, size_t n, Hit* h, TraceCounters& c) {
  ctx.tree.closest_packet(r, n, h, c);
  if (ctx.camera_only) {
    // The camera-only emitters in front of each hit, as packets too (add_camera_only_hit's answers).
    constexpr size_t P = Accel::kPacketRays;
    Ray r2[P];
    Hit h2[P];
    for (size_t i = 0; i < n; i += P) {
      const size_t k = std::min(P, n - i);
      for (size_t j = 0; j < k; ++j) r2[j] = camera_only_ray(r[i + j], h[i + j]);
      ctx.camera_only->closest_packet(r2, k, h2, c);
      for (size_t j = 0; j < k; ++j) merge_camera_only_hit(h2[j], h[i + j]);
    }
  }
  c.camera_rays += n;
}

/// generate: one camera ray per (pixel, sample) with a uniform sub-pixel offset (and a thin lens
/// when -b > 0). Paths are laid out pixel-major, samples in order.
void generate_stage(const StageContext& ctx, const std::vector<uint32_t>& pixels, uint32_t sample_begin, uint32_t sample_count,
                    PathQueue& paths, RayQueue& rays);
/// generate with a sample range per pixel: samples [first[k], first[k] + count[k]) of pixels[k]
/// (--allocate error), laid out the same way.
void generate_stage(const StageContext& ctx, const std::vector<uint32_t>& pixels, const std::vector<uint32_t>& first,
                    const std::vector<uint32_t>& count, PathQueue& paths, RayQueue& rays);

/// intersect: closest hit of every queued ray. camera_rays selects the counter and adds the
/// camera-only emitters.
void intersect_stage(const StageContext& ctx, const RayQueue& rays, HitQueue& hits, bool camera_rays, TraceCounters& c);
/// The chunk [i0, i0 + m) of intersect_stage (m <= kRayChunk): hits rows [i0, i0 + m), which
/// must have room.
void intersect_chunk(const StageContext& ctx, const RayQueue& rays, size_t i0, size_t m, HitQueue& hits, bool camera_rays,
                     TraceCounters& c);

/// shade: emission, next-event (shadow queue) and the BSDF-sampled continuation (next queue).
void shade_stage(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths, RayQueue& next,
                 ShadowQueue& shadows);
/// The chunk [i0, i0 + m) of shade_stage (m <= kRayChunk), appending to next and shadows.
void shade_chunk(const StageContext& ctx, const RayQueue& rays, const HitQueue& hits, PathQueue& paths, size_t i0, size_t m, RayQueue& next,
                 ShadowQueue& shadows);

/// shadow: any-hit for light samples (adds the contribution when unoccluded); with -H, closest
/// hit for hemisphere probes (adds the contribution times the emitter's radiance).
/// coherent: the light samples of camera-ray hits (traced as packets with --packets camera+shadow).
void shadow_stage(const StageContext& ctx, const ShadowQueue& shadows, PathQueue& paths, TraceCounters& c, bool coherent = false);

/// roulette: terminate continuation rays (unbiased: survivors' throughput / survival probability)
/// and compact the queue in place, keeping survivors in order.
void roulette_stage(const StageContext& ctx, RayQueue& next, PathQueue& paths);

/// Whether a finished path's radiance goes into its pixel: a non-finite sample is dropped and
/// counted, never written (accumulate_sample and accumulate_stage).
inline bool sample_accepted(const Vec3& L, TraceCounters& c) {
  if (all_finite(L)) return true;
  ++c.nonfinite_samples;
  return false;
}

/// One finished path's radiance into its pixel, if sample_accepted (the per-path loop).
inline void accumulate_sample(Film& film, uint32_t pixel, const Vec3& L, TraceCounters& c) {
  if (sample_accepted(L, c)) film.add(pixel, L);
}

/// Pixel p takes no more samples: it has -s of them, or (-a) it passed the convergence test
/// (adaptive_stage and the per-path loop).
inline bool pixel_finished(const Film& film, uint32_t p, const RenderSettings& s) {
  return film.n[p] >= uint32_t(s.spp) || (s.adaptive && film.converged(p, s.tolerance));
}

/// accumulate: add each finished path's radiance to its pixel, paths in queue (= sample) order.
void accumulate_stage(const PathQueue& paths, Film& film, TraceCounters& c);

/// adaptive: keep the pixels that have not finished (pixel_finished).
void adaptive_stage(const Film& film, const RenderSettings& s, std::vector<uint32_t>& pixels);

/// --allocate error: no pixel takes more than this many times the round's mean budget.
inline constexpr uint32_t kAllocateMaxFactor = 16;
/// --allocate error: the uniform pilot's samples per pixel (at most -s); the rounds after it double
/// the mean budget.
inline constexpr uint32_t kAllocatePilot = 8;

/// allocate_samples' floor: weights sqrt(e + kAllocateShrink * mean e).
inline constexpr float kAllocateShrink = 1.f / 64.f;
/// allocate_samples' targets are multiples of this: a pixel's Owen-scrambled Sobol points are
/// best stratified at multiples of a power of two (docs/convergence.md).
inline constexpr uint32_t kAllocateQuantum = 8;

/// allocate (--allocate error): per-pixel sample targets for `budget` samples in all over the
/// active pixels. n_i proportional to sqrt(e_i) minimises sum_i e_i / n_i (the expected relMSE,
/// e_i = Film::relative_variance) for a fixed sum of n_i (a Lagrange multiplier; the classic
/// optimal allocation of stratified sampling, Neyman 1934); e_i is averaged over a 3x3 window, no
/// weight falls below sqrt(kAllocateShrink) of the root mean e, targets are multiples of
/// kAllocateQuantum, none below taken[p] or above max_spp (unless taken already is).
/// Deterministic: the same film, the same targets, whatever the thread count.
void allocate_samples(const Film& film, const std::vector<uint8_t>& active, const std::vector<uint32_t>& taken, uint64_t budget,
                      uint32_t max_spp, std::vector<uint32_t>& target);

}  // namespace pt
