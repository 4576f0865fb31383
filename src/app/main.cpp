// The CLI: parse, load, render, write. Everything else lives in the library.
#include "accel/huge_pages.hpp"
#include "app/cli.hpp"
#include "app/viewer.hpp"
#include "core/error.hpp"
#include "core/file_kind.hpp"
#include "core/log.hpp"
#include "io/exr.hpp"
#include "io/image.hpp"
#include "io/progress.hpp"
#include "render/checkpoint.hpp"
#include "render/error_metrics.hpp"
#include "render/integrator.hpp"
#include "render/render_key.hpp"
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
#include <functional>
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
  // A closed pipe (`| head`) is an EPIPE on the next write, which ends the log (core/log.cpp),
  // not the process.
  std::signal(SIGPIPE, SIG_IGN);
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
  for (const char* ext : {".png", ".exr", ".jpg", ".jpeg"})
    if (ends_with(out, ext)) return out.substr(0, out.size() - std::strlen(ext)) + "_rate.png";
  return out + "_rate.png";
}

/// The ranks of a job were given different renders: every rank knows, rank 0 says what differs,
/// and none of them aborts the others.
struct RanksDisagree : InputError {
  using InputError::InputError;
};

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

/// Every output path is checked before the render starts: a folder, a missing folder or a
/// read-only one is refused now, not after the render.
void check_outputs(const RenderSettings& s) {
  check_output_writable(s.output);
  if (s.adaptive || s.allocate_error) check_output_writable(rate_path(s.output));
  if (!s.hdr_output.empty()) check_output_writable(s.hdr_output);
  if (!s.stats_json.empty()) check_output_writable(s.stats_json);
  if (!s.error_log.empty()) check_output_writable(s.error_log);
  if (!s.checkpoint.empty()) check_output_writable(s.checkpoint);
}

/// What the render reads besides the scene, each file opened and checked before the scene is
/// parsed, and the key of what decides the image.
struct Inputs {
  std::shared_ptr<EnvironmentMap> env;
  RenderState resumed;
  RgbImage reference;
  RenderKey key;
};

Inputs read_inputs(const RenderSettings& s, bool need_key) {
  Inputs in;
  require_regular_file(s.scene_file);
  if (!s.env_map.empty()) {
    in.env = std::make_shared<EnvironmentMap>(read_radiance_image(s.env_map), s.env_sampling);
    if (!any_positive(in.env->mean_radiance()))
      warn(s.env_map + ": the environment map is black everywhere (no texel above 0): it lights nothing");
  }
  if (!s.camera.settings_file.empty()) load_camera_settings(s.camera.settings_file, s.width, s.height);
  if (!s.resume.empty()) {
    require_regular_file(s.resume);
    in.resumed = RenderState::parse(read_file_bytes(s.resume), s.resume);
  }
  if (!s.reference.empty()) {
    in.reference = read_pfm(s.reference);
    if (in.reference.width != s.width || in.reference.height != s.height)
      throw InputError(FileLoc{s.reference, 0, ""}, "reference is " + std::to_string(in.reference.width) + "x" +
                                                        std::to_string(in.reference.height) + ", the render is " + std::to_string(s.width) +
                                                        "x" + std::to_string(s.height));
  }
  if (need_key) in.key = read_render_key(s);
  return in;
}

/// Collective: every rank's key against rank 0's before any tile is handed out.
void agree_across_ranks(Cluster& cluster, const RenderKey& key) {
  const std::vector<std::string> all = cluster.gather(key.serialize());
  std::string msg;
  if (cluster.rank() == 0) {
    std::vector<RenderKey> keys;
    for (size_t r = 0; r < all.size(); ++r) keys.push_back(RenderKey::parse(all[r], "rank " + std::to_string(r)));
    msg = rank_disagreement(keys);
  }
  std::vector<uint64_t> verdict{msg.empty() ? 0u : 1u};
  cluster.broadcast(verdict);
  if (verdict[0]) throw RanksDisagree(msg);
}

