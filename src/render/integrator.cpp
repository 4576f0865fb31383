#include "render/integrator.hpp"

#include "core/error.hpp"
#include "core/log.hpp"
#include "render/debug_modes.hpp"
#include "render/vertex_rules.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <type_traits>

namespace pt {

namespace {
constexpr int kTileSize = 16;
constexpr size_t kPathsPerPass = 4096;  // a tile's queues stay in L2
/// The incoherent-ray kernels closest_many / occluded_many use, for the log.
std::string incoherent_kernels(const Accel& a) {
  const std::string closest = a.incoherent_kernel(false), any = a.incoherent_kernel(true);
  return closest == any ? closest : "closest " + closest + ", any " + any;
}

}  // namespace

Renderer::Renderer(const Scene& scene, const RenderSettings& settings)
    : res_(scene, settings), scene_(scene), settings_(res_.settings()), ctx_(res_.context()), accel_(&res_.accel()) {
  stats_.collect_seconds = res_.collect_seconds();
  stats_.build_seconds = res_.build_seconds();
  const Bvh& bvh = res_.bvh();
  stats_.bvh = bvh.stats;
  const size_t cam_only = res_.camera_only_triangles();
  const size_t nprims = scene.primitive_count() - cam_only;
  log_line("Collecting primitives... Done! (%.4f sec)", stats_.collect_seconds);
  log_line("Building BVH from %zu primitives... Done! (%.4f sec)", nprims, stats_.build_seconds);
  log_line(
      "BVH%d: %zu nodes, %zu leaves, depth %d, %.2f primitives per leaf (max %d), SAH cost %.2f, %.1f bytes per primitive, "
      "%zu spatial-split references",
      kNodeWidth, bvh.stats.nodes, bvh.stats.leaves, bvh.stats.depth, bvh.stats.avg_leaf_prims, bvh.stats.max_leaf_prims,
      bvh.stats.sah_cost, nprims ? double(bvh.stats.bytes()) / double(nprims) : 0.0, bvh.stats.split_refs);

  std::string k;
  if (settings_.mode == RenderMode::Normals)
    k = "normals: generate, intersect (" + std::string(accel_->kernel_name()) + ")";
  else if (settings_.mode == RenderMode::BvhCost)
    k = "bvh-cost: generate, intersect (" + std::string(accel_->kernel_name()) + ", counting)";
  else if (settings_.mode == RenderMode::BvhBoxes)
    k = "bvh-boxes: generate, intersect (" + std::string(accel_->kernel_name()) + "), box edges";
  else {
    k = settings_.wavefront ? "wavefront: generate" : "per-path loop: camera ray";
    k += ", intersect (" + std::string(accel_->kernel_name()) + (settings_.wavefront && settings_.packets ? ", camera-ray packets" : "") +
         (settings_.wavefront ? ", incoherent rays: " + incoherent_kernels(*accel_) : "") + (cam_only ? " + camera-only emitters" : "") +
         ")";
    // The shade stage's batches: one per BSDF kind the scene has, in the batch's order.
    k += ", shade (batches:";
    for (MaterialKind kind : {MaterialKind::Diffuse, MaterialKind::Microfacet, MaterialKind::Mirror, MaterialKind::Glass,
                              MaterialKind::Refraction, MaterialKind::Emission}) {
      bool used = false;
      for (const ShadingMaterial& m : ctx_.materials) used = used || m.kind == kind;
      if (used) k += std::string(" ") + material_kind_name(kind);
    }
    k += ")";
    if (!ctx_.direct_enabled || settings_.max_depth == 0)
      k += ", no shadow stage";
    else
      k += settings_.hemisphere                              ? ", shadow (hemisphere probes, closest-hit)"
           : settings_.wavefront && settings_.shadow_packets ? ", shadow (light samples, any-hit, camera-hit packets)"
                                                             : ", shadow (light samples, any-hit)";
    if (settings_.max_depth <= 1)
      k += ", no bounce loop";
    else {
      k += ", roulette (";
      k += settings_.rr == RouletteMode::Off ? "off" : settings_.rr == RouletteMode::Fixed ? "fixed" : "throughput";
      k += ")";
    }
    k += ", accumulate";
    if (settings_.adaptive)
      k += ", adaptive";
    else if (!settings_.generic_kernels && !settings_.pixel_variance)
      k += " (no adaptive moments)";
  }
  stats_.kernels = k;
}

std::vector<Tile> Renderer::tiles() const {
  int x0 = 0, y0 = 0, x1 = settings_.width, y1 = settings_.height;
  if (settings_.has_cell) {
    x0 = std::clamp(settings_.cell_x, 0, settings_.width);
    y0 = std::clamp(settings_.cell_y, 0, settings_.height);
    x1 = std::clamp(settings_.cell_x + settings_.cell_w, x0, settings_.width);
    y1 = std::clamp(settings_.cell_y + settings_.cell_h, y0, settings_.height);
  }
  return make_tiles(x0, y0, x1, y1, kTileSize);
}

void Renderer::render_tile_adaptive(const Tile& t, uint32_t s0, uint32_t s1, Film& film, std::vector<uint8_t>& done, TraceCounters& c,
                                    WavefrontQueues& q) const {
  std::vector<uint32_t>& pixels = q.pixels;
  tile_pixels(
      t, [&](uint32_t p) { return !done[p]; }, pixels);
  const uint32_t batch = uint32_t(std::max(1, settings_.batch));
  uint32_t begin = s0;
  while (begin < s1 && !pixels.empty()) {
    // Chunks end on batch boundaries, where the convergence test runs.
    const uint32_t pass = std::min(batch - begin % batch, s1 - begin);
    {
      StageTimer tm(c, TraceCounters::kGenerate);
      generate_stage(ctx_, pixels, begin, pass, q.paths, q.rays);
    }
    trace_paths(film, c, q);
    begin += pass;
    if (begin % batch == 0 || begin == uint32_t(settings_.spp)) {
      StageTimer tm(c, TraceCounters::kAdaptive);
      // The stage compacts the list in order; what it drops is done.
      std::vector<uint32_t>& before = q.pixels_before;
      before.assign(pixels.begin(), pixels.end());
      adaptive_stage(film, settings_, pixels);
      size_t k = 0;
      for (uint32_t p : before) {
        if (k < pixels.size() && pixels[k] == p)
          ++k;
        else
          done[p] = 1;
      }
    }
  }
}

void Renderer::trace_paths(Film& film, TraceCounters& c, WavefrontQueues& q) const {
  PathQueue& paths = q.paths;
  RayQueue& rays = q.rays;
  RayQueue& next = q.next;
  HitQueue& hits = q.hits;
  ShadowQueue& shadows = q.shadows;
  bool camera = true;
  while (!rays.empty()) {
    hits.clear();
    hits.reserve_slots(rays.size());
    next.clear();
    shadows.clear();
    // Each chunk is intersected one chunk ahead of its shading, so that the memory its hits'
    // triangles are read from arrives while the next chunk is traced.
    const size_t n = rays.size();
    auto chunk = [&](size_t i0) { return std::min(kRayChunk, n - i0); };
    {
      StageTimer tm(c, TraceCounters::kIntersect);
      intersect_chunk(ctx_, rays, 0, chunk(0), hits, camera, c);
    }
    for (size_t i0 = 0; i0 < n; i0 += kRayChunk) {
      if (i0 + kRayChunk < n) {
        StageTimer tm(c, TraceCounters::kIntersect);
        intersect_chunk(ctx_, rays, i0 + kRayChunk, chunk(i0 + kRayChunk), hits, camera, c);
      }
      StageTimer tm(c, TraceCounters::kShade);
      shade_chunk(ctx_, rays, hits, paths, i0, chunk(i0), next, shadows);
    }
    if (!shadows.empty()) {
      StageTimer tm(c, TraceCounters::kShadow);
      shadow_stage(ctx_, shadows, paths, c, camera);
    }
    if (!next.empty()) {
      StageTimer tm(c, TraceCounters::kRoulette);
      roulette_stage(ctx_, next, paths);
    }
    std::swap(rays, next);
    camera = false;
  }
  StageTimer tm(c, TraceCounters::kAccumulate);
  accumulate_stage(paths, film, c);
}

void Renderer::render_tile_targets(const Tile& t, const std::vector<uint32_t>& target, std::vector<uint32_t>& taken, Film& film,
                                   TraceCounters& c, WavefrontQueues& q) const {
  std::vector<uint32_t>& pixels = q.pixels;
  tile_pixels(
      t, [&](uint32_t p) { return taken[p] < target[p]; }, pixels);
  while (!pixels.empty()) {
    // About kPathsPerPass paths per pass, the same share for each pixel that still has samples to take.
    const uint32_t share = uint32_t(std::max<size_t>(1, kPathsPerPass / pixels.size()));
    q.first.resize(pixels.size());
    q.count.resize(pixels.size());
    for (size_t k = 0; k < pixels.size(); ++k) {
      const uint32_t p = pixels[k];
      q.first[k] = taken[p];
      q.count[k] = std::min(share, target[p] - taken[p]);
      taken[p] += q.count[k];
    }
    {
      StageTimer tm(c, TraceCounters::kGenerate);
      generate_stage(ctx_, pixels, q.first, q.count, q.paths, q.rays);
    }
    trace_paths(film, c, q);
    size_t kept = 0;
    for (uint32_t p : pixels)
      if (taken[p] < target[p]) pixels[kept++] = p;
    pixels.resize(kept);
  }
}

void Renderer::render_tile_path(const Tile& t, uint32_t s0, uint32_t s1, Film& film, std::vector<uint8_t>& done, TraceCounters& c,
                                const std::vector<uint32_t>* target, std::vector<uint32_t>* taken) const {
  // One path at a time through the wavefront's shade stage: a batch of one.
  PathQueue one;
  RayQueue ray, next;
  HitQueue hit;
  ShadowQueue shadows;
  one.reserve_slots(1);
  const uint32_t batch = uint32_t(std::max(1, settings_.batch));
  for (int y = t.y0; y < t.y1; ++y) {
    for (int x = t.x0; x < t.x1; ++x) {
      const uint32_t pixel = uint32_t(y) * uint32_t(settings_.width) + uint32_t(x);
      if (done[pixel]) continue;
      const uint32_t first = taken ? (*taken)[pixel] : s0, last = target ? (*target)[pixel] : s1;
      if (taken) (*taken)[pixel] = std::max(first, last);
      for (uint32_t s = first; s < last; ++s) {
        one.clear();
        one.start(pixel, s);
        ray.clear();
        ray.push(camera_ray(ctx_, pixel, s), 0);
        bool camera = true;
        while (true) {
          const Hit h = trace_closest(ctx_, ray.ray(0), camera, c);
          hit.clear();
          const size_t k = hit.grow_one();
          hit.t[k] = h.t;
          hit.prim[k] = h.prim;
          hit.b1[k] = h.b1;
          hit.b2[k] = h.b2;
          hit.material[k] = ctx_.material_of(h.prim);
          shade_stage(ctx_, ray, hit, one, next, shadows);
          for (size_t i = 0; i < shadows.size(); ++i) {
            ++c.shadow_rays;
            const Vec3 add = trace_shadow_entry(ctx_, shadows.ray(i), shadows.contrib(i), c);
            if (any_positive(add)) one.add_radiance(0, add);
          }
          if (!next.empty()) roulette_stage(ctx_, next, one);
          if (next.empty()) break;
          std::swap(ray, next);
          camera = false;
        }
        accumulate_sample(film, pixel, one.radiance(0), c);
        // -a: the adaptive stage's test, at the same batch boundaries.
        if (settings_.adaptive && ((s + 1) % batch == 0 || s + 1 == uint32_t(settings_.spp)) && pixel_finished(film, pixel, settings_)) {
          done[pixel] = 1;
          break;
        }
      }
    }
  }
}

RenderOutput Renderer::render(const ProgressFn& progress, const PassFn& on_pass, RenderControl* control) {
  RenderOutput out;
  out.stats = stats_;
  const int W = settings_.width, H = settings_.height;
  out.image = RgbImage(W, H);
  const std::vector<Tile> tl = tiles();
  ThreadCounters tc;
  std::atomic<size_t> done{0};
  // Rays so far for the progress line: each thread adds its tile's count once per tile (no atomics
  // in the hot loop).
  std::atomic<uint64_t> rays_so_far{0};
  auto tile_rays = [&](TraceCounters& c, uint64_t before) { rays_so_far += c.rays() - before; };
  auto t0 = std::chrono::steady_clock::now();
  if (settings_.mode != RenderMode::Path) {
    std::vector<float> cost(size_t(W) * size_t(H), 0.f);
    BoxOverlay boxes;
    if (settings_.mode == RenderMode::BvhBoxes) {
      boxes = boxes_at_depth(res_.bvh(), settings_.bvh_level);
      log_line("BVH boxes: %zu nodes at depth %d (the tree's are at depths 0 to %d)", boxes.boxes.size(), settings_.bvh_level,
               res_.bvh().stats.depth - 1);
      if (boxes.boxes.empty()) warn("--bvh-level " + std::to_string(settings_.bvh_level) + ": the tree has no nodes that deep");
    }
    std::atomic<bool> skipped{false};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tl.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
      TraceCounters& c = tc.local();
      for (size_t i = r.begin(); i != r.end(); ++i) {
        if (control && control->stop && control->stop->load()) {  // a stop request: no new tile
          skipped = true;
          continue;
        }
        const uint64_t before = c.rays();
        debug_tile(ctx_, tl[i], out.image, cost, c, settings_.mode == RenderMode::BvhBoxes ? &boxes : nullptr);
        tile_rays(c, before);
        size_t d = ++done;
        if (progress) progress(d, tl.size(), rays_so_far.load());
      }
    });
    if (control) control->stopped = skipped.load();
    if (settings_.mode == RenderMode::BvhCost) bvh_cost_map(cost, out.image);
    out.stats.counters = merge(tc);
    out.stats.rank_mrays = {0.0};
  } else {
    render_path(out, tl, tc, t0, rays_so_far, progress, on_pass, control);
    out.stats.counters = base_counters_;
  }
  out.stats.render_seconds = seconds_since(t0);
  out.stats.incoherent = settings_.wavefront && settings_.mode == RenderMode::Path ? incoherent_kernels(*accel_) : "loop";
  return out;
}

}  // namespace pt
