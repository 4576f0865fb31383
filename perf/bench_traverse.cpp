// bench_traverse: the RAYS.md ray sets (primary, diffuse, shadow) through our BVH and, when
// libembree-dev is installed, Embree 3 (rtcIntersect1 / rtcOccluded1, build quality high), in the
// same run: build time, bytes per triangle, Mrays/s with 1 and 2 threads (median of 5 after a
// warm-up) for each of our ways to trace a set (one ray per call, many rays per call, packets,
// streams) and for the renderer's choice among them, our/Embree ratios, and a ray-by-ray agreement
// check against Embree.
#include "accel/bvh.hpp"
#include "accel/accel.hpp"
#include "accel/huge_pages.hpp"
#include "bench_common.hpp"
#include "core/rng.hpp"
#include "raysets.hpp"

#include <CLI/CLI.hpp>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "embree_scene.hpp"

#include <cmath>
#include <cstring>
#include <limits>

using namespace pt;

namespace {

struct Options {
  size_t n = 1000000;
  int w = 1024, h = 768;
  int reps = 5;
  size_t gen_tris = 1000000;
  std::vector<std::string> only;
  std::string embree_quality = "high";
  double split = -1;         ///< spatial-split budget (0: no spatial splits); < 0: the BuildOptions default
  double alpha = -1;         ///< spatial-split overlap threshold; < 0: the BuildOptions default
  std::string embree_accel;  ///< Embree device config tri_accel (e.g. bvh4.triangle4); empty: its default
};

/// One cell of the closing table: the renderer's kernel over Embree on one set at one thread count.
struct Cell {
  std::string mesh, set;
  int threads = 0;
  double ours = 0, embree = 0;  ///< Mrays/s
};
/// Build times and bytes per triangle, one row per mesh.
struct BuildRow {
  std::string mesh;
  double ours = 0, embree = 0, bytes_per_tri = 0;
};
/// What the closing table shows, filled mesh by mesh.
struct Summary {
  std::vector<Cell> cells;  ///< per mesh and set: 1 thread, then 2
  std::vector<BuildRow> builds;
};

template <class F>
double mrays(size_t n, int reps, F&& trace_all) {
  trace_all();  // warm-up, untimed
  std::vector<double> rates;
  for (int i = 0; i < reps; ++i) rates.push_back(double(n) / bench::time_seconds(trace_all) / 1e6);
  return bench::median(rates);
}

void run_mesh(const std::string& name, const Scene& mesh, const PrimaryCamera& cam, const Options& opt, Summary& sum) {
  std::printf("\n== %s: %zu triangles\n", name.c_str(), mesh.tris.size());
  std::vector<double> builds;
  Bvh bvh;
  {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
    BuildOptions bo;
    if (opt.split >= 0) bo.split_budget = opt.split;
    if (opt.alpha >= 0) bo.spatial_alpha = opt.alpha;
    for (int i = 0; i < opt.reps; ++i) builds.push_back(bench::time_seconds([&] { bvh = build_bvh(mesh, bo); }));
  }
  double our_build = bench::median(builds);
  double bpt = double(bvh.stats.bytes()) / double(mesh.tris.size());
  std::printf("build (2 threads, median of %d): ours %.3f s, %.1f bytes/triangle, %zu nodes, depth %d, SAH %.2f, %zu split references\n",
              opt.reps, our_build, bpt, bvh.stats.nodes, bvh.stats.depth, bvh.stats.sah_cost, bvh.stats.split_refs);
  Accel accel(mesh, bvh);
  std::printf("tree %.1f MiB; the renderer's kernel for incoherent rays: %s\n", double(bvh.stats.bytes()) / double(1 << 20),
              accel.incoherent_kernel(false));
#ifdef PT_HAVE_EMBREE
  bench::EmbreeScene es;
  es.accel = opt.embree_accel;
  es.quality = opt.embree_quality == "medium" ? RTC_BUILD_QUALITY_MEDIUM
               : opt.embree_quality == "low"  ? RTC_BUILD_QUALITY_LOW
                                              : RTC_BUILD_QUALITY_HIGH;
  std::vector<double> eb;
  for (int i = 0; i < opt.reps; ++i) eb.push_back(bench::time_seconds([&] { es.build(mesh, 2); }));
  double emb_build = bench::median(eb);
  std::printf("build (2 threads, median of %d): Embree %.3f s -> ours/Embree build time %.2fx\n", opt.reps, emb_build,
              our_build / emb_build);
  sum.builds.push_back({name, our_build, emb_build, bpt});
#else
  sum.builds.push_back({name, our_build, std::nan(""), bpt});
#endif
  auto primary = make_primary(mesh, cam, opt.w, opt.h);
  auto diffuse = make_diffuse(mesh, opt.n);
  auto shadow = make_shadow(mesh, diffuse);
  struct Set {
    const char* name;
    std::vector<Ray> rays;
    bool occ;
  } sets[] = {{"primary", to_rays(primary), false}, {"diffuse", to_rays(diffuse), false}, {"shadow", to_rays(shadow), true}};
  // Our columns: one ray per call (Accel::closest / occluded), many rays per call with single-ray
  // walks (closest_many / occluded_many with streams off), packets and streams. "kernel" is the
  // renderer's call for the set: packets for primary rays, and for the others closest_many /
  // occluded_many by the rule (tree size and how far apart the rays start). "tuned" is --streams tuned:
  // the tuner measured afresh, picking the loop or streams on these rays (its label says which).
  std::printf("%-8s %7s %9s %9s %6s %9s %6s %9s %6s %9s %6s %-8s %6s %-8s %6s %9s %9s %6s\n", "rays", "threads", "Embree", "1/call", "/Emb",
              "loop", "/Emb", "packets", "/Emb", "streams", "/Emb", "kernel", "/Emb", "tuned", "/Emb", "nodes/ray", "tests/ray", "differ");
  for (auto& set : sets) {
    const size_t n = set.rays.size();
    std::vector<Hit> hits(n);
    std::vector<uint8_t> occ(n);
    ThreadCounters tc;
    for (int threads : {1, 2}) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(threads));
      auto ours = [&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1024), [&](const tbb::blocked_range<size_t>& r) {
          TraceCounters& c = tc.local();
          for (size_t i = r.begin(); i != r.end(); ++i) {
            if (set.occ)
              occ[i] = accel.occluded(set.rays[i], c);
            else
              hits[i] = accel.closest(set.rays[i], c);
          }
        });
      };
      const double call_rate = mrays(n, opt.reps, ours);
      TraceCounters tot = merge(tc);
      double nodes = double(tot.nodes_visited), tests = double(tot.prim_tests);
      double traced = double(n) * double(opt.reps + 1);
      tc.clear();
      // Batches of the set's rays: the loop of single-ray walks, packets of Accel::kPacketRays
      // consecutive rays, and streams (Accel::kStreamSlots rays interleaved): the same answers and
      // (loop, streams) the same counters ray by ray.
      struct BatchRun {
        double rate = 0, nodes_per_ray = 0;
        size_t differ = 0;  ///< rays whose answer differs from the one-ray-per-call answer
      };
      enum class Kind { loop, packet, stream, rule, tuned };
      std::string tuned_kernel = "tuned: loop";  // the tuner's label after its run: "tuned: loop" or "tuned: streams"
      auto batched = [&](Kind kind) {
        std::vector<Hit> bh(n);
        std::vector<uint8_t> bo(n);
        const Accel::StreamMode mode_was = accel.stream_mode();
        accel.set_stream_mode(kind == Kind::stream  ? Accel::StreamMode::on
                              : kind == Kind::tuned ? Accel::StreamMode::tuned
                              : kind == Kind::rule  ? Accel::StreamMode::rule
                                                    : Accel::StreamMode::off);
        if (kind == Kind::tuned) accel.retune();  // measured afresh, as in a new process
        auto run = [&] {
          tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1024), [&](const tbb::blocked_range<size_t>& r) {
            TraceCounters& c = tc.local();
            const Ray* rr = set.rays.data() + r.begin();
            if (set.occ) {
              if (kind == Kind::packet)
                accel.occluded_packet(rr, r.size(), bo.data() + r.begin(), c);
              else
                accel.occluded_many(rr, r.size(), bo.data() + r.begin(), c);
            } else {
              if (kind == Kind::packet)
                accel.closest_packet(rr, r.size(), bh.data() + r.begin(), c);
              else
                accel.closest_many(rr, r.size(), bh.data() + r.begin(), c);
            }
          });
        };
        BatchRun b;
        b.rate = mrays(n, opt.reps, run);
        if (kind == Kind::tuned) tuned_kernel = accel.incoherent_kernel(set.occ);  // while the tuner's choice stands
        accel.set_stream_mode(mode_was);
        b.nodes_per_ray = double(merge(tc).nodes_visited) / traced;
        tc.clear();
        for (size_t i = 0; i < n; ++i) b.differ += set.occ ? bo[i] != occ[i] : (bh[i].prim != hits[i].prim || bh[i].t != hits[i].t);
        return b;
      };
      const BatchRun loop = batched(Kind::loop), packet = batched(Kind::packet), stream = batched(Kind::stream);
      const bool primary = std::strcmp(set.name, "primary") == 0;
      const BatchRun tuned = primary ? packet : batched(Kind::tuned);
      const BatchRun rule = primary ? packet : batched(Kind::rule);
      for (const BatchRun* b : {&loop, &stream, &tuned})
        if (b->nodes_per_ray != nodes / traced && !(primary && b == &tuned))  // primary: tuned is the packet run
          std::printf("         %s node count differs from one ray per call: %.4f vs %.4f\n",
                      b == &loop     ? "loop"
                      : b == &stream ? "stream"
                                     : "tuned",
                      b->nodes_per_ray, nodes / traced);
      double emb_rate = 0;
