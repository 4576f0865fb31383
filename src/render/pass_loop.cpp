// render()'s path-tracing modes (Renderer::render_path): the passes of the sample schedule, each
// pass's tiles handed out by the cluster and rendered by the wavefront or the per-path loop, the
// ranks' films merged at its end, checkpoints between passes, and the final image and counters.
#include "render/integrator.hpp"

#include "render/schedule.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <type_traits>

namespace pt {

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
  if constexpr (std::is_same_v<T, uint8_t>)
    cl.max(buf);
  else
    cl.sum(buf);
  for (size_t p = 0; p < a.size(); ++p)
    if (now[p]) a[p] = buf[p];
}

/// One render_path call: its state and its steps.
class PassLoop {
 public:
  PassLoop(const Renderer& renderer, RenderOutput& out, const std::vector<Tile>& tl, ThreadCounters& tc,
           std::chrono::steady_clock::time_point t0, std::atomic<uint64_t>& rays_so_far, const ProgressFn& progress, const PassFn& on_pass,
           RenderControl* control)
      : r_(renderer),
        s_(renderer.resources().settings()),
        out_(out),
        tl_(tl),
        tc_(tc),
        t0_(t0),
        rays_so_far_(rays_so_far),
        progress_(progress),
        on_pass_(on_pass),
        control_(control),
        cl_(control && control->cluster ? *control->cluster : local_),
        checkpointing_(checkpoint_flag()),
        allocate_(s_.allocate_error),
        ranges_(!s_.adaptive),
        progressive_(bool(on_pass) || checkpointing_),
        schedule_(uint32_t(s_.spp), allocate_, progressive_, s_.time_budget, pass_cap()) {
    set_up();
  }

  /// The passes until the schedule ends, a stop request ends one, or on_pass says stop; returns
  /// the counters of the whole render (all ranks, and the runs before a resume).
  TraceCounters run() {
    while (true) {
      bool targets_set = false;
      if (resume_pass_) {
        resume_pass_ = false;
        targets_set = true;  // the stopped pass's targets are in the state
      } else if (!next_pass()) {
        break;
      }
      const auto tp = std::chrono::steady_clock::now();
      const bool complete = sweep(s0_, s1_, targets_set);
      checkpoint_current_ = false;
      per_sample_ = seconds_since(tp) / double(std::max<uint32_t>(1, s1_ - s0_));
      if (!complete) {
        if (checkpointing_) take_checkpoint(true, s0_, s1_);
        stopped_ = true;
        break;
      }
      checkpoint_if_due();
      if (!on_pass_) {
        if (progress_ && progressive_) progress_(size_t(s1_), size_t(s_.spp), rays_so_far_.load());
        continue;
      }
      if (!report_pass()) break;
    }
    return finish();
  }

 private:
  const Renderer& r_;
  const RenderSettings& s_;
  RenderOutput& out_;
  const std::vector<Tile>& tl_;
  ThreadCounters& tc_;
  const std::chrono::steady_clock::time_point t0_;
  std::atomic<uint64_t>& rays_so_far_;
  const ProgressFn& progress_;
  const PassFn& on_pass_;
  RenderControl* control_;
  LocalCluster local_;
  Cluster& cl_;
  const bool checkpointing_, allocate_;
  /// Samples taken and wanted per pixel (every mode but -a, whose batches stop pixels instead).
  const bool ranges_;
  /// Passes: a checkpointed render without --reference cuts its samples into passes of at most
  /// its checkpoint interval (pass ends are where checkpoints are taken). No cut changes the
  /// image: each pixel adds its samples in sample order, -a tests at the same batch boundaries,
  /// and a round of --allocate error is placed at its start.
  const bool progressive_;
  SampleSchedule schedule_;
  /// The render's state, what a checkpoint holds and a resume restores.
  RenderState work_;
  tbb::enumerable_thread_specific<WavefrontQueues> queues_;
  /// The pixels of the tiles (-p): the active ones, which with --allocate error share the budget.
  std::vector<uint8_t> active_;
  uint64_t active_pixels_ = 0;
  bool resume_pass_ = false;
  uint32_t s0_ = 0, s1_ = 0;  ///< the pass in progress
  double seconds_before_ = 0;
  TraceCounters base_;  ///< the counters of the runs before a resume
  /// Progress without on_pass: tiles done over all rounds.
  size_t progress_base_ = 0, progress_total_ = 0;
  std::atomic<size_t> done_tiles_{0};
  size_t chunk_ = 1;
  std::chrono::steady_clock::time_point last_checkpoint_ = std::chrono::steady_clock::now();
  bool checkpoint_current_ = false;  ///< the last checkpoint holds every pass done
  double per_sample_ = 0;            ///< seconds a sample per pixel takes, for --time
  bool stopped_ = false;