/// A checkpoint of another render is refused with every difference named.
void check_resume(const RenderState& st, const RenderKey& key, const RenderSettings& s) {
  const std::vector<std::string> d = st.key.differences(key, "checkpoint", "this command");
  if (!d.empty()) {
    std::string list;
    for (const std::string& x : d) list += (list.empty() ? "" : "; ") + x;
    throw InputError(s.resume + ": the checkpoint is of another render than this command's: " + list);
  }
  if (st.film.width != s.width || st.film.height != s.height)
    throw InputError(s.resume + ": checkpoint is of a " + std::to_string(st.film.width) + "x" + std::to_string(st.film.height) +
                     " image, the render is " + std::to_string(s.width) + "x" + std::to_string(s.height));
}

/// Writes checkpoints for the render. One that cannot be written (a full disk) leaves the last
/// good one in place, is warned about, and the render goes on: the next interval tries again.
struct CheckpointWriter {
  std::string path;
  double every = 60;
  bool have_good = false;
  double good_seconds = 0;  ///< rendering the last good checkpoint holds
  void operator()(const RenderState& st) {
    const auto tw = std::chrono::steady_clock::now();
    const std::string bytes = st.serialize();
    try {
      write_file_atomic(path, bytes, "checkpoint");
    } catch (const InputError& e) {
      warn(std::string(e.what()) + "; " + last_good() + "; the render goes on and tries again in " + seconds_text(every));
      return;
    }
    have_good = true;
    good_seconds = st.seconds;
    log_line("Checkpoint written: %s (%.1f s of rendering; %zu bytes in %.1f ms)", path.c_str(), st.seconds, bytes.size(),
             1e3 * seconds_since(tw));
  }
  std::string last_good() const {
    if (!have_good) return "no checkpoint has been written yet";
    char b[64];
    std::snprintf(b, sizeof b, "%.1f s of rendering", good_seconds);
    return "the last good checkpoint, " + path + " (" + b + "), is kept";
  }
  static std::string seconds_text(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g s", v);
    return b;
  }
};

/// The log's closing lines: the course's counters, the stages' shares, what was dropped.
void log_report(const RenderSettings& s, const RenderOutput& out, bool progressive, const RgbImage& reference) {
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
  if ((s.adaptive || s.allocate_error) && !out.film.n.empty()) {
    // Over the pixels rendered (-p: the cell's).
    const int x0 = s.has_cell ? s.cell_x : 0, y0 = s.has_cell ? s.cell_y : 0;
    const int x1 = s.has_cell ? std::min(s.width, s.cell_x + s.cell_w) : s.width;
    const int y1 = s.has_cell ? std::min(s.height, s.cell_y + s.cell_h) : s.height;
    uint64_t sum = 0, px = 0;
    uint32_t lo = ~0u, hi = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const uint32_t n = out.film.n[size_t(y) * size_t(s.width) + size_t(x)];
        sum += n, ++px, lo = std::min(lo, n), hi = std::max(hi, n);
      }
    if (px)
      log_line("Samples per pixel: mean %.2f, least %u, most %u (-s %d, %s)", double(sum) / double(px), lo, hi, s.spp,
               s.adaptive ? "-a" : "--allocate error");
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
  uint64_t total = 0;
  for (uint64_t ns : c.stage_ns) total += ns;
  if (total > 0) {
    std::string line;
    for (int i = 0; i < TraceCounters::kStageCount; ++i) {
      if (!c.stage_ns[i]) continue;
      char buf[64];
      std::snprintf(buf, sizeof buf, "%s%s %.1f%%", line.empty() ? "" : ", ", TraceCounters::stage_name(i),
                    100.0 * double(c.stage_ns[i]) / double(total));
      line += buf;
    }
    log_line("Stage time: %s", line.c_str());
  }
  if (c.nonfinite_samples) {
    // Also on stderr, with --quiet too: a render whose samples overflowed is dark without this.
    log_line("Dropped %llu non-finite samples.", (unsigned long long)c.nonfinite_samples);
    warn(std::to_string(c.nonfinite_samples) + " of " + std::to_string(out.stats.samples) +
         " samples were non-finite (NaN or Inf radiance) and were dropped; the image lacks their light");
  }
  if (c.rejected_rays) log_line("Rejected %llu rays with a NaN/Inf origin or direction.", (unsigned long long)c.rejected_rays);
}

