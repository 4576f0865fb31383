// bench_render: CBbunny and CBspheres_lambertian at 480x360 -s 64 -l 4 -m 5. The wavefront
// integrator against the per-path loop (the seed's recursive design) sharing every kernel, in the
// same process: time, rays/s (every ray counted), ratio, where the wavefront's time goes, and what
// kernel specialization saves (the generic triangle+sphere kernel and adaptive moments forced on).
#include "bench_common.hpp"
#include "core/log.hpp"
#include "render/integrator.hpp"

#include <tbb/global_control.h>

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

}  // namespace

int main(int argc, char** argv) {
  int reps = 5, spp = 64, w = 480, h = 360;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc) reps = std::max(1, std::atoi(argv[++i]));
    else if (a == "--spp" && i + 1 < argc) spp = std::max(1, std::atoi(argv[++i]));
    else if (a == "--size" && i + 2 < argc) { w = std::atoi(argv[++i]); h = std::atoi(argv[++i]); }
    else {
      std::printf("usage: bench_render [--reps K] [--spp N] [--size W H]\n");
      return a == "-h" || a == "--help" ? 0 : 2;
    }
  }
  set_log_quiet(true);
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
  bench::print_banner("bench_render: wavefront vs per-path loop, 2 threads");
  std::printf("settings: %dx%d -s %d -l 4 -m 5, median of %d after a warm-up\n", w, h, spp, reps);
  for (const char* f : {"sky/CBbunny.dae", "sky/CBspheres_lambertian.dae"}) {
    Scene scene = load_dae(std::string(PT_SHARED_DIR) + "/scenes/cs184/" + f);
    RenderSettings s = bench::render_settings(w, h, 5, 4);
    s.spp = spp;
    Run wf = run(scene, s, reps);
    RenderSettings ps = s;
    ps.wavefront = false;
    Run pp = run(scene, ps, reps);
    RenderSettings gs = s;
    gs.generic_kernels = true;
    Run gk = run(scene, gs, reps);
    std::printf("\n== %s (%zu triangles, %zu spheres)\n", f, scene.tris.size(), scene.spheres.size());
    std::printf("wavefront      : %7.3f s  %7.2f Mrays/s  (%llu rays: %llu camera, %llu bounce, %llu shadow)\n", wf.seconds, wf.mrays,
                (unsigned long long)wf.counters.rays(), (unsigned long long)wf.counters.camera_rays,
                (unsigned long long)wf.counters.bounce_rays, (unsigned long long)wf.counters.shadow_rays);
    std::printf("per-path loop  : %7.3f s  %7.2f Mrays/s\n", pp.seconds, pp.mrays);
    std::printf("ratio          : wavefront is %.2fx the per-path loop's speed\n", pp.seconds / wf.seconds);
    std::printf("generic kernels: %7.3f s  (specialized kernels save %.1f%%)\n", gk.seconds, 100.0 * (gk.seconds - wf.seconds) / gk.seconds);
    uint64_t total = 0;
    for (uint64_t ns : wf.counters.stage_ns) total += ns;
    std::printf("wavefront stage time:");
    for (int i = 0; i < TraceCounters::kStageCount; ++i)
      if (wf.counters.stage_ns[i]) std::printf(" %s %.1f%%", TraceCounters::stage_name(i), 100.0 * double(wf.counters.stage_ns[i]) / double(total));
    std::printf("\n");
  }
  return 0;
}
