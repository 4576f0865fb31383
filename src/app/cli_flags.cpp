#include "app/cli_flags.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>

namespace pt::cli {

namespace {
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
}  // namespace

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

namespace {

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

}  // namespace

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

namespace {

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

/// The course's flags (UC Berkeley CS184 PathTracer).
void declare_course_flags(CLI::App& app, FlagValues& r, RenderSettings& s) {
  const char* course = "Course flags (UC Berkeley CS184 PathTracer)";
  app.add_option("-s,--spp", r.spp, "camera rays per pixel (default 1; the maximum with -a; the mean with --allocate error)")
      ->check(integer_in(1, kMaxSpp))
      ->group(course);
  app.add_option("-l,--light-samples", r.light_samples, "samples per area light (default 1)")->check(integer_in(1, 1 << 16))->group(course);
  app.add_option("-t", r.threads, "render threads (default: all hardware threads)")->check(integer_in(1, 4096))->group(course);
  app.add_option("-m,--max-depth", r.max_depth, "maximum ray depth (default 1)")->check(integer_in(0, 1 << 20))->group(course);
  app.add_option("-o", r.accumulate, "1: accumulate every bounce up to -m (default); 0: only the m-th bounce")
      ->check(integer_in(0, 1))
      ->group(course);
  app.add_option("-e,--env", s.env_map, "environment light: a latitude-longitude map, OpenEXR (.exr) or Radiance (.hdr)")
      ->type_name("PATH")
      ->group(course);
  app.add_option("-b", r.lens_radius, "lens radius (default 0: pinhole)")->check(real_in(0, 1e30))->group(course);
  app.add_option("-d", r.focal_distance, "focal distance (default 4.7)")->check(real_in(1e-30, 1e30))->group(course);
  app.add_option("-f", s.output, "output file: PNG, or .jpg (tone-mapped), or .exr (linear radiance); renders without a window")
      ->type_name("FILE")
      ->group(course);
  app.add_option("-r", r.size, "output size (default 800 600)")
      ->expected(2)
      ->allow_extra_args(false)
      ->type_name("W H")
      ->check(integer_in(1, kMaxSize))
      ->group(course);
  app.add_option("-c", s.camera.settings_file, "camera settings file (the course's six-line format)")->type_name("FILE")->group(course);
  app.add_option("-a", r.adaptive, "adaptive sampling: batches of N samples, stop when 1.96 sigma/sqrt(n) <= TOL mean")
      ->expected(2)
      ->allow_extra_args(false)
      ->type_name("N TOL")
      ->group(course);
  app.add_flag("-H", r.hemisphere, "direct light by uniform hemisphere sampling (default: light importance sampling)")->group(course);
  app.add_option("-p,--cell", r.cell, "render only that cell of the image")
      ->expected(4)
      ->allow_extra_args(false)
      ->type_name("X Y DX DY")
      ->check(integer_in(0, kMaxSize))
      ->group(course);
  app.add_flag("-h,--help", r.help, "this text")->group(course);
}

/// Long options: what is rendered and how light is sampled.
void declare_transport_options(CLI::App& app, FlagValues& r, RenderSettings& s, const char* lng) {
  auto& typed = r.typed_choices;
  add_choice(app, "--mode", s.mode,
             Choices<RenderMode>{{"path", RenderMode::Path},
                                 {"normals", RenderMode::Normals},
                                 {"bvh-cost", RenderMode::BvhCost},
                                 {"bvh-boxes", RenderMode::BvhBoxes}},
             "what to render: path (default), normals, bvh-cost, or bvh-boxes (the boxes of the BVH's nodes at --bvh-level "
             "over the normals)",
             typed)
      ->type_name("MODE")
      ->group(lng);
  app.add_option("--bvh-level", r.bvh_level, "the tree depth --mode bvh-boxes draws (default 0: the root's box)")
      ->check(integer_in(0, 64))
      ->type_name("K")
      ->group(lng);
  add_choice(app, "--integrator", s.wavefront, Choices<bool>{{"wavefront", true}, {"path", false}},
             "wavefront stages (default) or the per-path baseline loop", typed)
      ->type_name("wavefront|path")
      ->group(lng);
  app.add_option("--min-depth", r.min_depth,
                 "record bounces N to -m only (with -o 1): 1 leaves out the emission seen "
                 "directly, 2 gives indirect light only")
      ->check(integer_in(0, 1 << 20))
      ->type_name("N")
      ->group(lng);
  app.add_option("--rr", r.rr,
                 "Russian roulette: by the square root of the path throughput (auto, default), off, or a fixed "
                 "termination probability P in [0, 1) (the course used 0.35)")
      ->type_name("auto|off|P")
      ->group(lng);
  app.add_option("--rr-depth", r.rr_depth, "bounces before throughput roulette starts (default 4)")
      ->check(integer_in(1, 1 << 20))
      ->group(lng);
  app.add_option("--seed", r.seed, "random seed (default 0)")->check(integer_in(0, std::numeric_limits<long long>::max()))->group(lng);
  const Choices<bool> on_off{{"on", true}, {"off", false}};
  add_choice(app, "--mis", s.mis, on_off, "combine light and BSDF sampling by the power heuristic (default on; with -H there is no MIS)",
             typed)
      ->type_name("on|off")
      ->group(lng);
  add_choice(app, "--filter", s.filter,
             Choices<PixelFilter>{
                 {"box", PixelFilter::Box}, {"bh", PixelFilter::BlackmanHarris}, {"blackman-harris", PixelFilter::BlackmanHarris}},
             "pixel filter: box (the course's, default) or Blackman-Harris 1.5 px", typed)
      ->type_name("box|bh")
      ->group(lng);
  add_choice(app, "--sampler", s.sampler, Choices<SamplerKind>{{"sobol", SamplerKind::Sobol}, {"random", SamplerKind::Random}},
             "Owen-scrambled Sobol per pixel (default) or independent numbers", typed)
      ->type_name("sobol|random")
      ->group(lng);
  add_choice(app, "--area-sampling", s.area_product, Choices<bool>{{"product", true}, {"uniform", false}},
             "points on area lights: by a bilinear density fitted to the light's cosines and distances at its corners "
             "(default), or uniform in area (the course's)",
             typed)
      ->type_name("product|uniform")
      ->group(lng);
  add_choice(app, "--ambient-sampling", s.ambient_receiver, Choices<bool>{{"receiver", true}, {"sky", false}},
             "the ambient light's samples: cosine-weighted around the receiver's normal, folded into the sky (default), or "
             "around +Y",
             typed)
      ->type_name("receiver|sky")
      ->group(lng);
  app.add_option("--guide-specular", s.guide_specular,
                 "the probability that a diffuse bounce aims at a mirror, glass or refraction sphere, for their caustics "
                 "(default 0.25; 0: off)")
      ->check(real_in(0, 0.95))
      ->type_name("Q")
      ->group(lng);
  add_choice(
      app, "--point-falloff", s.point_falloff,
      Choices<PointFalloff>{{"file", PointFalloff::File}, {"inverse-square", PointFalloff::InverseSquare}, {"none", PointFalloff::None}},
      "point lights: intensity over the file's COLLADA attenuation (default; 1/d^2 where it gives none), over d^2, "
      "or no falloff (the course's renderer)",
      typed)
      ->type_name("file|inverse-square|none")
      ->group(lng);
  app.add_flag("--one-sided-emitters", s.one_sided_emitters,
               "OBJ Ke surfaces emit from their front (counter-clockwise) "
               "side only (default: both sides, as Blender and Cycles do)")
      ->group(lng);
  add_choice(app, "--accel", s.accel,
             Choices<AccelChoice>{
                 {"sah", AccelChoice::Sah}, {"median", AccelChoice::Median}, {"mean", AccelChoice::Mean}, {"none", AccelChoice::None}},
             "the ray queries' structure: a BVH split by SAH (default), at the object median, at the centroids' mean along "
             "their axis of greatest variance, or none (every ray against every primitive)",
             typed)
      ->type_name("sah|median|mean|none")
      ->group(lng);
  add_choice(app, "--microfacet-sampling", s.microfacet_sampling,
             Choices<MicrofacetSampling>{{"visible", MicrofacetSampling::Visible}, {"normals", MicrofacetSampling::Normals}},
             "conductor normals drawn from those visible from the viewer (default) or from D(m) cos(theta_m) (the course's)", typed)
      ->type_name("visible|normals")
      ->group(lng);
  add_choice(app, "--allocate", s.allocate_error, Choices<bool>{{"uniform", false}, {"error", true}},
             "where the samples go: -s in every pixel (default), or -s per pixel on average, placed in rounds of doubling "
             "budgets by each pixel's estimated relative error (writes the _rate.png sample-rate image)",
             typed)
      ->type_name("uniform|error")
      ->group(lng);
}

/// Long options: outputs, checkpoints, the camera, the kernels, stopping rules.
void declare_output_options(CLI::App& app, FlagValues& r, RenderSettings& s, const char* lng) {
  auto& typed = r.typed_choices;
  app.add_option("--exposure", r.exposure, "PNG and JPEG outputs: radiance times 2^STOPS before the tone map (default 0)")
      ->check(real_in(-64, 64))
      ->type_name("STOPS")
      ->group(lng);
  app.add_option("--serve", r.serve,
                 "a live viewer in the browser on [HOST:]PORT (HOST 127.0.0.1 unless given; PORT 0: any "
                 "free port): the URL with its token is printed")
      ->type_name("[HOST:]PORT")
      ->group(lng);
  app.add_option("--serve-maps", r.serve_maps, "environment maps the viewer offers besides -e, separated by commas")
      ->type_name("MAP,MAP")
      ->group(lng);
  add_choice(app, "--tonemap", r.tonemap, Choices<Tonemap>{{"srgb", Tonemap::Srgb}, {"cs184", Tonemap::Cs184}},
             "PNG tone map (default srgb)", typed)
      ->type_name("srgb|cs184")
      ->group(lng);
  app.add_option("--hdr", s.hdr_output, "also write the linear radiance, as OpenEXR (.exr) or else PFM")
      ->type_name("FILE.pfm|FILE.exr")
      ->group(lng);
  add_choice(app, "--exr-pixel", r.exr_pixel, Choices<ExrPixel>{{"float", ExrPixel::Float}, {"half", ExrPixel::Half}},
             "what .exr outputs store: 32-bit float (default) or half", typed)
      ->type_name("float|half")
      ->group(lng);
  add_choice(
      app, "--env-sampling", s.env_sampling,
      Choices<EnvSampling>{{"importance", EnvSampling::Importance}, {"product", EnvSampling::Product}, {"uniform", EnvSampling::Uniform}},
      "environment light samples: by the map's luminance times sin(theta) (default), by that times a bound on the "
      "receiver's cosine (product), or uniform over the sphere (the course's first step)",
      typed)
      ->type_name("importance|product|uniform")
      ->group(lng);
  app.add_option("--checkpoint", s.checkpoint,
                 "write the completed work to FILE (atomically) every --checkpoint-every "
                 "seconds and on SIGINT/SIGTERM, for --resume")
      ->type_name("FILE")
      ->group(lng);
  app.add_option("--checkpoint-every", s.checkpoint_every, "seconds between checkpoints (default 60)")
      ->check(real_in(0.001, 1e9))
      ->type_name("SECONDS")
      ->group(lng);
  app.add_option("--resume", s.resume, "continue the render a checkpoint holds (same scene and settings; any -t, any ranks)")
      ->type_name("FILE")
      ->group(lng);
  app.add_option("--stats-json", s.stats_json, "write the settings, counters and timings as JSON")->type_name("FILE")->group(lng);
  app.add_flag("--file-camera", r.file_camera, "use the .dae camera as written (default: the course framing)")->group(lng);
  app.add_option("--look-from", r.look_from, "camera position (with --look-at)")
      ->expected(3)
      ->allow_extra_args(false)
      ->type_name("X Y Z")
      ->check(real_in(-1e30, 1e30))
      ->group(lng);
  app.add_option("--look-at", r.look_at, "camera target (with --look-from)")
      ->expected(3)
      ->allow_extra_args(false)
      ->type_name("X Y Z")
      ->check(real_in(-1e30, 1e30))
      ->group(lng);
  app.add_option("--up", r.up, "camera up direction (default 0 1 0)")
      ->expected(3)
      ->allow_extra_args(false)
      ->type_name("X Y Z")
      ->check(real_in(-1e30, 1e30))
      ->group(lng);
  app.add_option("--vfov", r.vfov, "vertical field of view in degrees")->check(real_in(1e-3, 179.9))->type_name("DEG")->group(lng);
  app.add_flag("--generic-kernels", r.generic, "no kernel specialization (benchmarks what it saves)")->group(lng);
  using Packets = FlagValues::Packets;
  add_choice(app, "--packets", r.packets,
             Choices<Packets>{
                 {"on", Packets::camera}, {"camera", Packets::camera}, {"camera+shadow", Packets::camera_shadow}, {"off", Packets::off}},
             "coherent 16-ray packets for camera rays (on = camera, default) and, with camera+shadow, the light samples of "
             "camera hits",
             typed)
      ->type_name("on|camera+shadow|off")
      ->group(lng);
  add_choice(app, "--streams", s.streams, Choices<StreamMode>(stream_mode_names().begin(), stream_mode_names().end()),
             "incoherent rays traced 16 at a time, interleaved (on), one at a time (off), by "
             "rule (rule, default: by the tree's size, how far apart the rays start and how deep the "
             "first walks go), or by timing both "
             "during the render (tuned); "
             "the answers are the same",
             typed)
      ->type_name("rule|tuned|on|off")
      ->group(lng);
  app.add_option("--reference", s.reference, "reference image: report error after each pass")->type_name("REF.pfm")->group(lng);
  app.add_option("--error-log", s.error_log, "rows of seconds, spp, rays, RMSE, relMSE, MAE, converged fraction")
      ->type_name("FILE.csv")
      ->group(lng);
  app.add_option("--time", r.time_budget, "stop after the pass that reaches this wall-clock budget")
      ->check(real_in(1e-3, 1e9))
      ->type_name("SECONDS")
      ->group(lng);
  app.add_option("--target-error", r.target_error, "stop when relMSE against --reference reaches E")
      ->check(real_in(1e-12, 1e9))
      ->type_name("E")
      ->group(lng);
  app.add_flag("--quiet", r.quiet, "no log lines and no progress")->group(lng);
  app.add_flag("--no-progress", r.no_progress, "log lines but no progress bar")->group(lng);
  app.add_option("--config", r.config,
                 "read options from a TOML file (key = value, long names or the course's letters: "
                 "spp = 64, r = [480, 360]); the command line wins")
      ->type_name("FILE")
      ->configurable(false)
      ->group(lng);
}
}  // namespace

void declare(CLI::App& app, FlagValues& r, RenderSettings& s) {
  app.set_help_flag();  // -h is handled below, so that it needs no scene file
  app.formatter(std::make_shared<HelpFormatter>());
  app.option_defaults()->always_capture_default(false)->multi_option_policy(
      CLI::MultiOptionPolicy::TakeLast);  // a repeated flag: the last wins
  declare_course_flags(app, r, s);
  const char* lng = "Long options";
  declare_transport_options(app, r, s, lng);
  declare_output_options(app, r, s, lng);
  app.add_option("scene", s.scene_file, "the scene: COLLADA (.dae) or OBJ (.obj)")->type_name("SCENE");
}

}  // namespace pt::cli
