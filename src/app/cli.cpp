#include "app/cli.hpp"

#include "app/config_file.hpp"
#include "core/error.hpp"

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <sstream>
#include <thread>
#include <unistd.h>

namespace pt {

namespace {

constexpr long long kMaxSpp = 1LL << 30;
constexpr long long kMaxSize = 1LL << 20;

/// "[lo, hi]" for messages.
std::string range_text(double lo, double hi) {
  auto num = [](double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.10g", v);
    return std::string(b);
  };
  return "[" + num(lo) + ", " + num(hi) + "]";
}

/// Every value is checked as text before CLI11 converts it, so that a bad value is named with the
/// flag and the range it must lie in (CLI11 prefixes the option's name).
CLI::Validator integer_in(long long lo, long long hi) {
  return CLI::Validator(
      [lo, hi](std::string& v) -> std::string {
        char* end = nullptr;
        errno = 0;
        const long long x = std::strtoll(v.c_str(), &end, 10);
        if (end == v.c_str() || *end || errno == ERANGE) return "expected an integer, got '" + v + "'";
        if (x < lo || x > hi) return v + " is out of range " + range_text(double(lo), double(hi));
        return "";
      },
      "");
}

CLI::Validator real_in(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& v) -> std::string {
        char* end = nullptr;
        const double x = std::strtod(v.c_str(), &end);
        if (end == v.c_str() || *end || !std::isfinite(x)) return "expected a number, got '" + v + "'";
        if (x < lo || x > hi) return v + " is out of range " + range_text(lo, hi);
        return "";
      },
      "");
}

/// The names a choice flag takes and the value each binds; a value may have several names (the
/// first is the one error messages list).
template <class E>
using Choices = std::vector<std::pair<std::string, E>>;

/// "a, b or c": the first name of each value of a choice.
template <class E>
std::string listed_names(const Choices<E>& names) {
  std::vector<std::string> firsts;
  for (size_t i = 0; i < names.size(); ++i) {
    bool seen = false;
    for (size_t j = 0; j < i; ++j) seen = seen || names[j].second == names[i].second;
    if (!seen) firsts.push_back(names[i].first);
  }
  std::string out;
  for (size_t i = 0; i < firsts.size(); ++i) out += (i == 0 ? "" : i + 1 == firsts.size() ? " or " : ", ") + firsts[i];
  return out;
}

/// Binds a choice flag to its variable through CLI11's CheckedTransformer over `names`. A check
/// before it refuses anything not named, listing the names (CLI11's own message reads "{a->0,b->1}
/// OR {0,1}", and it would take the numbers too), and keeps the name as typed in `typed` under the
/// option's configuration key: the transformer stores the number, and the Settings line and
/// pt:settings show the name (typed_config).
template <class E>
CLI::Option* add_choice(CLI::App& app, const std::string& flag, E& target, const Choices<E>& names, const std::string& help,
                        std::map<std::string, std::string>& typed) {
  CLI::Option* opt = app.add_option(flag, target, help);
  const std::string key = opt->get_single_name();
  std::map<std::string, E> map(names.begin(), names.end());
  opt->transform(CLI::CheckedTransformer(map).description(""));
  // transform() puts a validator first: this check runs before the transformer.
  opt->transform(CLI::Validator(
      [names, key, &typed](std::string& v) -> std::string {
        for (const auto& n : names)
          if (n.first == v) {
            typed[key] = v;
            return "";
          }
        return "expected " + listed_names(names) + ", got '" + v + "'";
      },
      ""));
  return opt;
}

/// app.config_to_str's lines with each choice's value as typed (the transformer left a number).
std::string typed_config(const std::string& config, const std::map<std::string, std::string>& typed) {
  std::string out, line;
  for (char ch : config + "\n") {
    if (ch != '\n') {
      line += ch;
      continue;
    }
    const size_t eq = line.find('=');
    const auto it = eq == std::string::npos ? typed.end() : typed.find(line.substr(0, eq));
    if (it != typed.end()) line = it->first + "=\"" + it->second + "\"";
    if (!line.empty()) out += line + "\n";
    line.clear();
  }
  return out;
}