  /// Rank 0 writes the checkpoints, so its --checkpoint decides the collective steps they take
  /// (the ranks' command lines may differ in it: it does not change the image).
  bool checkpoint_flag() {
    std::vector<uint64_t> flag{control_ && control_->checkpoint ? 1u : 0u};
    cl_.broadcast(flag);
    return flag[0] != 0;
  }
  double pass_cap() const {
    if (on_pass_) return control_ && control_->max_pass_seconds > 0 ? control_->max_pass_seconds : kMaxPassSeconds;
    return std::max(1.0, control_ && control_->checkpoint_every > 0 ? control_->checkpoint_every : 60.0);
  }

  /// The film and the per-pixel state, or the resumed state; the progress totals; the chunk of
  /// tiles a rank takes at a time.
  void set_up() {
    const int W = s_.width, H = s_.height;
    work_.film = Film(W, H, s_.adaptive || s_.pixel_variance || s_.generic_kernels, allocate_);
    const size_t pixels = work_.film.pixels();
    work_.done.assign(pixels, 0);
    if (ranges_) {
      work_.taken.assign(pixels, 0);
      work_.target.assign(pixels, 0);
      active_.assign(pixels, 0);
      for (const Tile& t : tl_)
        for (int y = t.y0; y < t.y1; ++y)
          for (int x = t.x0; x < t.x1; ++x) active_[size_t(y) * size_t(W) + size_t(x)] = 1;
      for (uint8_t a : active_) active_pixels_ += a;
    }
    work_.tile_done.assign(tl_.size(), 0);
    if (control_ && control_->resume) {
      const RenderState& st = *control_->resume;
      work_ = st;
      resume_pass_ = st.in_pass && st.tile_done.size() == tl_.size();
      if (!resume_pass_)
        work_.tile_done.assign(tl_.size(), 0);
      else
        s0_ = st.pass_s0, s1_ = st.pass_s1;
      schedule_.resume_at(st.schedule_end);
      base_ = st.counters;
      seconds_before_ = st.seconds;
      // The rate of the work the state holds, so that the first pass does not double the samples
      // whatever --time has left.
      if (st.schedule_end > 0) per_sample_ = st.seconds / double(st.schedule_end);
    }
    progress_total_ = schedule_.sweep_passes() * tl_.size();
    // 4 tiles per thread, fewer when there are not 8 takes per rank in a pass (many ranks, small
    // images), down to one.
    chunk_ = std::max<size_t>(
        1, std::min(size_t(std::max(1, tbb::this_task_arena::max_concurrency())) * 4, tl_.size() / (8 * size_t(std::max(1, cl_.size())))));
  }

  /// The next pass [s0, s1), decided by rank 0 (its clock alone rules --time and the pass
  /// lengths); false when the schedule has ended.
  bool next_pass() {
    std::vector<uint64_t> d(3, 0);
    if (cl_.rank() == 0) d[0] = schedule_.next(per_sample_, seconds_before_ + seconds_since(t0_), s0_, s1_) ? 1 : 0;
    d[1] = s0_;
    d[2] = s1_;
    cl_.broadcast(d);
    if (!d[0]) return false;
    s0_ = uint32_t(d[1]);
    s1_ = uint32_t(d[2]);
    if (cl_.rank() != 0) schedule_.resume_at(s1_);
    std::fill(work_.tile_done.begin(), work_.tile_done.end(), uint8_t(0));
    return true;
  }

  /// Each pixel's target for the pass [a0, a1): a1 samples, or with --allocate error its share of
  /// the round's placement (allocate_samples at the round's start; a pass that ends inside a round
  /// takes the same share of every pixel's samples of it, so a round's image does not depend on
  /// how it was split into passes).
  void set_targets(uint32_t a0, uint32_t a1) {
    std::vector<uint32_t>&taken = work_.taken, &target = work_.target;
    if (!allocate_ || a1 <= schedule_.pilot()) {
      for (size_t p = 0; p < active_.size(); ++p) target[p] = active_[p] ? std::max(taken[p], a1) : 0;
      return;
    }
    if (a0 >= work_.round_last) {  // a new round
      StageTimer tm(tc_.local(), TraceCounters::kAdaptive);
      work_.round_begin = a0;
      work_.round_last = schedule_.round_end(a0);
      work_.round_from = taken;
      const uint32_t most = uint32_t(std::min<uint64_t>(uint64_t(work_.round_last) * kAllocateMaxFactor, uint64_t(1) << 31));
      allocate_samples(work_.film, active_, taken, uint64_t(work_.round_last) * active_pixels_, most, work_.round_to);
    }
    const uint64_t den = work_.round_last - work_.round_begin, num = std::min<uint64_t>(a1 - work_.round_begin, den);
    for (size_t p = 0; p < active_.size(); ++p)
      target[p] = work_.round_from[p] + uint32_t(uint64_t(work_.round_to[p] - work_.round_from[p]) * num / den);
  }