/// Writes every output, each atomically (all or nothing, no temporary left behind); one that
/// fails does not stop the others. Returns what failed, "" when all were written.
std::string write_outputs(const CliResult& cli, const RenderSettings& s, const RenderOutput& out, const std::string& csv,
                          Cluster* cluster) {
  std::string failed;
  auto attempt = [&](const char* what, const std::string& path, const std::function<void()>& write) {
    try {
      write();
      log_line("Saving %s%sto file: %s... Done!", what, *what ? " " : "", path.c_str());
    } catch (const InputError& e) {
      failed += (failed.empty() ? "" : "; ") + std::string(e.what());
    }
  };
  attempt("", s.output, [&] {
    if (ends_with(s.output, ".exr"))
      write_exr(s.output, out.image, cli.exr_pixel, exr_attributes(cli, out));
    else if (ends_with(s.output, ".jpg") || ends_with(s.output, ".jpeg"))
      write_jpg(s.output, out.image.width, out.image.height, to_rgb8(out.image, cli.tonemap, std::exp2(cli.exposure)));
    else
      write_png(s.output, out.image.width, out.image.height, to_rgb8(out.image, cli.tonemap, std::exp2(cli.exposure)));
  });
  if (out.has_rate)
    attempt("sample rate", rate_path(s.output),
            [&] { write_png(rate_path(s.output), out.rate.width, out.rate.height, to_rgb8(out.rate, Tonemap::Srgb)); });
  if (!s.hdr_output.empty())
    attempt("HDR", s.hdr_output, [&] {
      if (ends_with(s.hdr_output, ".exr"))
        write_exr(s.hdr_output, out.image, cli.exr_pixel, exr_attributes(cli, out));
      else
        write_pfm(s.hdr_output, out.image);
    });
  if (!s.stats_json.empty()) attempt("stats", s.stats_json, [&] { write_stats_json(s.stats_json, cli, out, cluster); });
  if (!s.error_log.empty()) attempt("error log", s.error_log, [&] { write_file_atomic(s.error_log, csv, "error log"); });
  return failed;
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
  if (!cli.serve.empty()) {
    if (cluster && cluster->size() > 1) throw InputError("--serve runs the viewer in one process: use build/pathtracer, not mpirun");
    const int rc = serve(args, cli, g_stop);
    return g_stop ? 128 + int(g_signal) : rc;
  }
  if (s.output.empty()) s.output = default_output(s.scene_file);
  if (root) check_outputs(s);
  const bool ranks = cluster && cluster->size() > 1;
  Inputs in = read_inputs(s, ranks || !s.checkpoint.empty() || !s.resume.empty());
  if (ranks) agree_across_ranks(*cluster, in.key);
  if (!s.resume.empty()) check_resume(in.resumed, in.key, s);
  s.environment = in.env;

  log_line("Input scene file: %s", s.scene_file.c_str());
  log_line("Rendering using %d threads", s.threads);
  log_line("Settings: %s", cli.effective.empty() ? "(defaults)" : cli.effective.c_str());
  Scene scene = load_scene(s.scene_file);
  log_line("Scene: %zu triangles, %zu spheres, %zu lights, %zu materials (%s)", scene.tris.size(), scene.spheres.size(),
           scene.lights.size(), scene.materials.size(), scene.features.describe().c_str());
  if (s.environment) {
    const Vec3 m = s.environment->mean_radiance();
    log_line("Environment map: %s, %d x %d, mean radiance %.4g %.4g %.4g, %s sampling", s.env_map.c_str(), s.environment->width(),
             s.environment->height(), m.x, m.y, m.z, env_sampling_name(s.env_sampling));
  }
  bool lit = scene.features.emissive_geometry || (s.environment && any_positive(s.environment->mean_radiance()));
  for (const Light& L : scene.lights) lit = lit || any_positive(L.radiance);
  if (s.mode == RenderMode::Path && !lit)
    warn(s.scene_file + ": the scene has no light (none in the file, no emissive surface) and " +
         (s.environment ? "its environment map is black" : "no environment map") + ": the image is black");

  Renderer renderer(scene, s);
  for (uint32_t m : renderer.resources().facing_away_emitters())
    warn(s.scene_file + ": emitter '" + scene.materials[m].name + "' faces away from everything it could light: the light " +
         "leaving its front (counter-clockwise) side meets a surface right away or leaves the scene; its back faces the scene. " +
         "It emits from its front only because of --one-sided-emitters: drop it, or reverse the winding");
  log_line("Stages: %s", renderer.build_stats().kernels.c_str());
  Progress prog(!s.quiet && s.progress, ::isatty(2));
  std::string csv = "seconds,spp,rays,rmse,relmse,mae,converged_fraction\n";
  PassFn on_pass;
  const RgbImage& reference = in.reference;
  const bool progressive = !reference.px.empty() || s.time_budget > 0;
  if (progressive) {
    on_pass = [&](const PassReport& rep, const RgbImage& img) {
      if (reference.px.empty()) return true;
      ImageError e = image_error(img, reference);
      char row[256];
      std::snprintf(row, sizeof row, "%.4f,%u,%llu,%.6e,%.6e,%.6e,%.4f\n", rep.seconds, rep.spp, (unsigned long long)rep.rays, e.rmse,
                    e.relmse, e.mae, rep.converged);
      csv += row;
      return !(s.target_error > 0 && e.relmse <= s.target_error);
    };
  }
  RenderControl control;
  control.cluster = cluster;
  control.stop = &g_stop;
  control.checkpoint_every = s.checkpoint_every;
  control.key = in.key;
  if (!s.resume.empty()) {
    control.resume = &in.resumed;
    log_line("Resuming from %s: %.1f s of rendering done", s.resume.c_str(), in.resumed.seconds);
  }
  CheckpointWriter writer{s.checkpoint, s.checkpoint_every};
  if (!s.resume.empty() && s.resume == s.checkpoint) writer.have_good = true, writer.good_seconds = in.resumed.seconds;
  if (!s.checkpoint.empty()) control.checkpoint = [&](const RenderState& st) { writer(st); };
  RenderOutput out = renderer.render([&](size_t d, size_t t, uint64_t rays) { prog.update(d, t, rays); }, on_pass, &control);
  prog.finish();
  if (control.stopped) {
    warn(std::string("stopped by ") +
         (g_signal == SIGINT    ? "SIGINT"
          : g_signal == SIGTERM ? "SIGTERM"
                                : "a stop request") +
         ": the image holds the work done" + (s.checkpoint.empty() ? "" : "; --resume " + s.checkpoint + " continues it"));
  }
  log_report(s, out, progressive, reference);
  if (!root) return 0;

  const int status = control.stopped ? (g_signal ? 128 + int(g_signal) : 1) : 0;
  const std::string failed = write_outputs(cli, s, out, csv, cluster);
  if (!failed.empty()) {
    std::string msg = std::string(control.stopped ? "the render stopped, and " : "the render finished, but ") + failed;
    if (!s.checkpoint.empty())
      msg += writer.have_good
                 ? "; its work is saved in " + s.checkpoint + ": --resume " + s.checkpoint + " with the same command writes the outputs"
                 : "; no checkpoint was written either: the work is lost";
    std::fflush(stdout);
    std::fprintf(stderr, "pathtracer: error: %s\n", msg.c_str());
    return status ? status : 1;
  }
  if (control.stopped) return status;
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
  [[maybe_unused]] bool every_rank_knows = false;
  try {
    rc = run(argc, argv, cluster);
  } catch (const RanksDisagree& e) {
    every_rank_knows = true;
    if (who.empty()) std::fprintf(stderr, "pathtracer: error: %s\n", e.what());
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
  if (rc != 0 && rc < 128 && !every_rank_knows) mpi.abort(rc);
#endif
  return rc;
}