/// Help lines as "-s, --spp INT", descriptions wrapped to fit 110 columns.
class HelpFormatter : public CLI::Formatter {
 public:
  static constexpr size_t kNameColumn = 34, kWidth = 110;
  HelpFormatter() { column_width(kNameColumn); }
  std::string make_option_name(const CLI::Option* opt, bool positional) const override {
    if (positional) return opt->get_name(true, false);
    std::string out;
    for (const std::string& n : opt->get_snames()) out += (out.empty() ? "-" : ", -") + n;
    for (const std::string& n : opt->get_lnames()) out += (out.empty() ? "--" : ", --") + n;
    return out;
  }
  std::string make_option_opts(const CLI::Option* opt) const override {
    return opt->get_type_size() != 0 && !opt->get_type_name().empty() ? " " + opt->get_type_name() : "";
  }
  std::string make_option_desc(const CLI::Option* opt) const override {
    // CLI11 indents what follows a newline to the description column.
    std::string out, word, line;
    for (char ch : opt->get_description() + " ") {
      if (ch != ' ') {
        word += ch;
        continue;
      }
      if (!line.empty() && line.size() + 1 + word.size() > kWidth - kNameColumn - 2) {
        out += line + "\n";
        line.clear();
      }
      line += (line.empty() ? "" : " ") + word;
      word.clear();
    }
    return out + line;
  }
};

/// Values as parsed, before they are turned into RenderSettings.
struct FlagValues {
  long long bvh_level = 0, spp = 1, light_samples = 1, threads = 0, max_depth = 1, min_depth = 0, accumulate = 1, rr_depth = 4, seed = 0;
  double lens_radius = 0, focal_distance = 4.7, time_budget = 0, target_error = 0, vfov = 0, exposure = 0;
  std::string serve, serve_maps;
  std::vector<long long> size, cell;
  std::vector<std::string> adaptive;  // N TOL, checked as a pair
  std::vector<double> look_from, look_at, up;
  std::string rr = "auto";
  /// --packets: camera rays only, the light samples of camera hits too, or none.
  enum class Packets { camera, camera_shadow, off } packets = Packets::camera;
  Tonemap tonemap = Tonemap::Srgb;
  ExrPixel exr_pixel = ExrPixel::Float;
  std::map<std::string, std::string> typed_choices;  ///< add_choice: each choice's value as typed
  bool hemisphere = false, file_camera = false, quiet = false, no_progress = false, generic = false, help = false;
  std::string config;
};