  /// Samples [a0, a1) of every pixel (with --allocate error, a mean budget of a1 samples per
  /// pixel); tiles of tile_done are skipped. False when a stop request ended the pass before every
  /// tile.
  bool sweep(uint32_t a0, uint32_t a1, bool targets_set) {
    if (ranges_ && !targets_set) set_targets(a0, a1);
    std::vector<uint8_t> mine(tl_.size(), 0);
    std::atomic<bool> stop_seen{false};
    render_tiles(a0, a1, mine, stop_seen);
    progress_base_ += tl_.size();
    if (cl_.size() > 1) merge_ranks(mine);
    for (size_t i = 0; i < tl_.size(); ++i) work_.tile_done[i] |= mine[i];
    std::vector<uint8_t> stop{uint8_t(stop_seen.load())};
    cl_.max(stop);
    bool all = true;
    for (uint8_t d : work_.tile_done) all = all && d;
    return all || !stop[0];
  }

  /// This rank's tiles of the pass: one process, one loop over every tile (TBB balances it);
  /// ranks, chunks of tiles taken from the shared counter as the rank gets through them. Marks
  /// the tiles rendered in mine.
  void render_tiles(uint32_t a0, uint32_t a1, std::vector<uint8_t>& mine, std::atomic<bool>& stop_seen) {
    done_tiles_ = 0;
    cl_.begin_pass(tl_.size());
    auto stop_requested = [&]() {
      if (control_ && control_->stop && control_->stop->load()) stop_seen = true;
      return stop_seen.load();
    };
    const bool one = cl_.size() == 1;
    while (!stop_requested()) {
      size_t first = 0;
      const size_t n = one ? tl_.size() : cl_.grab(chunk_, first);
      if (n == 0) break;
      tbb::parallel_for(tbb::blocked_range<size_t>(first, first + n, 1), [&](const tbb::blocked_range<size_t>& range) {
        TraceCounters& c = tc_.local();
        WavefrontQueues& q = queues_.local();
        for (size_t i = range.begin(); i != range.end(); ++i) {
          if (work_.tile_done[i] || stop_requested()) continue;
          const uint64_t before = c.rays();
          render_tile(tl_[i], a0, a1, c, q);
          rays_so_far_ += c.rays() - before;
          mine[i] = 1;
          const size_t d = ++done_tiles_;
          if (progress_ && !progressive_) progress_(progress_base_ + d, progress_total_, rays_so_far_.load());
        }
      });
      if (one) break;
    }
  }
  void render_tile(const Tile& t, uint32_t a0, uint32_t a1, TraceCounters& c, WavefrontQueues& q) {
    if (ranges_ && s_.wavefront)
      r_.render_tile_targets(t, work_.target, work_.taken, work_.film, c, q);
    else if (ranges_)
      r_.render_tile_path(t, a0, a1, work_.film, work_.done, c, &work_.target, &work_.taken);
    else if (s_.wavefront)
      r_.render_tile_adaptive(t, a0, a1, work_.film, work_.done, c, q);
    else
      r_.render_tile_path(t, a0, a1, work_.film, work_.done, c);
  }

  /// After a pass on several ranks: the film and per-pixel state of every pixel some rank
  /// rendered, summed over the ranks that rendered it; mine becomes the tiles any rank rendered.
  void merge_ranks(std::vector<uint8_t>& mine) {
    std::vector<uint8_t> now = mine;
    cl_.max(now);
    Film& film = work_.film;
    std::vector<uint8_t> owned(film.pixels(), 0), any(film.pixels(), 0);
    for (size_t i = 0; i < tl_.size(); ++i) {
      if (!now[i]) continue;
      for (int y = tl_[i].y0; y < tl_[i].y1; ++y)
        for (int x = tl_[i].x0; x < tl_[i].x1; ++x) {
          const size_t p = size_t(y) * size_t(s_.width) + size_t(x);
          any[p] = 1;
          owned[p] = mine[i];
        }
    }
    for (auto* v : film.sums()) merge_pixels(cl_, *v, owned, any);  // an empty (unkept) sum merges nothing
    merge_pixels(cl_, film.n, owned, any);
    merge_pixels(cl_, work_.taken, owned, any);
    merge_pixels(cl_, work_.done, owned, any);
    mine = now;
  }

