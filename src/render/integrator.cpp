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
  log_line("BVH%d: %zu nodes, %zu leaves, depth %d, %.2f primitives per leaf (max %d), SAH cost %.2f, %.1f bytes per primitive, "
           "%zu spatial-split references",
           kNodeWidth, bvh.stats.nodes, bvh.stats.leaves, bvh.stats.depth, bvh.stats.avg_leaf_prims, bvh.stats.max_leaf_prims,
           bvh.stats.sah_cost, nprims ? double(bvh.stats.bytes()) / double(nprims) : 0.0, bvh.stats.split_refs);

  std::string k;
  if (settings_.mode == RenderMode::Normals) k = "normals: generate, intersect (" + std::string(accel_->kernel_name()) + ")";
  else if (settings_.mode == RenderMode::BvhCost) k = "bvh-cost: generate, intersect (" + std::string(accel_->kernel_name()) + ", counting)";
  else if (settings_.mode == RenderMode::BvhBoxes) k = "bvh-boxes: generate, intersect (" + std::string(accel_->kernel_name()) + "), box edges";
  else {
    k = settings_.wavefront ? "wavefront: generate" : "per-path loop: camera ray";
    k += ", intersect (" + std::string(accel_->kernel_name()) + (settings_.wavefront && settings_.packets ? ", camera-ray packets" : "") +
         (settings_.wavefront ? ", incoherent rays: " + incoherent_kernels(*accel_) : "") +
         (cam_only ? " + camera-only emitters" : "") + ")";
    // The shade stage's batches: one per BSDF kind the scene has, in the batch's order.
    k += ", shade (batches:";
    for (MaterialKind kind : {MaterialKind::Diffuse, MaterialKind::Microfacet, MaterialKind::Mirror, MaterialKind::Glass,
                              MaterialKind::Refraction, MaterialKind::Emission}) {
      bool used = false;
      for (const ShadingMaterial& m : ctx_.materials) used = used || m.kind == kind;
      if (used) k += std::string(" ") + material_kind_name(kind);
    }
    k += ")";
    if (!ctx_.direct_enabled || settings_.max_depth == 0) k += ", no shadow stage";
    else
      k += settings_.hemisphere ? ", shadow (hemisphere probes, closest-hit)"
           : settings_.wavefront && settings_.shadow_packets ? ", shadow (light samples, any-hit, camera-hit packets)"
                                                             : ", shadow (light samples, any-hit)";
    if (settings_.max_depth <= 1) k += ", no bounce loop";
    else {
      k += ", roulette (";
      k += settings_.rr == RouletteMode::Off ? "off" : settings_.rr == RouletteMode::Fixed ? "fixed" : "throughput";
      k += ")";
    }
    k += ", accumulate";
    if (settings_.adaptive) k += ", adaptive";
    else if (!settings_.generic_kernels && !settings_.pixel_variance) k += " (no adaptive moments)";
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

void Renderer::render_tile_adaptive(const Tile& t, uint32_t s0, uint32_t s1, Film& film, std::vector<uint8_t>& done,
                                    TraceCounters& c, WavefrontQueues& q) const {
  std::vector<uint32_t>& pixels = q.pixels;
  tile_pixels(t, [&](uint32_t p) { return !done[p]; }, pixels);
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
        if (k < pixels.size() && pixels[k] == p) ++k;
        else done[p] = 1;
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
    {
      StageTimer tm(c, TraceCounters::kIntersect);
      intersect_stage(ctx_, rays, hits, camera, c);
    }
    {
      StageTimer tm(c, TraceCounters::kShade);
      shade_stage(ctx_, rays, hits, paths, next, shadows);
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

void Renderer::render_tile_targets(const Tile& t, const std::vector<uint32_t>& target, std::vector<uint32_t>& taken,
                                   Film& film, TraceCounters& c, WavefrontQueues& q) const {
  std::vector<uint32_t>& pixels = q.pixels;
  tile_pixels(t, [&](uint32_t p) { return taken[p] < target[p]; }, pixels);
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

void Renderer::render_tile_path(const Tile& t, uint32_t s0, uint32_t s1, Film& film, std::vector<uint8_t>& done,
                                TraceCounters& c, const std::vector<uint32_t>* target, std::vector<uint32_t>* taken) const {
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
          shade_stage(ctx_, ray, hit, one, next, shadows);
          for (size_t i = 0; i < shadows.size(); ++i) {
            ++c.shadow_rays;
            const Vec3 add = trace_shadow_entry(ctx_, shadows.ray(i), shadows.contrib(i), c);
            if (any_positive(add)) one.add_radiance(0, add);
          }
          if (next.empty() || !roulette_survives(ctx_, 0, one)) break;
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

namespace {
/// TraceCounters as a vector of its fields (for a reduction over ranks) and back.
std::vector<uint64_t> counter_fields(const TraceCounters& c) {
  std::vector<uint64_t> v;
  TraceCounters::for_each(c, [&](uint64_t x) { v.push_back(x); });
  return v;
}
TraceCounters counters_from(const std::vector<uint64_t>& v) {
  TraceCounters c;
  size_t k = 0;
  TraceCounters::for_each(c, [&](uint64_t& x) { x = v[k++]; });
  return c;
}

/// The merge of one per-pixel array after a pass: the values of the pixels this rank rendered
/// (owned), zero elsewhere, summed over ranks; pixels rendered by some rank (now) take the sum,
/// the others keep their value (the same on every rank).
template <class T>
void merge_pixels(Cluster& cl, std::vector<T>& a, const std::vector<uint8_t>& owned, const std::vector<uint8_t>& now) {
  if (a.empty()) return;
  std::vector<T> buf(a.size(), T(0));
  for (size_t p = 0; p < a.size(); ++p)
    if (owned[p]) buf[p] = a[p];
  if constexpr (std::is_same_v<T, uint8_t>) cl.max(buf);
  else cl.sum(buf);
  for (size_t p = 0; p < a.size(); ++p)
    if (now[p]) a[p] = buf[p];
}
}  // namespace

void Renderer::render_path(RenderOutput& out, const std::vector<Tile>& tl, ThreadCounters& tc,
                           std::chrono::steady_clock::time_point t0, std::atomic<uint64_t>& rays_so_far, const ProgressFn& progress,
                           const PassFn& on_pass, RenderControl* control) {
  const int W = settings_.width, H = settings_.height;
  LocalCluster local;
  Cluster& cl = control && control->cluster ? *control->cluster : local;
  // Rank 0 writes the checkpoints, so its --checkpoint decides the collective steps they take
  // (the ranks' command lines may differ in it: it does not change the image).
  std::vector<uint64_t> ck_flag{control && control->checkpoint ? 1u : 0u};
  cl.broadcast(ck_flag);
  const bool checkpointing = ck_flag[0] != 0;
  const bool allocate = settings_.allocate_error;
  // The render's state, what a checkpoint holds and a resume restores: the locals below are its
  // fields, so each of the two is one copy of it.
  RenderState work;
  Film& film = work.film;
  std::vector<uint8_t>& done = work.done;  // -a: pixels that stopped
  std::vector<uint32_t>&taken = work.taken, &target = work.target;
  film = Film(W, H, settings_.adaptive || settings_.pixel_variance || settings_.generic_kernels, allocate);
  done.assign(film.pixels(), 0);
  tbb::enumerable_thread_specific<WavefrontQueues> queues;
  const uint32_t spp = uint32_t(settings_.spp);
  // Samples taken and wanted per pixel (every mode but -a, whose batches stop pixels instead);
  // the pixels of the tiles (-p) are the active ones, and with --allocate error share the budget.
  const bool ranges = !settings_.adaptive;
  std::vector<uint8_t> active;
  uint64_t active_pixels = 0;
  if (ranges) {
    taken.assign(film.pixels(), 0);
    target.assign(film.pixels(), 0);
    active.assign(film.pixels(), 0);
    for (const Tile& t : tl)
      for (int y = t.y0; y < t.y1; ++y)
        for (int x = t.x0; x < t.x1; ++x) active[size_t(y) * size_t(W) + size_t(x)] = 1;
    for (uint8_t a : active) active_pixels += a;
  }
  // Passes: a checkpointed render without --reference cuts its samples into passes of at most its
  // checkpoint interval (pass ends are where checkpoints are taken). No cut changes the image:
  // each pixel adds its samples in sample order, -a tests at the same batch boundaries, and a round
  // of --allocate error is placed at its start.
  const bool progressive = bool(on_pass) || checkpointing;
  const double pass_cap = on_pass ? (control && control->max_pass_seconds > 0 ? control->max_pass_seconds : kMaxPassSeconds)
                                  : std::max(1.0, control && control->checkpoint_every > 0 ? control->checkpoint_every : 60.0);
  SampleSchedule schedule(spp, allocate, progressive, settings_.time_budget, pass_cap);
  // --allocate error: a round's samples are placed at its start (allocate_samples); a pass that
  // ends inside a round takes the same share of every pixel's samples of it, so a round's image
  // does not depend on how it was split into passes.
  uint32_t &round_begin = work.round_begin, &round_last = work.round_last;  // the round in progress, [round_begin, round_last)
  std::vector<uint32_t>&round_from = work.round_from, &round_to = work.round_to;
  std::vector<uint8_t>& tile_done = work.tile_done;  // of the pass in progress
  tile_done.assign(tl.size(), 0);
  bool resume_pass = false;
  uint32_t s0 = 0, s1 = 0;
  double seconds_before = 0;
  base_counters_ = TraceCounters{};
  if (control && control->resume) {
    const RenderState& st = *control->resume;
    work = st;
    resume_pass = st.in_pass && st.tile_done.size() == tl.size();
    if (!resume_pass) tile_done.assign(tl.size(), 0);
    else s0 = st.pass_s0, s1 = st.pass_s1;
    schedule.resume_at(st.schedule_end);
    base_counters_ = st.counters;
    seconds_before = st.seconds;
  }
  // Progress without on_pass: tiles done over all rounds.
  size_t progress_base = 0, progress_total = schedule.sweep_passes() * tl.size();
  std::atomic<size_t> done_tiles{0};
  // Tiles a rank takes at a time: 4 per thread, fewer when there are not 8 takes per rank in a
  // pass (many ranks, small images), down to one.
  const size_t chunk = std::max<size_t>(1, std::min(size_t(std::max(1, tbb::this_task_arena::max_concurrency())) * 4,
                                                    tl.size() / (8 * size_t(std::max(1, cl.size())))));
  // Samples [s0, s1) of every pixel; with --allocate error, a mean budget of s1 samples per pixel.
  // Tiles of tile_done are skipped; false when a stop request ended the pass before every tile.
  auto sweep = [&](uint32_t a0, uint32_t a1, bool targets_set) {
    if (ranges && !targets_set && (!allocate || a1 <= schedule.pilot())) {
      for (size_t p = 0; p < active.size(); ++p) target[p] = active[p] ? std::max(taken[p], a1) : 0;
    } else if (allocate && !targets_set) {
      if (a0 >= round_last) {  // a new round
        StageTimer tm(tc.local(), TraceCounters::kAdaptive);
        round_begin = a0;
        round_last = schedule.round_end(a0);
        round_from = taken;
        const uint32_t most = uint32_t(std::min<uint64_t>(uint64_t(round_last) * kAllocateMaxFactor, uint64_t(1) << 31));
        allocate_samples(film, active, taken, uint64_t(round_last) * active_pixels, most, round_to);
      }
      const uint64_t den = round_last - round_begin, num = std::min<uint64_t>(a1 - round_begin, den);
      for (size_t p = 0; p < active.size(); ++p) target[p] = round_from[p] + uint32_t(uint64_t(round_to[p] - round_from[p]) * num / den);
    }
    std::vector<uint8_t> mine(tl.size(), 0);
    done_tiles = 0;
    cl.begin_pass(tl.size());
    std::atomic<bool> stop_seen{false};
    auto stop_requested = [&]() {
      if (control && control->stop && control->stop->load()) stop_seen = true;
      return stop_seen.load();
    };
    // One process: one loop over every tile (TBB balances it). Ranks: chunks of tiles taken from
    // the shared counter as the rank gets through them.
    const bool one = cl.size() == 1;
    while (true) {
      if (stop_requested()) break;
      size_t first = 0;
      const size_t n = one ? (first = 0, tl.size()) : cl.grab(chunk, first);
      if (n == 0) break;
      tbb::parallel_for(tbb::blocked_range<size_t>(first, first + n, 1), [&](const tbb::blocked_range<size_t>& r) {
        TraceCounters& c = tc.local();
        WavefrontQueues& q = queues.local();
        for (size_t i = r.begin(); i != r.end(); ++i) {
          if (tile_done[i] || stop_requested()) continue;
          const uint64_t before = c.rays();
          if (ranges && settings_.wavefront) render_tile_targets(tl[i], target, taken, film, c, q);
          else if (ranges) render_tile_path(tl[i], a0, a1, film, done, c, &target, &taken);
          else if (settings_.wavefront) render_tile_adaptive(tl[i], a0, a1, film, done, c, q);
          else render_tile_path(tl[i], a0, a1, film, done, c);
          rays_so_far += c.rays() - before;
          mine[i] = 1;
          size_t d = ++done_tiles;
          if (progress && !progressive) progress(progress_base + d, progress_total, rays_so_far.load());
        }
      });
      if (one) break;
    }
    progress_base += tl.size();
    if (cl.size() > 1) {
      // Pixels this rank rendered, and pixels some rank rendered.
      std::vector<uint8_t> now = mine;
      cl.max(now);
      std::vector<uint8_t> owned(film.pixels(), 0), any(film.pixels(), 0);
      for (size_t i = 0; i < tl.size(); ++i) {
        if (!now[i]) continue;
        for (int y = tl[i].y0; y < tl[i].y1; ++y)
          for (int x = tl[i].x0; x < tl[i].x1; ++x) {
            const size_t p = size_t(y) * size_t(W) + size_t(x);
            any[p] = 1;
            owned[p] = mine[i];
          }
      }
      for (auto* v : film.sums()) merge_pixels(cl, *v, owned, any);  // an empty (unkept) sum merges nothing
      merge_pixels(cl, film.n, owned, any);
      merge_pixels(cl, taken, owned, any);
      merge_pixels(cl, done, owned, any);
      mine = now;
    }
    for (size_t i = 0; i < tl.size(); ++i) tile_done[i] |= mine[i];
    std::vector<uint8_t> stop{uint8_t(stop_seen.load())};
    cl.max(stop);
    bool all = true;
    for (uint8_t d : tile_done) all = all && d;
    return all || !stop[0];
  };
  auto mean_image = [&](RgbImage& img) {
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) img.at(x, y) = film.mean(uint32_t(y) * uint32_t(W) + uint32_t(x));
  };
  auto counters_now = [&]() {
    std::vector<uint64_t> v = counter_fields(merge(tc));
    cl.sum(v);
    TraceCounters c = counters_from(v);
    c += base_counters_;
    return c;
  };
  auto last_checkpoint = std::chrono::steady_clock::now();
  // Rank 0 writes the state; in_pass: the pass [a0, a1) stopped with tile_done's tiles done.
  auto take_checkpoint = [&](bool in_pass, uint32_t a0, uint32_t a1) {
    const TraceCounters c = counters_now();  // collective
    if (cl.rank() != 0 || !control->checkpoint) return;
    RenderState st = work;
    st.key = control->key;
    st.schedule_end = schedule.end();
    st.in_pass = in_pass;
    st.pass_s0 = a0;
    st.pass_s1 = a1;
    if (!in_pass) st.tile_done.clear();
    st.counters = c;
    st.seconds = seconds_before + seconds_since(t0);
    control->checkpoint(st);
    last_checkpoint = std::chrono::steady_clock::now();
  };
  bool checkpoint_current = false;  // the last checkpoint holds every pass done
  // Seconds a sample per pixel takes, for cutting the next pass to the time left. Resumed: the
  // rate of the work the state holds, so that the first pass does not double the samples
  // whatever --time has left.
  double per_sample = control && control->resume && control->resume->schedule_end > 0
                          ? control->resume->seconds / double(control->resume->schedule_end)
                          : 0.0;
  bool stopped = false;
  while (true) {
    bool targets_set = false;
    if (resume_pass) {
      resume_pass = false;
      targets_set = true;  // the stopped pass's targets are in the state
    } else {
      // Rank 0 decides the pass (its clock alone rules --time and the pass lengths).
      std::vector<uint64_t> d(3, 0);
      if (cl.rank() == 0) d[0] = schedule.next(per_sample, seconds_before + seconds_since(t0), s0, s1) ? 1 : 0;
      d[1] = s0;
      d[2] = s1;
      cl.broadcast(d);
      if (!d[0]) break;
      s0 = uint32_t(d[1]);
      s1 = uint32_t(d[2]);
      if (cl.rank() != 0) schedule.resume_at(s1);
      std::fill(tile_done.begin(), tile_done.end(), uint8_t(0));
    }
    const auto tp = std::chrono::steady_clock::now();
    const bool complete = sweep(s0, s1, targets_set);
    checkpoint_current = false;
    per_sample = seconds_since(tp) / double(std::max<uint32_t>(1, s1 - s0));
    if (!complete) {
      if (checkpointing) take_checkpoint(true, s0, s1);
      stopped = true;
      break;
    }
    std::vector<uint64_t> due{0};
    if (cl.rank() == 0) due[0] = checkpointing && seconds_since(last_checkpoint) >= (control->checkpoint_every > 0 ? control->checkpoint_every : 60.0);
    cl.broadcast(due);
    if (due[0]) take_checkpoint(false, s0, s1);
    checkpoint_current = due[0] != 0;
    if (!on_pass) {
      if (progress && progressive) progress(size_t(s1), size_t(spp), rays_so_far.load());
      continue;
    }
    mean_image(out.image);
    PassReport rep;
    rep.seconds = seconds_since(t0);
    rep.spp = s1;
    rep.rays = merge(tc).rays();
    size_t nd = 0;
    for (uint8_t d : done) nd += d;
    rep.converged = settings_.adaptive ? double(nd) / double(done.size()) : 0.0;
    if (progress) progress(size_t(s1), size_t(spp), rays_so_far.load());
    std::vector<uint64_t> go{on_pass(rep, out.image) ? 1u : 0u};
    cl.broadcast(go);
    if (!go[0]) break;
    if (settings_.adaptive && nd == done.size()) break;
  }
  // A finished render's last checkpoint holds all of it: if the outputs cannot be written (a full
  // disk), --resume of it writes them without rendering again.
  if (checkpointing && !stopped && !checkpoint_current) take_checkpoint(false, s0, s1);
  if (control) control->stopped = stopped;
  mean_image(out.image);
  for (uint32_t k : film.n) out.stats.samples += k;
  if (settings_.adaptive || allocate) {
    // -a: samples over -s; --allocate error: over the most any pixel took.
    uint32_t most = 1;
    if (allocate)
      for (uint32_t k : film.n) most = std::max(most, k);
    const float scale = 1.f / float(allocate ? most : uint32_t(settings_.spp));
    out.has_rate = true;
    out.rate = RgbImage(W, H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) out.rate.at(x, y) = rate_colour(float(film.n[size_t(y) * size_t(W) + size_t(x)]) * scale);
  }
  out.film = std::move(film);
  // The counters: of every rank, and of the runs before a resume.
  const double mine_rays = double(merge(tc).rays()), mine_seconds = seconds_since(t0);
  out.stats.rank_mrays = cl.gather(mine_seconds > 0 ? mine_rays / mine_seconds / 1e6 : 0.0);
  base_counters_ = counters_now();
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