/// Declares every option on app, bound to raw and to the settings' strings.
void declare(CLI::App& app, FlagValues& r, RenderSettings& s) {
  app.set_help_flag();  // -h is handled below, so that it needs no scene file
  app.formatter(std::make_shared<HelpFormatter>());
  app.option_defaults()->always_capture_default(false)->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);  // a repeated flag: the last wins

  const char* course = "Course flags (UC Berkeley CS184 PathTracer)";
  app.add_option("-s,--spp", r.spp, "camera rays per pixel (default 1; the maximum with -a; the mean with --allocate error)")
      ->check(integer_in(1, kMaxSpp))->group(course);
  app.add_option("-l,--light-samples", r.light_samples, "samples per area light (default 1)")->check(integer_in(1, 1 << 16))->group(course);
  app.add_option("-t", r.threads, "render threads (default: all hardware threads)")->check(integer_in(1, 4096))->group(course);
  app.add_option("-m,--max-depth", r.max_depth, "maximum ray depth (default 1)")->check(integer_in(0, 1 << 20))->group(course);
  app.add_option("-o", r.accumulate, "1: accumulate every bounce up to -m (default); 0: only the m-th bounce")
      ->check(integer_in(0, 1))->group(course);
  app.add_option("-e,--env", s.env_map, "environment light: a latitude-longitude map, OpenEXR (.exr) or Radiance (.hdr)")
      ->type_name("PATH")->group(course);
  app.add_option("-b", r.lens_radius, "lens radius (default 0: pinhole)")->check(real_in(0, 1e30))->group(course);
  app.add_option("-d", r.focal_distance, "focal distance (default 4.7)")->check(real_in(1e-30, 1e30))->group(course);
  app.add_option("-f", s.output, "output file: PNG, or .jpg (tone-mapped), or .exr (linear radiance); renders without a window")
      ->type_name("FILE")->group(course);
  app.add_option("-r", r.size, "output size (default 800 600)")->expected(2)->allow_extra_args(false)->type_name("W H")
      ->check(integer_in(1, kMaxSize))->group(course);
  app.add_option("-c", s.camera.settings_file, "camera settings file (the course's six-line format)")->type_name("FILE")->group(course);
  app.add_option("-a", r.adaptive, "adaptive sampling: batches of N samples, stop when 1.96 sigma/sqrt(n) <= TOL mean")
      ->expected(2)->allow_extra_args(false)->type_name("N TOL")->group(course);
  app.add_flag("-H", r.hemisphere, "direct light by uniform hemisphere sampling (default: light importance sampling)")->group(course);
  app.add_option("-p,--cell", r.cell, "render only that cell of the image")->expected(4)->allow_extra_args(false)->type_name("X Y DX DY")
      ->check(integer_in(0, kMaxSize))->group(course);
  app.add_flag("-h,--help", r.help, "this text")->group(course);

  const char* lng = "Long options";
  auto& typed = r.typed_choices;
  add_choice(app, "--mode", s.mode,
             Choices<RenderMode>{{"path", RenderMode::Path}, {"normals", RenderMode::Normals}, {"bvh-cost", RenderMode::BvhCost},
                                 {"bvh-boxes", RenderMode::BvhBoxes}},
             "what to render: path (default), normals, bvh-cost, or bvh-boxes (the boxes of the BVH's nodes at --bvh-level "
             "over the normals)",
             typed)
      ->type_name("MODE")->group(lng);
  app.add_option("--bvh-level", r.bvh_level, "the tree depth --mode bvh-boxes draws (default 0: the root's box)")
      ->check(integer_in(0, 64))->type_name("K")->group(lng);
  add_choice(app, "--integrator", s.wavefront, Choices<bool>{{"wavefront", true}, {"path", false}},
             "wavefront stages (default) or the per-path baseline loop", typed)
      ->type_name("wavefront|path")->group(lng);
  app.add_option("--min-depth", r.min_depth, "record bounces N to -m only (with -o 1): 1 leaves out the emission seen "
                                              "directly, 2 gives indirect light only")
      ->check(integer_in(0, 1 << 20))->type_name("N")->group(lng);
  app.add_option("--rr", r.rr, "Russian roulette: by the square root of the path throughput (auto, default), off, or a fixed "
                               "termination probability P in [0, 1) (the course used 0.35)")
      ->type_name("auto|off|P")->group(lng);
  app.add_option("--rr-depth", r.rr_depth, "bounces before throughput roulette starts (default 4)")
      ->check(integer_in(1, 1 << 20))->group(lng);
  app.add_option("--seed", r.seed, "random seed (default 0)")->check(integer_in(0, std::numeric_limits<long long>::max()))->group(lng);
  const Choices<bool> on_off{{"on", true}, {"off", false}};
  add_choice(app, "--mis", s.mis, on_off, "combine light and BSDF sampling by the power heuristic (default on; with -H there is no MIS)",
             typed)
      ->type_name("on|off")->group(lng);
  add_choice(app, "--filter", s.filter,
             Choices<PixelFilter>{{"box", PixelFilter::Box}, {"bh", PixelFilter::BlackmanHarris},
                                  {"blackman-harris", PixelFilter::BlackmanHarris}},
             "pixel filter: box (the course's, default) or Blackman-Harris 1.5 px", typed)
      ->type_name("box|bh")->group(lng);
  add_choice(app, "--sampler", s.sampler, Choices<SamplerKind>{{"sobol", SamplerKind::Sobol}, {"random", SamplerKind::Random}},
             "Owen-scrambled Sobol per pixel (default) or independent numbers", typed)
      ->type_name("sobol|random")->group(lng);
  add_choice(app, "--area-sampling", s.area_product, Choices<bool>{{"product", true}, {"uniform", false}},
             "points on area lights: by a bilinear density fitted to the light's cosines and distances at its corners "
             "(default), or uniform in area (the course's)",
             typed)
      ->type_name("product|uniform")->group(lng);
  add_choice(app, "--point-falloff", s.point_falloff,
             Choices<PointFalloff>{{"file", PointFalloff::File}, {"inverse-square", PointFalloff::InverseSquare},
                                   {"none", PointFalloff::None}},
             "point lights: intensity over the file's COLLADA attenuation (default; 1/d^2 where it gives none), over d^2, "
             "or no falloff (the course's renderer)",
             typed)
      ->type_name("file|inverse-square|none")->group(lng);
  app.add_flag("--one-sided-emitters", s.one_sided_emitters, "OBJ Ke surfaces emit from their front (counter-clockwise) "
                                                            "side only (default: both sides, as Blender and Cycles do)")
      ->group(lng);
  add_choice(app, "--accel", s.accel,
             Choices<AccelChoice>{{"sah", AccelChoice::Sah}, {"median", AccelChoice::Median}, {"mean", AccelChoice::Mean},
                                  {"none", AccelChoice::None}},
             "the ray queries' structure: a BVH split by SAH (default), at the object median, at the centroids' mean along "
             "their axis of greatest variance, or none (every ray against every primitive)",
             typed)
      ->type_name("sah|median|mean|none")->group(lng);
  add_choice(app, "--microfacet-sampling", s.microfacet_sampling,
             Choices<MicrofacetSampling>{{"visible", MicrofacetSampling::Visible}, {"normals", MicrofacetSampling::Normals}},
             "conductor normals drawn from those visible from the viewer (default) or from D(m) cos(theta_m) (the course's)",
             typed)
      ->type_name("visible|normals")->group(lng);
  add_choice(app, "--allocate", s.allocate_error, Choices<bool>{{"uniform", false}, {"error", true}},
             "where the samples go: -s in every pixel (default), or -s per pixel on average, placed in rounds of doubling "
             "budgets by each pixel's estimated relative error (writes the _rate.png sample-rate image)",
             typed)
      ->type_name("uniform|error")->group(lng);
  app.add_option("--exposure", r.exposure, "PNG and JPEG outputs: radiance times 2^STOPS before the tone map (default 0)")
      ->check(real_in(-64, 64))->type_name("STOPS")->group(lng);
  app.add_option("--serve", r.serve, "a live viewer in the browser on [HOST:]PORT (HOST 127.0.0.1 unless given; PORT 0: any "
                                     "free port): the URL with its token is printed")
      ->type_name("[HOST:]PORT")->group(lng);
  app.add_option("--serve-maps", r.serve_maps, "environment maps the viewer offers besides -e, separated by commas")
      ->type_name("MAP,MAP")->group(lng);
  add_choice(app, "--tonemap", r.tonemap, Choices<Tonemap>{{"srgb", Tonemap::Srgb}, {"cs184", Tonemap::Cs184}}, "PNG tone map (default srgb)",
             typed)
      ->type_name("srgb|cs184")->group(lng);
  app.add_option("--hdr", s.hdr_output, "also write the linear radiance, as OpenEXR (.exr) or else PFM")
      ->type_name("FILE.pfm|FILE.exr")->group(lng);
  add_choice(app, "--exr-pixel", r.exr_pixel, Choices<ExrPixel>{{"float", ExrPixel::Float}, {"half", ExrPixel::Half}},
             "what .exr outputs store: 32-bit float (default) or half", typed)
      ->type_name("float|half")->group(lng);
  add_choice(app, "--env-sampling", s.env_sampling, Choices<EnvSampling>{{"importance", EnvSampling::Importance}, {"uniform", EnvSampling::Uniform}},
             "environment light samples: by the map's luminance times sin(theta) (default), or uniform over the sphere (the "
             "course's first step)",
             typed)
      ->type_name("importance|uniform")->group(lng);
  app.add_option("--checkpoint", s.checkpoint, "write the completed work to FILE (atomically) every --checkpoint-every "
                                              "seconds and on SIGINT/SIGTERM, for --resume")
      ->type_name("FILE")->group(lng);
  app.add_option("--checkpoint-every", s.checkpoint_every, "seconds between checkpoints (default 60)")
      ->check(real_in(0.001, 1e9))->type_name("SECONDS")->group(lng);
  app.add_option("--resume", s.resume, "continue the render a checkpoint holds (same scene and settings; any -t, any ranks)")
      ->type_name("FILE")->group(lng);
  app.add_option("--stats-json", s.stats_json, "write the settings, counters and timings as JSON")->type_name("FILE")->group(lng);
  app.add_flag("--file-camera", r.file_camera, "use the .dae camera as written (default: the course framing)")->group(lng);
  app.add_option("--look-from", r.look_from, "camera position (with --look-at)")->expected(3)->allow_extra_args(false)->type_name("X Y Z")
      ->check(real_in(-1e30, 1e30))->group(lng);
  app.add_option("--look-at", r.look_at, "camera target (with --look-from)")->expected(3)->allow_extra_args(false)->type_name("X Y Z")
      ->check(real_in(-1e30, 1e30))->group(lng);
  app.add_option("--up", r.up, "camera up direction (default 0 1 0)")->expected(3)->allow_extra_args(false)->type_name("X Y Z")->check(real_in(-1e30, 1e30))->group(lng);
  app.add_option("--vfov", r.vfov, "vertical field of view in degrees")->check(real_in(1e-3, 179.9))->type_name("DEG")->group(lng);
  app.add_flag("--generic-kernels", r.generic, "no kernel specialization (benchmarks what it saves)")->group(lng);
  using Packets = FlagValues::Packets;
  add_choice(app, "--packets", r.packets,
             Choices<Packets>{{"on", Packets::camera}, {"camera", Packets::camera}, {"camera+shadow", Packets::camera_shadow},
                              {"off", Packets::off}},
             "coherent 16-ray packets for camera rays (on = camera, default) and, with camera+shadow, the light samples of "
             "camera hits",
             typed)
      ->type_name("on|camera+shadow|off")->group(lng);
  add_choice(app, "--streams", s.streams, Choices<StreamMode>(stream_mode_names().begin(), stream_mode_names().end()), "incoherent rays traced 16 at a time, interleaved (on), one at a time (off), by "
                                         "rule (rule, default: by the tree's size, how far apart the rays start and how deep the "
                                         "first walks go), or by timing both "
                                         "during the render (tuned); "
                                         "the answers are the same", typed)
      ->type_name("rule|tuned|on|off")->group(lng);
  app.add_option("--reference", s.reference, "reference image: report error after each pass")->type_name("REF.pfm")->group(lng);
  app.add_option("--error-log", s.error_log, "rows of seconds, spp, rays, RMSE, relMSE, MAE, converged fraction")
      ->type_name("FILE.csv")->group(lng);
  app.add_option("--time", r.time_budget, "stop after the pass that reaches this wall-clock budget")
      ->check(real_in(1e-3, 1e9))->type_name("SECONDS")->group(lng);
  app.add_option("--target-error", r.target_error, "stop when relMSE against --reference reaches E")
      ->check(real_in(1e-12, 1e9))->type_name("E")->group(lng);
  app.add_flag("--quiet", r.quiet, "no log lines and no progress")->group(lng);
  app.add_flag("--no-progress", r.no_progress, "log lines but no progress bar")->group(lng);
  app.add_option("--config", r.config, "read options from a TOML file (key = value, long names or the course's letters: "
                                       "spp = 64, r = [480, 360]); the command line wins")
      ->type_name("FILE")->configurable(false)->group(lng);

  app.add_option("scene", s.scene_file, "the scene: COLLADA (.dae) or OBJ (.obj)")->type_name("SCENE");
}