  void mean_image(RgbImage& img) const {
    for (int y = 0; y < s_.height; ++y)
      for (int x = 0; x < s_.width; ++x) img.at(x, y) = work_.film.mean(uint32_t(y) * uint32_t(s_.width) + uint32_t(x));
  }
  /// The counters of every rank so far (collective), with the runs before a resume.
  TraceCounters counters_now() {
    std::vector<uint64_t> v = counter_fields(merge(tc_));
    cl_.sum(v);
    TraceCounters c = counters_from(v);
    c += base_;
    return c;
  }

  /// Rank 0 writes the state; in_pass: the pass [a0, a1) stopped with tile_done's tiles done.
  void take_checkpoint(bool in_pass, uint32_t a0, uint32_t a1) {
    const TraceCounters c = counters_now();  // collective
    if (cl_.rank() != 0 || !control_->checkpoint) return;
    RenderState st = work_;
    st.key = control_->key;
    st.schedule_end = schedule_.end();
    st.in_pass = in_pass;
    st.pass_s0 = a0;
    st.pass_s1 = a1;
    if (!in_pass) st.tile_done.clear();
    st.counters = c;
    st.seconds = seconds_before_ + seconds_since(t0_);
    control_->checkpoint(st);
    last_checkpoint_ = std::chrono::steady_clock::now();
  }
  /// A checkpoint at the end of a pass when the interval has passed (rank 0's clock decides).
  void checkpoint_if_due() {
    std::vector<uint64_t> due{0};
    if (cl_.rank() == 0)
      due[0] = checkpointing_ && seconds_since(last_checkpoint_) >= (control_->checkpoint_every > 0 ? control_->checkpoint_every : 60.0);
    cl_.broadcast(due);
    if (due[0]) take_checkpoint(false, s0_, s1_);
    checkpoint_current_ = due[0] != 0;
  }

  /// on_pass with the pass's image; false when it (on rank 0) says stop or -a has stopped every
  /// pixel.
  bool report_pass() {
    mean_image(out_.image);
    PassReport rep;
    rep.seconds = seconds_since(t0_);
    rep.spp = s1_;
    rep.rays = merge(tc_).rays();
    size_t nd = 0;
    for (uint8_t d : work_.done) nd += d;
    rep.converged = s_.adaptive ? double(nd) / double(work_.done.size()) : 0.0;
    if (progress_) progress_(size_t(s1_), size_t(s_.spp), rays_so_far_.load());
    std::vector<uint64_t> go{on_pass_(rep, out_.image) ? 1u : 0u};
    cl_.broadcast(go);
    return go[0] && !(s_.adaptive && nd == work_.done.size());
  }

  /// The last checkpoint, the image, the sample-rate image, the film and the counters.
  TraceCounters finish() {
    // A finished render's last checkpoint holds all of it: if the outputs cannot be written (a
    // full disk), --resume of it writes them without rendering again.
    if (checkpointing_ && !stopped_ && !checkpoint_current_) take_checkpoint(false, s0_, s1_);
    if (control_) control_->stopped = stopped_;
    Film& film = work_.film;
    mean_image(out_.image);
    for (uint32_t k : film.n) out_.stats.samples += k;
    if (s_.adaptive || allocate_) {
      // -a: samples over -s; --allocate error: over the most any pixel took.
      uint32_t most = 1;
      if (allocate_)
        for (uint32_t k : film.n) most = std::max(most, k);
      const float scale = 1.f / float(allocate_ ? most : uint32_t(s_.spp));
      out_.has_rate = true;
      out_.rate = RgbImage(s_.width, s_.height);
      for (int y = 0; y < s_.height; ++y)
        for (int x = 0; x < s_.width; ++x)
          out_.rate.at(x, y) = rate_colour(float(film.n[size_t(y) * size_t(s_.width) + size_t(x)]) * scale);
    }
    out_.film = std::move(film);
    const double mine_rays = double(merge(tc_).rays()), mine_seconds = seconds_since(t0_);
    out_.stats.rank_mrays = cl_.gather(mine_seconds > 0 ? mine_rays / mine_seconds / 1e6 : 0.0);
    return counters_now();
  }
};
}  // namespace

void Renderer::render_path(RenderOutput& out, const std::vector<Tile>& tl, ThreadCounters& tc, std::chrono::steady_clock::time_point t0,
                           std::atomic<uint64_t>& rays_so_far, const ProgressFn& progress, const PassFn& on_pass, RenderControl* control) {
  base_counters_ = PassLoop(*this, out, tl, tc, t0, rays_so_far, progress, on_pass, control).run();
}

}  // namespace pt
