// bench_render: CBbunny, CBspheres_lambertian, building and a generated 1M-triangle mesh at
// 480x360 -s 64 -l 4 -m 5. The wavefront integrator against the per-path loop (the seed's
// recursive design) sharing every kernel, in the same process: time, rays/s (every ray counted),
// ratio, where each one's time goes, and what kernel specialization saves (the generic
// triangle+sphere kernel and adaptive moments forced on).
#include "bench_common.hpp"
#include "core/log.hpp"
#include "raysets.hpp"
#include "render/integrator.hpp"

#include "accel/accel.hpp"
#include "accel/bvh4.hpp"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

using namespace pt;

namespace {

struct Run {
  double seconds = 0, mrays = 0;
  TraceCounters counters;
};

Run run(const Scene& scene, const RenderSettings& s, int reps) {
  Renderer r(scene, s);
  r.render();  // warm-up
  std::vector<double> times;
  Run out;
  for (int i = 0; i < reps; ++i) {
    RenderOutput o = r.render();
    times.push_back(o.stats.render_seconds);
    out.counters = o.stats.counters;
  }
  out.seconds = bench::median(times);
  out.mrays = double(out.counters.rays()) / out.seconds / 1e6;
  return out;
}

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
/// RAYS.md diffuse and shadow sets (1M rays each, from the scene's triangles), 2 threads, Mrays/s
/// (median of 3 after a warm-up).
struct Raw {
  double diffuse = 0, shadow = 0;
};
Raw raw_traversal(const Scene& scene) {
  Raw out;
  if (scene.tris.size() == 0) return out;
  const Bvh4 bvh = build_bvh4(scene);
  const Accel accel(scene, bvh);
  const std::vector<RayRecord> d = make_diffuse(scene, 1000000);
  const std::vector<Ray> diffuse = to_rays(d), shadow = to_rays(make_shadow(scene, d));
  std::vector<Hit> hits(diffuse.size());
  std::vector<uint8_t> occ(shadow.size());
  tbb::enumerable_thread_specific<TraceCounters> tc;
  auto rate = [&](const std::vector<Ray>& rays, bool any) {
    auto once = [&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        if (any) accel.occluded_many(rays.data() + r.begin(), r.size(), occ.data() + r.begin(), tc.local());
        else accel.closest_many(rays.data() + r.begin(), r.size(), hits.data() + r.begin(), tc.local());
      });
    };
    once();
    std::vector<double> v;
    for (int i = 0; i < 3; ++i) v.push_back(double(rays.size()) / bench::time_seconds(once) / 1e6);
    return bench::median(v);
  };
  out.diffuse = rate(diffuse, false);
  out.shadow = rate(shadow, true);
  return out;
}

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
  int reps = 5, spp = 64, w = 480, h = 360;
  size_t gen_tris = 1000000;
  std::vector<std::string> only;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc) reps = std::max(1, std::atoi(argv[++i]));
    else if (a == "--spp" && i + 1 < argc) spp = std::max(1, std::atoi(argv[++i]));
    else if (a == "--size" && i + 2 < argc) { w = std::atoi(argv[++i]); h = std::atoi(argv[++i]); }
    else if (a == "--gen" && i + 1 < argc) gen_tris = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--only" && i + 1 < argc) only.push_back(argv[++i]);
    else {
      std::printf("usage: bench_render [--reps K] [--spp N] [--size W H] [--gen TRIANGLES] [--only CBbunny|CBspheres_lambertian|building|generated]...\n");
      return a == "-h" || a == "--help" ? 0 : 2;
    }
  }
  set_log_quiet(true);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
  bench::print_banner("bench_render: wavefront vs per-path loop, 2 threads");
  std::printf("settings: %dx%d -s %d -l 4 -m 5, median of %d after a warm-up\n", w, h, spp, reps);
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
    Run wf = run(scene, s, reps);
    RenderSettings ps = s;
    ps.wavefront = false;
    Run pp = run(scene, ps, reps);
    RenderSettings gs = s;
    gs.generic_kernels = true;
    Run gk = run(scene, gs, reps);
    std::printf("\n== %s (%zu triangles, %zu spheres)\n", e.file ? e.file : "generated mesh from inside, point light", scene.tris.size(),
                scene.spheres.size());
    std::printf("wavefront      : %7.3f s  %7.2f Mrays/s  (%llu rays: %llu camera, %llu bounce, %llu shadow)\n", wf.seconds, wf.mrays,
                (unsigned long long)wf.counters.rays(), (unsigned long long)wf.counters.camera_rays,
                (unsigned long long)wf.counters.bounce_rays, (unsigned long long)wf.counters.shadow_rays);
    std::printf("per-path loop  : %7.3f s  %7.2f Mrays/s  (%llu rays)\n", pp.seconds, pp.mrays, (unsigned long long)pp.counters.rays());
    std::printf("ratio          : wavefront is %.2fx the per-path loop's speed\n", pp.seconds / wf.seconds);
    std::printf("generic kernels: %7.3f s  (specialized kernels save %.1f%%)\n", gk.seconds, 100.0 * (gk.seconds - wf.seconds) / gk.seconds);
    print_stages("wavefront", wf.counters);
    print_stages("per-path loop", pp.counters);
    const Raw raw = raw_traversal(scene);
    const TraceCounters& c = wf.counters;
    const double closest_share = double(c.camera_rays + c.bounce_rays) / double(c.rays());
    // The raw rate of the render's mix: closest-hit rays at the diffuse rate, any-hit at the shadow rate.
    const double mix = 1.0 / (closest_share / raw.diffuse + (1.0 - closest_share) / raw.shadow);
    std::printf("raw traversal  : diffuse %.2f, shadow %.2f Mrays/s; the render's mix (%.0f%% closest hit) %.2f Mrays/s -> "
                "the render runs at %.2fx raw traversal (%.2fx the diffuse rate)\n",
                raw.diffuse, raw.shadow, 100.0 * closest_share, mix, wf.mrays / mix, wf.mrays / raw.diffuse);
  }
  return 0;
}
