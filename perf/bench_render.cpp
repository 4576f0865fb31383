// bench_render: CBbunny, CBspheres_lambertian, building and a generated 1M-triangle mesh at
// 480x360 -s 64 -l 4 -m 5. The wavefront integrator against the per-path loop (the seed's
// recursive design) sharing every kernel, in the same process: time, rays/s (every ray counted),
// ratio, where each one's time goes, and what kernel specialization saves (the generic
// triangle+sphere kernel and adaptive moments forced on).
#include "accel/huge_pages.hpp"
#include "bench_common.hpp"
#include "core/log.hpp"
#include "embree_scene.hpp"
#include "raysets.hpp"
#include "render/integrator.hpp"

#include "accel/accel.hpp"
#include "accel/bvh.hpp"

#include <CLI/CLI.hpp>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

using namespace pt;

namespace {

/// One configuration's renders: the median time and rays/s, and its counters (the same in each render).
struct Run {
  double seconds = 0, mrays = 0;
  TraceCounters counters;
};

/// The generated mesh seen from inside: a point light and the camera at the centre (the case where
/// every bounce ray walks a 1M-triangle tree).
Scene generated_room(size_t tris) {
  Scene s = generated_mesh(tris);
  Light l;
  l.kind = LightKind::Point;
  l.radiance = Vec3(2.f);
  l.position = Vec3(0.f, 0.3f, 0.f);
  s.lights.push_back(l);
  s.camera.present = true;
  s.camera.position = Vec3(0.f, 0.f, 0.5f);
  s.camera.view_dir = Vec3(0.f, 0.f, -1.f);
  s.camera.hfov = 70.f;
  s.camera.vfov = 55.f;
  s.finalize();
  return s;
}

/// Raw traversal on the scene's own tree with the renderer's kernel for incoherent rays: the
/// RAYS.md diffuse and shadow sets (1M rays each, from the scene's triangles), 2 threads, Mrays/s.
/// measure() traces each set once (after a warm-up at construction), so that main can measure it
/// between the renders of each repetition.
struct Raw {
  double diffuse = 0, shadow = 0;
};
class RawTraversal {
 public:
  explicit RawTraversal(const Scene& scene) : bvh_(build_bvh(scene)), accel_(scene, bvh_) {
    if (scene.tris.size() == 0) return;
    const std::vector<RayRecord> d = make_diffuse(scene, 1000000);
    diffuse_ = to_rays(d);
    shadow_ = to_rays(make_shadow(scene, d));
    hits_.resize(diffuse_.size());
    occ_.resize(shadow_.size());
    measure();  // warm-up
  }
  Raw measure() {
    Raw out;
    if (diffuse_.empty()) return out;
    out.diffuse = rate(diffuse_, false);
    out.shadow = rate(shadow_, true);
    return out;
  }

 private:
  double rate(const std::vector<Ray>& rays, bool any) {
    const double t = bench::time_seconds([&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        if (any)
          accel_.occluded_many(rays.data() + r.begin(), r.size(), occ_.data() + r.begin(), tc_.local());
        else
          accel_.closest_many(rays.data() + r.begin(), r.size(), hits_.data() + r.begin(), tc_.local());
      });
    });
    return double(rays.size()) / t / 1e6;
  }
  Bvh bvh_;
  Accel accel_;
  std::vector<Ray> diffuse_, shadow_;
  std::vector<Hit> hits_;
  std::vector<uint8_t> occ_;
  tbb::enumerable_thread_specific<TraceCounters> tc_;
};

