// The CLI: parse, load, render, write. Everything else lives in the library.
#include "accel/huge_pages.hpp"
#include "app/cli.hpp"
#include "core/error.hpp"
#include "core/log.hpp"
#include "io/exr.hpp"
#include "io/image.hpp"
#include "io/progress.hpp"
#include "render/checkpoint.hpp"
#include "render/error_metrics.hpp"
#include "render/integrator.hpp"
#include "scene/scene.hpp"

#include <tbb/global_control.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cctype>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>
#include <unistd.h>

#ifdef PT_MPI
#include "app/mpi_cluster.hpp"
#endif

using namespace pt;

namespace {

/// SIGINT / SIGTERM: the render takes no new tile, writes its checkpoint and an image of what is
/// done, and exits with 128 + the signal. A second signal a second or more after the first ends
/// the process at once; one sooner is the same request again (timeout(1) signals the child and
/// then its process group, mpirun forwards a signal the group also got).
std::atomic<bool> g_stop{false};
volatile std::sig_atomic_t g_signal = 0;
std::atomic<int64_t> g_first_signal_ns{0};
int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);  // async-signal-safe
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}
extern "C" void on_stop_signal(int sig) {
  if (g_stop.load()) {
    if (monotonic_ns() - g_first_signal_ns.load() < 1000000000) return;
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_first_signal_ns = monotonic_ns();
  g_signal = sig;
  g_stop = true;
}
void install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string default_output(const std::string& scene) {
  std::string base = scene.substr(scene.find_last_of('/') == std::string::npos ? 0 : scene.find_last_of('/') + 1);
  auto dot = base.find_last_of('.');
  return (dot == std::string::npos ? base : base.substr(0, dot)) + ".png";
}

bool ends_with(const std::string& s, const char* tail) {
  const size_t n = std::strlen(tail);
  if (s.size() < n) return false;
  for (size_t i = 0; i < n; ++i)
    if (std::tolower((unsigned char)s[s.size() - n + i]) != tail[i]) return false;
  return true;
}

std::string rate_path(const std::string& out) {
  std::string stem = out;
  if (ends_with(stem, ".png") || ends_with(stem, ".exr")) stem = stem.substr(0, stem.size() - 4);
  return stem + "_rate.png";
}

/// The header attributes of an EXR output: what rendered it and how (nothing that depends on the
/// clock or the ranks, so that the same command writes the same bytes).
std::vector<std::pair<std::string, std::string>> exr_attributes(const CliResult& cli, const RenderOutput& o) {
  const RenderSettings& s = cli.settings;
  return {{"software", "pathtracer"},
          {"pt:scene", s.scene_file},
          {"pt:settings", cli.effective.empty() ? "(defaults)" : cli.effective},
          {"pt:environment", s.env_map},
          {"pt:spp", std::to_string(s.spp)},
          {"pt:max_depth", std::to_string(s.max_depth)},
          {"pt:seed", std::to_string(s.seed)},
          {"pt:samples", std::to_string(o.stats.samples)}};
}

void write_stats_json(const std::string& path, const CliResult& cli, const RenderOutput& o, const Cluster* cluster) {
  const RenderSettings& s = cli.settings;
  const TraceCounters& c = o.stats.counters;
  const double rays = double(c.rays());
  const BuildStats& b = o.stats.bvh;
  nlohmann::ordered_json j;
  j["scene"] = s.scene_file;
  j["settings"] = cli.effective;
  j["width"] = s.width;
  j["height"] = s.height;
  j["spp"] = s.spp;
  j["threads"] = s.threads;
  j["collect_seconds"] = o.stats.collect_seconds;
  j["build_seconds"] = o.stats.build_seconds;
  j["render_seconds"] = o.stats.render_seconds;
  j["rays"] = c.rays();
  j["camera_rays"] = c.camera_rays;
  j["bounce_rays"] = c.bounce_rays;
  j["shadow_rays"] = c.shadow_rays;
  j["mrays_per_second"] = o.stats.render_seconds > 0 ? rays / o.stats.render_seconds / 1e6 : 0.0;
  j["nodes_visited"] = c.nodes_visited;
  j["primitive_tests"] = c.prim_tests;
  j["nodes_per_ray"] = rays > 0 ? double(c.nodes_visited) / rays : 0.0;
  j["tests_per_ray"] = rays > 0 ? double(c.prim_tests) / rays : 0.0;
  j["samples"] = o.stats.samples;
  j["nonfinite_samples"] = c.nonfinite_samples;
  j["rejected_rays"] = c.rejected_rays;
  j["bvh"] = {{"nodes", b.nodes}, {"leaves", b.leaves}, {"depth", b.depth}, {"sah_cost", b.sah_cost}, {"bytes", b.bytes()}};
  j["kernels"] = o.stats.kernels;
  j["incoherent_kernel"] = o.stats.incoherent;
  j["ranks"] = o.stats.rank_mrays.size();
  j["rank_mrays_per_second"] = o.stats.rank_mrays;
  j["rank0_bytes_exchanged"] = cluster ? cluster->bytes_exchanged() : 0;
  nlohmann::ordered_json stages;
  for (int i = 0; i < TraceCounters::kStageCount; ++i)
    if (c.stage_ns[i]) stages[TraceCounters::stage_name(i)] = double(c.stage_ns[i]) * 1e-9;
  j["stage_seconds"] = stages;
  write_file_atomic(path, j.dump(2) + "\n", "stats JSON");
}

int run(int argc, char** argv, Cluster* cluster) {
  std::vector<std::string> args(argv + 1, argv + argc);
  const bool root = !cluster || cluster->rank() == 0;
  if (!root) set_warnings_silent(true);
  CliResult cli = parse_cli(args);
  if (cli.help) {
    if (root) std::fputs(usage_text().c_str(), stdout);
    return 0;
  }
  RenderSettings s = cli.settings;
  if (!root) {
    // Rank 0 alone prints the log and writes the outputs.
    s.quiet = true;
    s.progress = false;
  }
  set_log_quiet(s.quiet);
  install_stop_handlers();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, size_t(s.threads));
  check_render_limits(s);
  if (s.output.empty()) s.output = default_output(s.scene_file);
  // Every output path is checked before the render starts.
  if (root) {
    check_output_writable(s.output);
    if (s.adaptive || s.allocate_error) check_output_writable(rate_path(s.output));
    if (!s.hdr_output.empty()) check_output_writable(s.hdr_output);
    if (!s.stats_json.empty()) check_output_writable(s.stats_json);
    if (!s.error_log.empty()) check_output_writable(s.error_log);
    if (!s.checkpoint.empty()) check_output_writable(s.checkpoint);
  }
  // The checkpoint key: the scene's bytes, the map's, and every setting that changes the image.
  // A checkpoint to resume from is checked before anything is rendered or written.
  uint64_t key = 0;
  RenderState resumed;
  if (!s.checkpoint.empty() || !s.resume.empty()) {
    require_regular_file(s.scene_file);
    key = checkpoint_key(read_bytes(s.scene_file) + (s.env_map.empty() ? std::string() : read_bytes(s.env_map)), s);
  }
  if (!s.resume.empty()) {
    require_regular_file(s.resume);
    resumed = RenderState::parse(read_bytes(s.resume), s.resume);
    if (resumed.key != key)
      throw InputError(s.resume + ": checkpoint is of another scene or other settings than this command's (" + s.scene_file + ")");
    if (resumed.film.width != s.width || resumed.film.height != s.height)
      throw InputError(s.resume + ": checkpoint is of a " + std::to_string(resumed.film.width) + "x" + std::to_string(resumed.film.height) +
                       " image, the render is " + std::to_string(s.width) + "x" + std::to_string(s.height));
  }
  RgbImage reference;
  if (!s.reference.empty()) {
    reference = read_pfm(s.reference);
    if (reference.width != s.width || reference.height != s.height)
      throw InputError(FileLoc{s.reference, 0, ""}, "reference is " + std::to_string(reference.width) + "x" + std::to_string(reference.height) +
                                                        ", the render is " + std::to_string(s.width) + "x" + std::to_string(s.height));
  }

  log_line("Input scene file: %s", s.scene_file.c_str());
  log_line("Rendering using %d threads", s.threads);
  log_line("Settings: %s", cli.effective.empty() ? "(defaults)" : cli.effective.c_str());
  Scene scene = load_scene(s.scene_file);
  log_line("Scene: %zu triangles, %zu spheres, %zu lights, %zu materials (%s)", scene.tris.size(), scene.spheres.size(),
           scene.lights.size(), scene.materials.size(), scene.features.describe().c_str());
  if (!s.env_map.empty()) {
    s.environment = std::make_shared<EnvironmentMap>(read_radiance_image(s.env_map), s.env_sampling);
    const Vec3 m = s.environment->mean_radiance();
    log_line("Environment map: %s, %d x %d, mean radiance %.4g %.4g %.4g, %s sampling", s.env_map.c_str(), s.environment->width(),
             s.environment->height(), m.x, m.y, m.z, s.env_sampling == EnvSampling::Uniform ? "uniform" : "importance");
  }
  bool lit = scene.features.emissive_geometry || (s.environment && any_positive(s.environment->mean_radiance()));
  for (const Light& L : scene.lights) lit = lit || any_positive(L.radiance);
  if (s.mode == RenderMode::Path && !lit)
    warn(s.scene_file + ": the scene has no light (none in the file, no emissive surface) and no environment map: the image is black");

  Renderer renderer(scene, s);
  for (uint32_t m : renderer.resources().facing_away_emitters())
    warn(s.scene_file + ": emitter '" + scene.materials[m].name + "' faces away from everything it could light: the light " +
         "leaving its front (counter-clockwise) side meets a surface right away or leaves the scene; its back faces the scene. " +
         "It emits from its front only because of --one-sided-emitters: drop it, or reverse the winding");
  log_line("Stages: %s", renderer.build_stats().kernels.c_str());
  Progress prog(!s.quiet && s.progress, ::isatty(2));
  std::string csv = "seconds,spp,rays,rmse,relmse,mae,converged_fraction\n";
  PassFn on_pass;
  const bool progressive = !reference.px.empty() || s.time_budget > 0;
  if (progressive) {
    on_pass = [&](const PassReport& rep, const RgbImage& img) {
      if (reference.px.empty()) return true;
      ImageError e = image_error(img, reference);
      char row[256];
      std::snprintf(row, sizeof row, "%.4f,%u,%llu,%.6e,%.6e,%.6e,%.4f\n", rep.seconds, rep.spp, (unsigned long long)rep.rays, e.rmse, e.relmse,
                    e.mae, rep.converged);
      csv += row;
      return !(s.target_error > 0 && e.relmse <= s.target_error);
    };
  }
  RenderControl control;
  control.cluster = cluster;
  control.stop = &g_stop;
  control.checkpoint_every = s.checkpoint_every;
  control.key = key;
  if (!s.resume.empty()) {
    control.resume = &resumed;
    log_line("Resuming from %s: %.1f s of rendering done", s.resume.c_str(), resumed.seconds);
  }
  if (!s.checkpoint.empty())
    control.checkpoint = [&](const RenderState& st) {
      const auto tw = std::chrono::steady_clock::now();
      const std::string bytes = st.serialize();
      write_file_atomic(s.checkpoint, bytes, "checkpoint");
      log_line("Checkpoint written: %s (%.1f s of rendering; %zu bytes in %.1f ms)", s.checkpoint.c_str(), st.seconds, bytes.size(),
               1e3 * seconds_since(tw));
    };
  RenderOutput out = renderer.render([&](size_t d, size_t t, uint64_t rays) { prog.update(d, t, rays); }, on_pass, &control);
  prog.finish();
  if (control.stopped) {
    warn(std::string("stopped by ") + (g_signal == SIGINT ? "SIGINT" : g_signal == SIGTERM ? "SIGTERM" : "a stop request") +
         ": the image holds the work done" + (s.checkpoint.empty() ? "" : "; --resume " + s.checkpoint + " continues it"));
  }
  if (out.stats.rank_mrays.size() > 1) {
    std::string line;
    for (size_t r = 0; r < out.stats.rank_mrays.size(); ++r) {
      char b[48];
      std::snprintf(b, sizeof b, "%s%zu: %.3f", r ? ", " : "", r, out.stats.rank_mrays[r]);
      line += b;
    }
    log_line("Ranks: %zu, million rays per second by rank: %s", out.stats.rank_mrays.size(), line.c_str());
  }
  if (progressive) {
    uint32_t spp_reached = 0;
    for (uint32_t n : out.film.n) spp_reached = std::max(spp_reached, n);
    log_line("Progressive: %u samples per pixel reached in %.3f s", spp_reached, out.stats.render_seconds);
  }
  if (!reference.px.empty()) {
    ImageError e = image_error(out.image, reference);
    log_line("Error against %s: RMSE %.4e, relMSE %.4e, MAE %.4e", s.reference.c_str(), e.rmse, e.relmse, e.mae);
  }
  const TraceCounters& c = out.stats.counters;
  const double rays = double(c.rays());
  log_line("Rendering... 100%%! (%.4fs)", out.stats.render_seconds);
  log_line("BVH traced %llu rays.", (unsigned long long)c.rays());
  log_line("Average speed %.4f million rays per second.", out.stats.render_seconds > 0 ? rays / out.stats.render_seconds / 1e6 : 0.0);
  log_line("Averaged %.6f intersection tests per ray.", rays > 0 ? double(c.prim_tests) / rays : 0.0);
  log_line("Averaged %.6f BVH nodes visited per ray.", rays > 0 ? double(c.nodes_visited) / rays : 0.0);
  log_line("Incoherent-ray kernel: %s", out.stats.incoherent.c_str());
  {
    uint64_t total = 0;
    for (uint64_t ns : c.stage_ns) total += ns;
    if (total > 0) {
      std::string line;
      for (int i = 0; i < TraceCounters::kStageCount; ++i) {
        if (!c.stage_ns[i]) continue;
        char buf[64];
        std::snprintf(buf, sizeof buf, "%s%s %.1f%%", line.empty() ? "" : ", ", TraceCounters::stage_name(i), 100.0 * double(c.stage_ns[i]) / double(total));
        line += buf;
      }
      log_line("Stage time: %s", line.c_str());
    }
  }
  if (c.nonfinite_samples) {
    // Also on stderr, with --quiet too: a render whose samples overflowed is dark without this.
    log_line("Dropped %llu non-finite samples.", (unsigned long long)c.nonfinite_samples);
    warn(std::to_string(c.nonfinite_samples) + " of " + std::to_string(out.stats.samples) +
         " samples were non-finite (NaN or Inf radiance) and were dropped; the image lacks their light");
  }
  if (c.rejected_rays) log_line("Rejected %llu rays with a NaN/Inf origin or direction.", (unsigned long long)c.rejected_rays);
  if (!root) return 0;

  if (!s.quiet) std::printf("[PathTracer] Saving to file: %s... ", s.output.c_str());
  if (ends_with(s.output, ".exr")) write_exr(s.output, out.image, cli.exr_pixel, exr_attributes(cli, out));
  else if (ends_with(s.output, ".jpg") || ends_with(s.output, ".jpeg"))
    write_jpg(s.output, out.image.width, out.image.height, to_rgb8(out.image, cli.tonemap));
  else write_png(s.output, out.image.width, out.image.height, to_rgb8(out.image, cli.tonemap));
  if (!s.quiet) std::printf("Done!\n");
  if (out.has_rate) {
    std::string rp = rate_path(s.output);
    write_png(rp, out.rate.width, out.rate.height, to_rgb8(out.rate, Tonemap::Srgb));
    log_line("Saving sample rate to file: %s... Done!", rp.c_str());
  }
  if (!s.hdr_output.empty()) {
    if (ends_with(s.hdr_output, ".exr")) write_exr(s.hdr_output, out.image, cli.exr_pixel, exr_attributes(cli, out));
    else write_pfm(s.hdr_output, out.image);
    log_line("Saving HDR to file: %s... Done!", s.hdr_output.c_str());
  }
  if (!s.stats_json.empty()) write_stats_json(s.stats_json, cli, out, cluster);
  if (!s.error_log.empty()) {
    write_file_atomic(s.error_log, csv, "error log");
    log_line("Saving error log to file: %s... Done!", s.error_log.c_str());
  }
  if (control.stopped) return g_signal ? 128 + int(g_signal) : 1;
  log_line("Job completed.");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  pt::keep_freed_memory();
#ifdef PT_MPI
  MpiCluster mpi(argc, argv);
  Cluster* cluster = &mpi;
  const std::string who = mpi.rank() == 0 ? "" : " (rank " + std::to_string(mpi.rank()) + ")";
#else
  Cluster* cluster = nullptr;
  const std::string who;
#endif
  int rc = 1;
  try {
    rc = run(argc, argv, cluster);
  } catch (const InputError& e) {
    std::fflush(stdout);
    std::fprintf(stderr, "pathtracer%s: error: %s\n", who.c_str(), e.what());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "pathtracer%s: error: out of memory\n", who.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pathtracer%s: error: %s\n", who.c_str(), e.what());
  }
#ifdef PT_MPI
  // An error on one rank ends every rank (the others may wait in a collective).
  if (rc != 0 && rc < 128) mpi.abort(rc);
#endif
  return rc;
}