#ifdef PT_HAVE_EMBREE
      std::vector<Hit> eh(n);
      std::vector<uint8_t> eo(n);
      auto emb = [&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1024), [&](const tbb::blocked_range<size_t>& r) {
          for (size_t i = r.begin(); i != r.end(); ++i) {
            if (set.occ)
              eo[i] = es.occluded(set.rays[i]);
            else
              eh[i] = es.closest(set.rays[i]);
          }
        });
      };
      emb_rate = mrays(n, opt.reps, emb);
      if (threads == 2) {
        size_t prim_diff = 0, hit_diff = 0;
        double max_rel = 0;
        for (size_t i = 0; i < n; ++i) {
          if (set.occ) {
            hit_diff += occ[i] != eo[i];
            continue;
          }
          hit_diff += hits[i].valid() != eh[i].valid();
          if (hits[i].valid() && eh[i].valid()) {
            prim_diff += hits[i].prim != eh[i].prim;
            max_rel = std::max(max_rel, double(std::fabs(hits[i].t - eh[i].t) / std::max(1e-30f, eh[i].t)));
          }
        }
        std::printf(
            "         check vs Embree: %zu hit/miss differences, %zu different primitives, max relative t difference %.2e (of %zu rays)\n",
            hit_diff, prim_diff, max_rel, n);
      }