/// The render's own ray queries (RayLog, recorded from one wavefront render), replayed call by call
/// on 2 threads: on the render's main tree with the kernel each call went to and, with Embree,
/// rtcIntersect1 / rtcOccluded1 per ray on the same primitives (camera-only light quads, which
/// camera rays also meet in a tree of their own, left out of both). Mrays/s per query kind and
/// over all of them (rays over the kinds' summed times).
struct Replay {
  static constexpr int kKinds = 4;
  double ours[kKinds] = {}, embree[kKinds] = {};
  double ours_all = 0, embree_all = 0;
};
const char* query_name(int k) {
  static const char* names[Replay::kKinds] = {"camera packets", "closest hit", "shadow packets", "shadow"};
  return names[k];
}
class RenderRays {
 public:
  /// Records one render of r (r's tree and kernels then replay it).
  RenderRays(const Scene& scene, Renderer& r) : renderer_(r) {
    renderer_.record_rays(&log_);
    renderer_.render();
    renderer_.record_rays(nullptr);
    for (size_t i = 0; i < log_.calls.size(); ++i) by_kind_[int(log_.calls[i].query)].push_back(i);
    hits_.resize(log_.rays.size());
    occ_.resize(log_.rays.size());
#ifdef PT_HAVE_EMBREE
    std::vector<uint8_t> main_tree(scene.tris.size());
    for (size_t t = 0; t < scene.tris.size(); ++t) main_tree[t] = !StageResources::camera_only(scene, t);
    embree_.build(scene, 2, &main_tree);
#endif
    measure();  // warm-up; leaves Embree's answers in hits_ and occ_
#ifdef PT_HAVE_EMBREE
    const std::vector<Hit> theirs = hits_;
    const std::vector<uint8_t> theirs_occ = occ_;
    measure(false);
    for (const RayLog::Call& call : log_.calls) {
      const bool any = call.query == RayLog::Query::OccludedPacket || call.query == RayLog::Query::OccludedMany;
      for (size_t j = call.first; j < call.first + call.count; ++j)
        differ_ += any ? occ_[j] != theirs_occ[j] : hits_[j].valid() != theirs[j].valid();
    }
#endif
  }
  size_t rays(int kind) const {
    size_t n = 0;
    for (size_t i : by_kind_[kind]) n += log_.calls[i].count;
    return n;
  }
  /// Rays whose Embree answer differs from ours in hit against miss (closest hit) or occlusion.
  size_t embree_differences() const { return differ_; }
  /// with_embree = false: our kernels only.
  Replay measure(bool with_embree = true) {
    Replay out;
    const StageContext& ctx = renderer_.context();
    double t_ours = 0, t_embree = 0;
    size_t total = 0;
    for (int k = 0; k < Replay::kKinds; ++k) {
      const size_t n = rays(k);
      if (n == 0) continue;
      const auto q = RayLog::Query(k);
      const double to = over_calls(k, [&](const RayLog::Call& call, TraceCounters& c) {
        const Ray* r = log_.rays.data() + call.first;
        Hit* h = hits_.data() + call.first;
        uint8_t* o = occ_.data() + call.first;
        switch (q) {
          case RayLog::Query::ClosestPacket: ctx.tree.accel().closest_packet(r, call.count, h, c); break;
          case RayLog::Query::ClosestMany: ctx.tree.accel().closest_many(r, call.count, h, c); break;
          case RayLog::Query::OccludedPacket: ctx.tree.accel().occluded_packet(r, call.count, o, c); break;
          case RayLog::Query::OccludedMany: ctx.tree.accel().occluded_many(r, call.count, o, c); break;
        }
      });
      out.ours[k] = double(n) / to / 1e6;
      t_ours += to;
      total += n;
#ifdef PT_HAVE_EMBREE
      if (!with_embree) continue;
      const bool any = q == RayLog::Query::OccludedPacket || q == RayLog::Query::OccludedMany;
      const double te = over_calls(k, [&](const RayLog::Call& call, TraceCounters&) {
        for (size_t j = call.first; j < call.first + call.count; ++j) {
          if (any)
            occ_[j] = embree_.occluded(log_.rays[j]);
          else
            hits_[j] = embree_.closest(log_.rays[j]);
        }
      });
      out.embree[k] = double(n) / te / 1e6;
      t_embree += te;
#endif
    }
    out.ours_all = double(total) / t_ours / 1e6;
    out.embree_all = t_embree > 0 ? double(total) / t_embree / 1e6 : 0;
    return out;
  }

 private:
  template <class F>
  double over_calls(int kind, F&& f) {
    const std::vector<size_t>& calls = by_kind_[kind];
    return bench::time_seconds([&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, calls.size(), 4), [&](const tbb::blocked_range<size_t>& r) {
        TraceCounters& c = tc_.local();
        for (size_t i = r.begin(); i != r.end(); ++i) f(log_.calls[calls[i]], c);
      });
    });
  }
  Renderer& renderer_;
  RayLog log_;
  std::vector<size_t> by_kind_[Replay::kKinds];
  std::vector<Hit> hits_;
  std::vector<uint8_t> occ_;
  tbb::enumerable_thread_specific<TraceCounters> tc_;
  size_t differ_ = 0;