/// A number such as -1 or -2.5e3 is a value, not an option.
bool is_number(const std::string& t) {
  if (t.empty()) return false;
  char* end = nullptr;
  std::strtod(t.c_str(), &end);
  return end != t.c_str() && *end == 0;
}
bool looks_like_option(const std::string& t) { return t.size() > 1 && t[0] == '-' && !is_number(t); }

/// Optimal string alignment distance (Damerau-Levenshtein with adjacent transpositions).
size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1, 0));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i)
    for (size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] != b[j - 1])});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

/// " (did you mean --sampler?)" for the option nearest to `typed` (names without dashes), or "".
std::string suggestion(const CLI::App& app, std::string typed, const char* dashes_long, const char* dashes_short) {
  while (!typed.empty() && typed[0] == '-') typed.erase(0, 1);
  typed = typed.substr(0, typed.find('='));
  std::string best;
  size_t best_d = std::string::npos;
  for (const CLI::Option* o : app.get_options()) {
    for (const std::string& n : o->get_lnames()) {
      const size_t d = edit_distance(typed, n);
      if (d < best_d) best_d = d, best = dashes_long + n;
    }
    for (const std::string& n : o->get_snames()) {
      const size_t d = edit_distance(typed, n);
      if (d < best_d) best_d = d, best = dashes_short + n;
    }
  }
  // Near enough to be a slip: at most a third of the word (and 2 edits) away.
  if (best.empty() || best_d > std::max<size_t>(1, std::min<size_t>(2, typed.size() / 3))) return "";
  return "; did you mean " + best + "?";
}