#endif
      const double e = emb_rate > 0 ? emb_rate : std::nan("");
      // The tuner's label after the run: "tuned: loop" or "tuned: streams" (the kind it chose).
      const std::string tuned_name = primary ? "packets" : tuned_kernel.substr(tuned_kernel.find(' ') + 1);
      // The rule's choice for the set's first range of 1024 rays (the RAYS.md sets are uniform).
      static constexpr const char* kKernelNames[] = {"loop", "lanes", "streams"};  // Accel::Kernel's order
      const char* kernel = primary ? "packets" : kKernelNames[int(accel.rule_kernel(set.rays.data(), std::min<size_t>(1024, n), set.occ))];
      std::printf("%-8s %7d %9.2f %9.2f %6.2f %9.2f %6.2f %9.2f %6.2f %9.2f %6.2f %-8s %6.2f %-8s %6.2f %9.2f %9.2f %6zu\n", set.name,
                  threads, emb_rate, call_rate, call_rate / e, loop.rate, loop.rate / e, packet.rate, packet.rate / e, stream.rate,
                  stream.rate / e, kernel, rule.rate / e, tuned_name.c_str(), tuned.rate / e, nodes / traced, tests / traced,
                  loop.differ + packet.differ + stream.differ + (primary ? 0 : tuned.differ + rule.differ));
      sum.cells.push_back({name, set.name, threads, rule.rate, e});
      tc.clear();
    }
  }
}

/// The closing table: per mesh and set, the renderer's kernel against Embree at 1 / 2 threads, and
/// the geometric mean of the ratios over the CS184 meshes (the generated mesh apart).
void print_summary(const Summary& sum) {
  const std::vector<Cell>& cells = sum.cells;
  if (cells.empty()) return;
  std::printf("\n== summary: the renderer's kernel, Mrays/s ours / Embree = ratio (1 thread | 2 threads)\n");
  std::printf("%-10s %-8s %24s %24s\n", "mesh", "rays", "1 thread", "2 threads");
  double log_sum = 0, worst = std::numeric_limits<double>::infinity();
  int counted = 0;
  for (size_t i = 0; i + 1 < cells.size(); i += 2) {
    const Cell& a = cells[i];
    const Cell& b = cells[i + 1];
    std::printf("%-10s %-8s %7.2f / %6.2f = %5.2f %7.2f / %6.2f = %5.2f\n", a.mesh.c_str(), a.set.c_str(), a.ours, a.embree,
                a.ours / a.embree, b.ours, b.embree, b.ours / b.embree);
    if (a.mesh == "generated") continue;
    for (const Cell* c : {&a, &b}) {
      if (!(c->embree > 0)) continue;
      log_sum += std::log(c->ours / c->embree);
      worst = std::min(worst, c->ours / c->embree);
      ++counted;
    }
  }
  if (counted > 0)
    std::printf("CS184 meshes: geometric mean %.3f, lowest %.3f over %d cells (issue target: every cell >= 1.0, mean >= 1.2)\n",
                std::exp(log_sum / counted), worst, counted);
  std::printf("\n%-10s %10s %10s %12s %12s\n", "mesh", "build ours", "Embree", "ours/Embree", "bytes/tri");
  for (const BuildRow& r : sum.builds)
    std::printf("%-10s %9.3fs %9.3fs %12.2f %12.1f\n", r.mesh.c_str(), r.ours, r.embree, r.ours / r.embree, r.bytes_per_tri);
}

}  // namespace