#ifdef PT_HAVE_EMBREE
  bench::EmbreeScene embree_;
#endif
};

void print_stages(const char* label, const TraceCounters& c) {
  uint64_t total = 0;
  for (uint64_t ns : c.stage_ns) total += ns;
  if (total == 0) return;
  std::printf("%s stage time:", label);
  for (int i = 0; i < TraceCounters::kStageCount; ++i)
    if (c.stage_ns[i]) std::printf(" %s %.1f%%", TraceCounters::stage_name(i), 100.0 * double(c.stage_ns[i]) / double(total));
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  pt::keep_freed_memory();
  int reps = 5, spp = 64, w = 480, h = 360;
  size_t gen_tris = 1000000;
  std::vector<std::string> only;
  std::vector<int> size;
  CLI::App app("bench_render: the wavefront against the per-path loop", "bench_render");
  app.add_option("--reps", reps, "timed repetitions after the warm-up")->check(CLI::Range(1, 1000));
  app.add_option("--spp", spp, "samples per pixel")->check(CLI::Range(1, 1 << 20));
  app.add_option("--size", size, "the image's W H")->expected(2)->check(CLI::Range(1, 1 << 16));
  app.add_option("--gen", gen_tris, "triangles of the generated mesh")->check(CLI::Range(size_t(1), size_t(1) << 30));
  app.add_option("--only", only, "only these scenes")->check(CLI::IsMember({"CBbunny", "CBspheres_lambertian", "building", "generated"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!size.empty()) w = size[0], h = size[1];
  set_log_quiet(true);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
  bench::print_banner("bench_render: wavefront vs per-path loop, 2 threads");
  std::printf(
      "settings: %dx%d -s %d -l 4 -m 5, median of %d repetitions after a warm-up; each repetition renders\n"
      "          wavefront, per-path loop and generic kernels, then traces the raw sets; ratios are medians of\n"
      "          the repetitions' ratios\n",
      w, h, spp, reps);
  auto want = [&](const std::string& n) { return only.empty() || std::find(only.begin(), only.end(), n) != only.end(); };
  struct Entry {
    const char* name;
    const char* file;  ///< under ../shared/scenes/cs184/; nullptr: the generated mesh
  };
  for (const Entry& e : {Entry{"CBbunny", "sky/CBbunny.dae"}, Entry{"CBspheres_lambertian", "sky/CBspheres_lambertian.dae"},
                         Entry{"building", "keenan/building.dae"}, Entry{"generated", nullptr}}) {
    if (!want(e.name)) continue;
    Scene scene = e.file ? load_dae(std::string(PT_SHARED_DIR) + "/scenes/cs184/" + e.file) : generated_room(gen_tris);
    RenderSettings s = bench::render_settings(w, h, 5, 4);
    s.spp = spp;
    s.camera.file_camera = e.file == nullptr;  // the generated scene's camera, inside the mesh
    RenderSettings ps = s;
    ps.wavefront = false;
    RenderSettings gs = s;
    gs.generic_kernels = true;
    // Each repetition renders the three configurations and traces the raw sets one after the
    // other, so that every ratio compares figures of the same minute (this machine drifts by
    // 10-20% within minutes); ratios are the medians of the repetitions' ratios.
    // The counters are the same in every render of one configuration (the same command, the same
    // rays): the warm-ups give them.
    Renderer rw(scene, s), rp(scene, ps), rg(scene, gs);
    Run wf{0, 0, rw.render().stats.counters}, pp{0, 0, rp.render().stats.counters}, gk{0, 0, rg.render().stats.counters};
    const TraceCounters& c = wf.counters;
    const double closest_share = double(c.camera_rays + c.bounce_rays) / double(c.rays());
    // The raw rate of the render's mix: closest-hit rays at the diffuse rate, any-hit at the shadow rate.
    auto mix_rate = [&](double diffuse, double shadow) { return 1.0 / (closest_share / diffuse + (1.0 - closest_share) / shadow); };
    RawTraversal raw_sets(scene);
    RenderRays own(scene, rw);
    std::vector<double> tw, tp, tg, rd, rs, speedup, save, vs_raw, vs_diffuse, vs_own, vs_own_embree, own_ours, own_embree;
    std::vector<double> kind_ours[Replay::kKinds], kind_embree[Replay::kKinds];
    for (int i = 0; i < reps; ++i) {
      tw.push_back(rw.render().stats.render_seconds);
      tp.push_back(rp.render().stats.render_seconds);
      tg.push_back(rg.render().stats.render_seconds);
      const Raw raw = raw_sets.measure();
      rd.push_back(raw.diffuse);
      rs.push_back(raw.shadow);
      speedup.push_back(tp.back() / tw.back());
      save.push_back((tg.back() - tw.back()) / tg.back());
      const double mrays = double(c.rays()) / tw.back() / 1e6;
      vs_raw.push_back(mrays / mix_rate(raw.diffuse, raw.shadow));
      vs_diffuse.push_back(mrays / raw.diffuse);
      const Replay rp = own.measure();
      own_ours.push_back(rp.ours_all);
      own_embree.push_back(rp.embree_all);
      vs_own.push_back(mrays / rp.ours_all);
      vs_own_embree.push_back(rp.embree_all > 0 ? mrays / rp.embree_all : 0);
      for (int k = 0; k < Replay::kKinds; ++k) {
        kind_ours[k].push_back(rp.ours[k]);
        kind_embree[k].push_back(rp.embree[k]);
      }
    }
    for (auto [r, t] : {std::pair<Run*, const std::vector<double>*>{&wf, &tw}, {&pp, &tp}, {&gk, &tg}}) {
      r->seconds = bench::median(*t);
      r->mrays = double(r->counters.rays()) / r->seconds / 1e6;
    }
    const double raw_d = bench::median(rd), raw_s = bench::median(rs);
    std::printf("\n== %s (%zu triangles, %zu spheres)\n", e.file ? e.file : "generated mesh from inside, point light", scene.tris.size(),
                scene.spheres.size());
    std::printf("wavefront      : %7.3f s  %7.2f Mrays/s  (%llu rays: %llu camera, %llu bounce, %llu shadow)\n", wf.seconds, wf.mrays,
                (unsigned long long)wf.counters.rays(), (unsigned long long)wf.counters.camera_rays,
                (unsigned long long)wf.counters.bounce_rays, (unsigned long long)wf.counters.shadow_rays);
    std::printf("per-path loop  : %7.3f s  %7.2f Mrays/s  (%llu rays)\n", pp.seconds, pp.mrays, (unsigned long long)pp.counters.rays());
    std::printf("ratio          : wavefront is %.2fx the per-path loop's speed\n", bench::median(speedup));
    std::printf("generic kernels: %7.3f s  (specialized kernels save %.1f%%)\n", gk.seconds, 100.0 * bench::median(save));
    print_stages("wavefront", wf.counters);
    print_stages("per-path loop", pp.counters);
    std::printf(
        "raw traversal  : diffuse %.2f, shadow %.2f Mrays/s; the render's mix (%.0f%% closest hit) %.2f Mrays/s -> "
        "the render runs at %.2fx raw traversal (%.2fx the diffuse rate)\n",
        raw_d, raw_s, 100.0 * closest_share, mix_rate(raw_d, raw_s), bench::median(vs_raw), bench::median(vs_diffuse));
    std::printf("the render's own rays, replayed (Mrays/s, ours / Embree):");
    for (int k = 0; k < Replay::kKinds; ++k)
      if (own.rays(k))
        std::printf(" %s %.2f / %.2f (%zu rays);", query_name(k), bench::median(kind_ours[k]), bench::median(kind_embree[k]), own.rays(k));
    std::printf(" all %.2f / %.2f; %zu rays' answers differ (hit/miss, occlusion)\n", bench::median(own_ours), bench::median(own_embree),
                own.embree_differences());
    std::printf("                 -> the render runs at %.2fx its own rays' traversal on our kernels, %.2fx on Embree's\n",
                bench::median(vs_own), bench::median(vs_own_embree));
  }
  return 0;
}