const CLI::Option* find_option(const CLI::App& app, const std::string& name) {
  for (const CLI::Option* o : app.get_options())
    if (o->check_name(name)) return o;
  return nullptr;
}

/// How the options were typed: CLI11 names an option by its long name ("--spp"); a message says
/// the flag the user typed ("-s").
using TypedNames = std::vector<std::pair<const CLI::Option*, std::string>>;

/// Checks the words before CLI11 sees them: every option exists (else the nearest is suggested),
/// has all its values ("-r 320" is short of H), and at most one scene file is given. `where` is
/// prefixed to messages ("render.toml:3: ").
void scan_args(const CLI::App& app, const std::vector<std::string>& args, TypedNames& typed, const std::string& where) {
  std::vector<std::string> positional;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& t = args[i];
    if (t == "--") {
      positional.insert(positional.end(), args.begin() + long(i) + 1, args.end());
      break;
    }
    if (!looks_like_option(t)) {
      positional.push_back(t);
      continue;
    }
    const bool lng = t.compare(0, 2, "--") == 0;
    const std::string name = lng ? t.substr(0, t.find('=')) : t.substr(0, 2);
    const CLI::Option* o = find_option(app, name);
    if (!o || o->get_name(true, false) == "scene")
      throw InputError(where + "unknown option '" + t + "'" + suggestion(app, t, "--", "-") + " (see --help)");
    typed.emplace_back(o, name);
    const size_t want = size_t(std::max(0, o->get_items_expected_max()));
    size_t got = 0;
    if (lng && t.find('=') != std::string::npos) got = 1;
    else if (!lng && t.size() > 2) {
      if (want == 0) throw InputError(where + "unknown option '" + t + "'" + suggestion(app, t, "--", "-") + " (see --help)");
      got = 1;  // -s4
    }
    if (want == 0) continue;
    std::string seen;
    while (got < want && i + 1 < args.size() && !looks_like_option(args[i + 1]) && args[i + 1] != "--") {
      seen += (seen.empty() ? "'" : ", '") + args[++i] + "'";
      ++got;
    }
    if (got < want) {
      const std::string type = o->get_type_name().empty() ? "" : " (" + o->get_type_name() + ")";
      throw InputError(where + name + ": expected " + std::to_string(want) + (want == 1 ? " value" : " values") + type + ", got " +
                       (got == 0 ? std::string("none") : std::to_string(got) + ": " + seen) + " (see --help)");
    }
  }
  if (positional.size() > 1) {
    std::string list;
    for (const std::string& p : positional) list += (list.empty() ? "'" : ", '") + p + "'";
    throw InputError(where + "one scene file is rendered at a time, got " + std::to_string(positional.size()) + ": " + list +
                     " (is a flag's value missing, or one too many?)");
  }
}