int main(int argc, char** argv) {
  pt::keep_freed_memory();
  Options opt;
  std::vector<int> size;
  CLI::App app("bench_traverse: the RAYS.md ray sets through our BVH and Embree's", "bench_traverse");
  app.add_option("--n", opt.n, "rays per diffuse and shadow set")->check(CLI::Range(size_t(1), size_t(1) << 32));
  app.add_option("--reps", opt.reps, "timed repetitions after the warm-up (the median is reported)")->check(CLI::Range(1, 1000));
  app.add_option("--size", size, "primary rays: the image's W H")->expected(2)->check(CLI::Range(1, 1 << 16));
  app.add_option("--gen", opt.gen_tris, "triangles of the generated mesh")->check(CLI::Range(size_t(1), size_t(1) << 30));
  app.add_option("--only", opt.only, "only these meshes (CBbunny, building, maxplanck, cow, bunny, generated)")
      ->check(CLI::IsMember({"CBbunny", "building", "maxplanck", "cow", "bunny", "generated"}));
  app.add_option("--embree-quality", opt.embree_quality, "Embree's build quality")->check(CLI::IsMember({"low", "medium", "high"}));
  app.add_option("--split", opt.split, "our spatial-split budget")->check(CLI::Range(0.0, 1e3));
  app.add_option("--alpha", opt.alpha, "our spatial-split overlap threshold")->check(CLI::Range(0.0, 1.0));
  app.add_option("--embree-accel", opt.embree_accel, "Embree's accel (bvh4.triangle4, bvh8.triangle4, ...)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!size.empty()) opt.w = size[0], opt.h = size[1];
  bench::print_banner("bench_traverse: RAYS.md ray sets, BVH vs Embree");
#ifdef PT_HAVE_EMBREE
  std::printf("baseline: Embree %d.%d.%d\n", RTC_VERSION_MAJOR, RTC_VERSION_MINOR, RTC_VERSION_PATCH);
#else
  std::printf("baseline: Embree not installed (apt-get install libembree-dev, then rebuild)\n");
#endif
  {
    Pcg32 a(42, 1), b(42, 2);
    uint32_t wa[4] = {0x4df1ccf9, 0xe5838752, 0x58ed9e10, 0xf3e37b51}, wb[4] = {0xff85ecc9, 0x4de4d2f6, 0x72eb3394, 0x16ee6127};
    bool ok = true;
    for (int i = 0; i < 4; ++i) ok &= a.next() == wa[i] && b.next() == wb[i];
    std::printf("PCG32 check values: %s\n", ok ? "ok" : "MISMATCH");
  }
  std::printf("rays: primary %dx%d, diffuse %zu, shadow %zu; median of %d after a warm-up\n", opt.w, opt.h, opt.n, opt.n, opt.reps);
  auto want = [&](const std::string& n) { return opt.only.empty() || std::find(opt.only.begin(), opt.only.end(), n) != opt.only.end(); };
  const std::string dir = std::string(PT_SHARED_DIR) + "/scenes/cs184-obj/";
  Summary sum;
  for (const char* m : {"CBbunny", "building", "maxplanck", "cow", "bunny"}) {
    if (!want(m)) continue;
    Scene mesh = load_obj(dir + m + ".obj");
    PrimaryCamera cam = default_primary_camera(mesh);
    read_cam_file(dir + m + ".cam", cam);
    run_mesh(m, mesh, cam, opt, sum);
  }
  if (want("generated")) {
    Scene g = generated_mesh(opt.gen_tris);
    run_mesh("generated", g, default_primary_camera(g), opt, sum);
  }
  print_summary(sum);
  return 0;
}
