#include "app/cli.hpp"

#include "app/cli_flags.hpp"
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
using namespace cli;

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
    if (lng && t.find('=') != std::string::npos)
      got = 1;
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
      throw InputError(where + "unknown key '" + e.key + "'" +
                       (e.key == "scene" ? " (the scene is given on the command line)" : suggestion(app, e.key, "", "")));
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
    if (args[i] == "--config" && i + 1 < args.size())
      all = config_args(args[i + 1]);
    else if (args[i].compare(0, 9, "--config=") == 0)
      all = config_args(args[i].substr(9));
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
    throw InputError("--min-depth " + std::to_string(s.min_depth) + " is above -m " + std::to_string(s.max_depth) +
                     ": nothing would be recorded");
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
  if (r.rr == "auto" || r.rr == "throughput")
    s.rr = RouletteMode::Throughput;
  else if (r.rr == "off")
    s.rr = RouletteMode::Off;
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
  for (const std::string& m : res.serve_maps)
    require_extension("--serve-maps", m, {"exr", "hdr"}, "environment maps are OpenEXR (.exr) or Radiance (.hdr) files");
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
  require_extension("-f", s.output, {"png", "jpg", "jpeg", "exr"},
                    "the image is written as PNG (.png), JPEG (.jpg, .jpeg) or OpenEXR (.exr)");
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