/// CLI11's message with the option's name as the user typed it.
std::string as_typed(std::string msg, const TypedNames& typed) {
  for (auto it = typed.rbegin(); it != typed.rend(); ++it) {
    const std::string canon = it->first->get_name();
    if (msg.compare(0, canon.size() + 1, canon + ":") == 0) return it->second + msg.substr(canon.size());
  }
  return msg;
}

/// The arguments a --config file stands for, each line checked alone so that an error names it.
std::vector<std::string> config_args(const std::string& path) {
  require_regular_file(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(FileLoc{path, 0, ""}, std::string("cannot open config file: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  std::vector<std::string> out;
  for (const ConfigEntry& e : parse_config(ss.str(), path)) {
    const std::string where = path + ":" + std::to_string(e.line) + ": ";
    const std::string flag = (e.key.size() == 1 ? "-" : "--") + e.key;
    CLI::App app("pathtracer", "pathtracer");
    FlagValues r;
    RenderSettings s;
    declare(app, r, s);
    const CLI::Option* o = find_option(app, flag);
    if (!o || e.key == "config" || e.key == "scene")
      throw InputError(where + "unknown key '" + e.key + "'" + (e.key == "scene" ? " (the scene is given on the command line)" : suggestion(app, e.key, "", "")));
    std::vector<std::string> line;
    if (o->get_items_expected_max() == 0) {
      if (!e.is_bool) throw InputError(where + e.key + " is a switch: true or false, got '" + e.values[0] + "'");
      if (e.values[0] == "true") line.push_back(flag);
    } else {
      line.push_back(flag);
      line.insert(line.end(), e.values.begin(), e.values.end());
    }
    TypedNames typed;
    scan_args(app, line, typed, where);
    std::vector<std::string> rev(line.rbegin(), line.rend());
    try {
      app.parse(rev);
    } catch (const CLI::ParseError& err) {
      throw InputError(where + as_typed(err.what(), {{o, e.key}}));
    }
    out.insert(out.end(), line.begin(), line.end());
  }
  return out;
}

/// The path's extension, lower case, without the dot ("" when it has none).
std::string extension_of(const std::string& path) {
  const size_t slash = path.find_last_of('/'), dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string e = path.substr(dot + 1);
  for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

/// Refuses a path whose extension is none of `exts`; `formats` lists them for the message.
void require_extension(const char* flag, const std::string& path, std::initializer_list<const char*> exts, const char* formats) {
  if (path.empty()) return;
  const std::string e = extension_of(path);
  for (const char* x : exts)
    if (e == x) return;
  throw InputError(std::string(flag) + " " + path + ": " + (e.empty() ? "the name has no extension" : "'." + e + "' names no such format") +
                   "; " + formats);
}

std::string join_config(const std::string& toml) {
  std::string out, line;
  for (char ch : toml + "\n") {
    if (ch != '\n') {
      line += ch;
      continue;
    }
    if (!line.empty() && line[0] != '#') out += (out.empty() ? "" : " ") + line;
    line.clear();
  }
  return out;
}

Vec3 vec3_of(const std::vector<double>& v) { return Vec3(float(v[0]), float(v[1]), float(v[2])); }

}  // namespace

std::vector<std::vector<std::string>> option_groups(const std::vector<std::string>& args) {
  CLI::App app("pathtracer", "pathtracer");
  FlagValues r;
  RenderSettings s;
  declare(app, r, s);
  TypedNames typed;
  scan_args(app, args, typed, "");
  std::vector<std::vector<std::string>> out;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& t = args[i];
    if (!looks_like_option(t)) {
      out.push_back({t});
      continue;
    }
    const bool lng = t.compare(0, 2, "--") == 0;
    const CLI::Option* o = find_option(app, lng ? t.substr(0, t.find('=')) : t.substr(0, 2));
    size_t want = size_t(std::max(0, o->get_items_expected_max()));
    if ((lng && t.find('=') != std::string::npos) || (!lng && t.size() > 2)) want = want ? want - 1 : 0;
    std::vector<std::string> g{t};
    for (size_t k = 0; k < want && i + 1 < args.size(); ++k) g.push_back(args[++i]);
    out.push_back(g);
  }
  return out;
}

std::string usage_text() {
  CLI::App app("pathtracer: a CPU path tracer for the UC Berkeley CS184 scenes (COLLADA) and OBJ/MTL", "pathtracer");
  FlagValues r;
  RenderSettings s;
  declare(app, r, s);
  return app.help();
}

CliResult parse_cli(const std::vector<std::string>& args) {
  CliResult res;
  RenderSettings& s = res.settings;
  FlagValues r;
  CLI::App app("pathtracer", "pathtracer");
  declare(app, r, s);
  for (const std::string& a : args)
    if (a == "-h" || a == "--help") {
      res.help = true;
      return res;
    }
  TypedNames typed;
  scan_args(app, args, typed, "");
  // --config FILE: its options go first, so that the command line's (the last of a repeated flag
  // wins) override them.
  std::vector<std::string> all;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--config" && i + 1 < args.size()) all = config_args(args[i + 1]);
    else if (args[i].compare(0, 9, "--config=") == 0) all = config_args(args[i].substr(9));
  }
  all.insert(all.end(), args.begin(), args.end());
  std::vector<std::string> rev(all.rbegin(), all.rend());  // CLI11 takes its arguments back to front
  try {
    app.parse(rev);
  } catch (const CLI::ParseError& e) {
    throw InputError(as_typed(e.what(), typed) + " (see --help)");
  }
  res.help = r.help;
  if (res.help) return res;

  auto given = [&](const char* name) { return app.get_option(name)->count() > 0; };
  s.spp = int(r.spp);
  s.light_samples = int(r.light_samples);
  s.threads = int(r.threads);
  s.max_depth = int(r.max_depth);
  s.min_depth = int(r.min_depth);
  if (s.min_depth > s.max_depth)
    throw InputError("--min-depth " + std::to_string(s.min_depth) + " is above -m " + std::to_string(s.max_depth) + ": nothing would be recorded");
  s.accumulate_bounces = r.accumulate > 0;
  s.lens_radius = float(r.lens_radius);
  s.focal_distance = float(r.focal_distance);
  if (!r.size.empty()) {
    s.width = int(r.size[0]);
    s.height = int(r.size[1]);
  }
  if (!r.adaptive.empty()) {
    std::string n = r.adaptive[0], tol = r.adaptive[1];
    std::string e = integer_in(1, kMaxSpp)(n);
    if (e.empty()) e = real_in(0, 1e30)(tol);
    if (!e.empty()) throw InputError("-a: " + e);
    s.adaptive = true;
    s.batch = int(std::strtoll(n.c_str(), nullptr, 10));
    s.tolerance = float(std::strtod(tol.c_str(), nullptr));
  }
  s.hemisphere = r.hemisphere;
  if (!r.cell.empty()) {
    if (r.cell[2] < 1 || r.cell[3] < 1) throw InputError("-p: the cell's DX and DY must be at least 1");
    s.has_cell = true;
    s.cell_x = int(r.cell[0]);
    s.cell_y = int(r.cell[1]);
    s.cell_w = int(r.cell[2]);
    s.cell_h = int(r.cell[3]);
  }
  s.bvh_level = int(r.bvh_level);
  if (given("--bvh-level") && s.mode != RenderMode::BvhBoxes) warn("--bvh-level does nothing without --mode bvh-boxes");
  if (s.mode == RenderMode::BvhBoxes && s.accel == AccelChoice::None)
    throw InputError("--mode bvh-boxes draws the BVH's boxes, and --accel none builds none: use sah, median or mean");
  if (r.rr == "auto" || r.rr == "throughput") s.rr = RouletteMode::Throughput;
  else if (r.rr == "off") s.rr = RouletteMode::Off;
  else {
    char* end = nullptr;
    const double p = std::strtod(r.rr.c_str(), &end);
    if (end == r.rr.c_str() || *end || !(p >= 0 && p < 1))
      throw InputError("--rr: expected auto, off or a termination probability in [0, 1), got '" + r.rr + "'");
    s.rr = RouletteMode::Fixed;
    s.rr_termination = float(p);
  }
  s.rr_min_depth = int(r.rr_depth);
  s.seed = uint64_t(r.seed);
  res.tonemap = r.tonemap;
  res.exr_pixel = r.exr_pixel;
  res.exposure = float(r.exposure);
  res.serve = r.serve;
  for (size_t at = 0; !r.serve_maps.empty() && at <= r.serve_maps.size();) {
    const size_t comma = std::min(r.serve_maps.find(',', at), r.serve_maps.size());
    if (comma > at) res.serve_maps.push_back(r.serve_maps.substr(at, comma - at));
    at = comma + 1;
  }
  for (const std::string& m : res.serve_maps) require_extension("--serve-maps", m, {"exr", "hdr"}, "environment maps are OpenEXR (.exr) or Radiance (.hdr) files");
  s.camera.file_camera = r.file_camera;
  if (!r.up.empty()) s.camera.up = vec3_of(r.up);
  s.camera.vfov = float(r.vfov);
  s.generic_kernels = r.generic;
  s.packets = r.packets != FlagValues::Packets::off;
  s.shadow_packets = r.packets == FlagValues::Packets::camera_shadow;
  s.time_budget = r.time_budget;
  s.target_error = r.target_error;
  s.quiet = r.quiet;
  s.progress = !r.no_progress;

  if (r.look_from.empty() != r.look_at.empty()) throw InputError("--look-from and --look-at go together");
  s.camera.has_look = !r.look_from.empty();
  if (s.camera.has_look) {
    s.camera.look_from = vec3_of(r.look_from);
    s.camera.look_at = vec3_of(r.look_at);
    if (glm::length(s.camera.look_at - s.camera.look_from) == 0.f) throw InputError("--look-from and --look-at must differ");
  }
  if (s.scene_file.empty()) throw InputError("no scene file given (see --help)");
  if (s.target_error > 0 && s.reference.empty()) throw InputError("--target-error needs --reference");
  if (!s.error_log.empty() && s.reference.empty()) throw InputError("--error-log needs --reference");
  // A time or error budget without -s: samples are limited by the budget alone.
  if ((s.time_budget > 0 || s.target_error > 0) && !given("-s")) s.spp = 1 << 20;
  if (s.threads == 0) s.threads = int(std::max(1u, std::thread::hardware_concurrency()));
  if (s.adaptive && s.batch > s.spp) s.batch = s.spp;
  if (s.adaptive && s.allocate_error) throw InputError("-a and --allocate error are two ways of placing samples: choose one");
  require_extension("-f", s.output, {"png", "jpg", "jpeg", "exr"}, "the image is written as PNG (.png), JPEG (.jpg, .jpeg) or OpenEXR (.exr)");
  require_extension("--hdr", s.hdr_output, {"pfm", "exr"}, "linear radiance is written as PFM (.pfm) or OpenEXR (.exr)");
  require_extension("-e", s.env_map, {"exr", "hdr"}, "environment maps are OpenEXR (.exr) or Radiance (.hdr) files");
  // Legal, but one of the two does nothing: said, not refused.
  if (s.hemisphere && given("--mis") && s.mis)
    warn("-H samples the hemisphere uniformly and takes no light samples, so --mis on has nothing to combine; it is ignored");
  if (given("--checkpoint-every") && s.checkpoint.empty()) warn("--checkpoint-every does nothing without --checkpoint FILE");
  if (given("--env-sampling") && s.env_map.empty()) warn("--env-sampling does nothing without -e MAP");
  res.effective = join_config(typed_config(app.config_to_str(false, false), r.typed_choices));
  return res;
}

void check_render_limits(const RenderSettings& s) {
  const double pixels = double(s.width) * double(s.height);
  // Film: 5 doubles + 1 count per pixel, plus a float RGB image and the 8-bit copy; the samples
  // taken and wanted and the active mask (all but -a); --allocate error adds 3 doubles of moments
  // and allocate_samples' rows.
  const double bytes = pixels * (5 * 8 + 4 + 12 + 3 + (s.adaptive ? 0 : 9) + (s.allocate_error ? 3 * 8 + 28 : 0));
  long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  const double mem = pages > 0 && page > 0 ? double(pages) * double(page) : 8.0 * (1ULL << 30);
  if (bytes > 0.5 * mem)
    throw InputError("resolution " + std::to_string(s.width) + "x" + std::to_string(s.height) + " needs " +
                     std::to_string(uint64_t(bytes / (1 << 20))) + " MiB of film, more than half of this machine's " +
                     std::to_string(uint64_t(mem / (1 << 20))) + " MiB");
  if (pixels * double(s.spp) > 1e15)
    throw InputError("-s " + std::to_string(s.spp) + " at " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                     " is more than 1e15 samples; refusing a render that cannot finish");
  if (s.has_cell && (s.cell_x >= s.width || s.cell_y >= s.height))
    throw InputError("-p " + std::to_string(s.cell_x) + " " + std::to_string(s.cell_y) + " " + std::to_string(s.cell_w) + " " +
                     std::to_string(s.cell_h) + ": the cell starts outside the " + std::to_string(s.width) + "x" +
                     std::to_string(s.height) + " image");
}

}  // namespace pt
