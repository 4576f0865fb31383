#pragma once
// The render driver: builds what the scene needs, then runs the wavefront stage loop per tile of
// pixels (TBB parallel_for), or the per-path baseline, or a debug mode.
#include "accel/bvh.hpp"
#include "accel/accel.hpp"
#include "core/image.hpp"
#include "render/checkpoint.hpp"
#include "render/cluster.hpp"
#include "render/film.hpp"
#include "render/schedule.hpp"
#include "render/stage_resources.hpp"
#include "render/stages.hpp"

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>

namespace pt {

struct RenderStats {
  TraceCounters counters;
  double collect_seconds = 0, build_seconds = 0, render_seconds = 0;
  BuildStats bvh;
  uint64_t samples = 0;
  std::string kernels;             ///< the stages and kernels chosen, for the log
  std::string incoherent;          ///< the incoherent-ray kernel that ran (the tuned choice at the end, with --streams tuned)
  std::vector<double> rank_mrays;  ///< million rays per second of each rank (one entry without MPI)
};

struct RenderOutput {
  RgbImage image;
  RgbImage rate;  ///< sample rate per pixel (adaptive), as colours
  bool has_rate = false;
  Film film;
  RenderStats stats;
};

/// Called after each finished tile: (work done, work total, rays traced so far).
using ProgressFn = std::function<void(size_t, size_t, uint64_t)>;

/// What a progressive pass reached.
struct PassReport {
  double seconds = 0;  ///< since the render started
  uint32_t spp = 0;    ///< samples per pixel so far (the maximum, with -a)
  uint64_t rays = 0;
  double converged = 0;  ///< fraction of pixels finished early by adaptive sampling
};
/// Called after each progressive pass with the image so far; return false to stop there.
using PassFn = std::function<bool(const PassReport&, const RgbImage&)>;

/// What a render is told beyond its settings: the ranks it shares the work with, a stop request,
/// checkpoints to take and a state to resume from.
struct RenderControl {
  Cluster* cluster = nullptr;               ///< null: this process alone
  const std::atomic<bool>* stop = nullptr;  ///< once set (SIGINT, SIGTERM), no tile is started
  double checkpoint_every = 60;             ///< seconds between checkpoints (at pass ends)
  /// Called on rank 0 with the state to write: at pass ends every checkpoint_every seconds, when
  /// a stop request ended the render, and once the render is done (unless the last one holds it
  /// all already). Unset: no checkpoints. It must not throw: a failed write is the caller's to
  /// report, and the render goes on.
  std::function<void(const RenderState&)> checkpoint;
  const RenderState* resume = nullptr;  ///< continue from this state
  RenderKey key;                        ///< stored in every state
  bool stopped = false;                 ///< out: a stop request ended the render early
  /// Progressive passes (with on_pass) last at most about this long; 0: kMaxPassSeconds. The
  /// live viewer shows a frame at each pass's end.
  double max_pass_seconds = 0;
};

/// One thread's queues, reused from tile to tile (no allocation or page faults in the loop).
struct WavefrontQueues {
  PathQueue paths;
  RayQueue rays, next;
  HitQueue hits;
  ShadowQueue shadows;
  std::vector<uint32_t> pixels, pixels_before, first, count;
};

class Renderer {
 public:
  Renderer(const Scene& scene, const RenderSettings& settings);
  /// Renders every sample in one sweep, or, with on_pass, in passes of 1, 2, 4, ... samples per
  /// pixel (each at most about kMaxPassSeconds; --time caps them too) calling on_pass after each. Both give the
  /// same image for the same samples: each pixel adds its samples in sample order either way.
  /// With --allocate error the passes are rounds of a mean budget (uniform up to the pilot,
  /// allocate_samples after it); without on_pass the rounds double from the pilot to -s.
  /// control: ranks, stop requests, checkpoints, resume (RenderControl); null for one process.
  RenderOutput render(const ProgressFn& progress = {}, const PassFn& on_pass = {}, RenderControl* control = nullptr);
  const StageContext& context() const { return ctx_; }
  /// Records the next renders' queries on the scene's tree into log (null: stops); see RayLog.
  void record_rays(RayLog* log) { res_.record_rays(log); }
  const Camera& camera() const { return res_.camera(); }
  const Bvh& bvh() const { return res_.bvh(); }
  const RenderStats& build_stats() const { return stats_; }
  const StageResources& resources() const { return res_; }

  using Tile = pt::Tile;
  /// The tiles of the image (of -p's cell).
  std::vector<Tile> tiles() const;
  /// -a: samples [s0, s1) of the tile's pixels that are not done, in chunks that end on the
  /// batch boundaries where the convergence test runs; marks pixels done when it stops them.
  void render_tile_adaptive(const Tile& t, uint32_t s0, uint32_t s1, Film& film, std::vector<uint8_t>& done, TraceCounters& c,
                            WavefrontQueues& q) const;
  /// Every other mode (uniform and --allocate error): samples [taken[p], target[p]) of each of the
  /// tile's pixels p, about kPathsPerPass paths per pass; advances taken.
  void render_tile_targets(const Tile& t, const std::vector<uint32_t>& target, std::vector<uint32_t>& taken, Film& film, TraceCounters& c,
                           WavefrontQueues& q) const;
  /// The per-path loop: samples [s0, s1) of each pixel (-a), or with target and taken given, samples
  /// [taken[p], target[p]) (advancing taken).
  void render_tile_path(const Tile& t, uint32_t s0, uint32_t s1, Film& film, std::vector<uint8_t>& done, TraceCounters& c,
                        const std::vector<uint32_t>* target = nullptr, std::vector<uint32_t>* taken = nullptr) const;

 private:
  /// The tile's pixels (row-major image indices) for which keep(p) holds, in row order.
  template <class Keep>
  void tile_pixels(const Tile& t, Keep keep, std::vector<uint32_t>& out) const {
    out.clear();
    for (int y = t.y0; y < t.y1; ++y)
      for (int x = t.x0; x < t.x1; ++x) {
        const uint32_t p = uint32_t(y) * uint32_t(settings_.width) + uint32_t(x);
        if (keep(p)) out.push_back(p);
      }
  }
  /// The stage loop over the generated paths in q (intersect, shade, shadow, roulette until no ray
  /// is left), then accumulate.
  void trace_paths(Film& film, TraceCounters& c, WavefrontQueues& q) const;
  /// render()'s path-tracing modes: the passes of the schedule, each pass's tiles handed out by
  /// the cluster, the film merged at its end, checkpoints between passes.
  void render_path(RenderOutput& out, const std::vector<Tile>& tl, ThreadCounters& tc, std::chrono::steady_clock::time_point t0,
                   std::atomic<uint64_t>& rays_so_far, const ProgressFn& progress, const PassFn& on_pass, RenderControl* control);

  StageResources res_;
  const Scene& scene_;
  const RenderSettings& settings_;
  const StageContext& ctx_;
  const Accel* accel_;
  RenderStats stats_;
  TraceCounters base_counters_;  ///< render_path: the counters of the whole render (all ranks, runs before a resume)
};

}  // namespace pt
