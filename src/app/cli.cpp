#include "app/cli.hpp"

#include "core/error.hpp"

#include <initializer_list>
#include <thread>
#include <unistd.h>

namespace pt {

std::string usage_text() {
  return R"(Usage: pathtracer [options] <scenefile.dae|scenefile.obj>

Course flags (UC Berkeley CS184 PathTracer):
  -s <INT>        camera rays per pixel (default 1; the maximum with -a)
  -l <INT>        samples per area light (default 1)
  -t <INT>        render threads (default: all hardware threads)
  -m <INT>        maximum ray depth (default 1)
  -o <INT>        1: accumulate every bounce up to -m (default); 0: only the m-th bounce
  -e <PATH>       environment map (not supported: warns and ignores)
  -b <FLOAT>      lens radius (default 0: pinhole)
  -d <FLOAT>      focal distance (default 4.7)
  -f <FILE>       PNG output file; renders without a window
  -r <W> <H>      output size (default 800 600)
  -c <FILE>       camera settings file (the course's six-line format)
  -a <N> <TOL>    adaptive sampling: batch of N samples, stop when 1.96 sigma/sqrt(n) <= TOL mean
  -H              direct light by uniform hemisphere sampling (default: light importance sampling)
  -p <X> <Y> <DX> <DY>  render only that cell of the image
  -h, --help      this text

Long options:
  --mode <path|normals|bvh-cost>   what to render (default path)
  --integrator <wavefront|path>    wavefront stages (default) or the per-path baseline loop
  --spp <INT>                      same as -s
  --rr <auto|off|P>                Russian roulette: by the square root of the path throughput
                                   (default), off, or fixed
                                   termination probability P (the course used 0.35)
  --rr-depth <INT>                 bounces before throughput roulette starts (default 4)
  --seed <INT>                     random seed (default 0)
  --mis <on|off>                   combine light and BSDF sampling by the power heuristic (default on;
                                   with -H there is no MIS)
  --filter <box|bh>                pixel filter: box (the course's, default) or Blackman-Harris 1.5 px
  --sampler <sobol|random>         Owen-scrambled Sobol per pixel (default) or independent numbers
  --area-sampling <product|uniform>
                                   points on area lights: by a bilinear density fitted to the
                                   light's cosines and distances at its corners (default), or
                                   uniform in area (the course's)
  --allocate <uniform|error>       where the samples go: -s in every pixel (default), or -s per pixel
                                   on average, placed in rounds of doubling budgets (a uniform pilot
                                   of 8) by each pixel's estimated relative error, to lower relMSE
                                   (writes the _rate.png sample-rate image)
  --tonemap <srgb|cs184>           PNG tone map (default srgb)
  --hdr <FILE.pfm>                 also write the linear radiance as PFM
  --stats-json <FILE>              write the counters and timings as JSON
  --file-camera                    use the .dae camera as written (default: the course framing)
  --look-from X Y Z  --look-at X Y Z  --up X Y Z  --vfov DEG   camera override
  --generic-kernels                no kernel specialization (benchmarks what it saves)
  --packets <on|camera|camera+shadow|off>
                                   coherent 16-ray packets for camera rays (on = camera, default)
                                   and, with camera+shadow, the light samples of camera hits
  --streams <auto|on|off>          bounce and shadow rays traced 16 at a time, interleaved (auto:
                                   where that measures faster than one at a time; same answers)
  --reference <REF.pfm>            reference image: report error after each pass
  --error-log <FILE.csv>           rows of seconds, spp, rays, RMSE, relMSE, MAE, converged fraction
  --time <SECONDS>                 stop after the pass that reaches this wall-clock budget
  --target-error <E>               stop when relMSE against --reference reaches E
  --quiet                          no log lines and no progress
  --no-progress                    log lines but no progress bar
)";
}

namespace {

struct ArgReader {
  const std::vector<std::string>& a;
  size_t i = 0;
  std::string flag;
  const std::string& next() {
    if (i + 1 >= a.size()) throw InputError("option " + flag + " needs a value");
    return a[++i];
  }
  long long integer(long long lo, long long hi) {
    const std::string& v = next();
    char* end = nullptr;
    errno = 0;
    long long x = std::strtoll(v.c_str(), &end, 10);
    if (end == v.c_str() || *end || errno == ERANGE)
      throw InputError("option " + flag + ": expected an integer, got '" + v + "'");
    if (x < lo || x > hi)
      throw InputError("option " + flag + ": " + v + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return x;
  }
  float real(double lo, double hi) {
    const std::string& v = next();
    char* end = nullptr;
    double x = std::strtod(v.c_str(), &end);
    if (end == v.c_str() || *end || !std::isfinite(x)) throw InputError("option " + flag + ": expected a number, got '" + v + "'");
    if (x < lo || x > hi) throw InputError("option " + flag + ": " + v + " is out of range");
    return float(x);
  }
  Vec3 vec3() {
    float x = real(-1e30, 1e30), y = real(-1e30, 1e30), z = real(-1e30, 1e30);
    return Vec3(x, y, z);
  }
  /// The index of the value among names; a name may carry aliases after '|' ("bh|blackman-harris"),
  /// the error message lists the first of each.
  int choice(std::initializer_list<const char*> names) {
    const std::string& v = next();
    std::string listed;
    int i = 0;
    for (const char* n : names) {
      const std::string entry = n;
      size_t pos = 0;
      while (pos <= entry.size()) {
        const size_t bar = std::min(entry.find('|', pos), entry.size());
        if (entry.compare(pos, bar - pos, v) == 0 && bar - pos == v.size()) return i;
        pos = bar + 1;
      }
      const std::string first = entry.substr(0, entry.find('|'));
      listed += i == 0 ? first : (i + 1 == int(names.size()) ? " or " : ", ") + first;
      ++i;
    }
    throw InputError("option " + flag + ": expected " + listed + ", got '" + v + "'");
  }
};

}  // namespace

CliResult parse_cli(const std::vector<std::string>& args) {
  CliResult res;
  RenderSettings& s = res.settings;
  ArgReader r{args, 0, ""};
  constexpr long long kMaxSpp = 1LL << 30;
  bool have_look_from = false, have_look_at = false, spp_given = false;
  for (r.i = 0; r.i < args.size(); ++r.i) {
    const std::string& a = args[r.i];
    r.flag = a;
    if (a == "-h" || a == "--help") res.help = true;
    else if (a == "-s" || a == "--spp") { s.spp = int(r.integer(1, kMaxSpp)); spp_given = true; }
    else if (a == "-l") s.light_samples = int(r.integer(1, 1 << 16));
    else if (a == "-t") s.threads = int(r.integer(1, 4096));
    else if (a == "-m") s.max_depth = int(r.integer(0, 1 << 20));
    else if (a == "-o") s.accumulate_bounces = r.integer(0, 1 << 30) > 0;
    else if (a == "-e") s.env_map = r.next();
    else if (a == "-b") s.lens_radius = r.real(0, 1e30);
    else if (a == "-d") s.focal_distance = r.real(1e-30, 1e30);
    else if (a == "-f") s.output = r.next();
    else if (a == "-r") {
      s.width = int(r.integer(1, 1 << 20));
      s.height = int(r.integer(1, 1 << 20));
    } else if (a == "-c") s.camera.settings_file = r.next();
    else if (a == "-a") {
      s.adaptive = true;
      s.batch = int(r.integer(1, kMaxSpp));
      s.tolerance = r.real(0, 1e30);
    } else if (a == "-H") s.hemisphere = true;
    else if (a == "-p") {
      s.has_cell = true;
      s.cell_x = int(r.integer(0, 1 << 20));
      s.cell_y = int(r.integer(0, 1 << 20));
      s.cell_w = int(r.integer(1, 1 << 20));
      s.cell_h = int(r.integer(1, 1 << 20));
    } else if (a == "--mode") {
      const RenderMode modes[] = {RenderMode::Path, RenderMode::Normals, RenderMode::BvhCost};
      s.mode = modes[r.choice({"path", "normals", "bvh-cost"})];
    } else if (a == "--integrator") s.wavefront = r.choice({"wavefront", "path"}) == 0;
    else if (a == "--rr") {
      std::string m = r.next();
      if (m == "auto" || m == "throughput") s.rr = RouletteMode::Throughput;
      else if (m == "off") s.rr = RouletteMode::Off;
      else {
        char* end = nullptr;
        double p = std::strtod(m.c_str(), &end);
        if (end == m.c_str() || *end || !(p >= 0 && p < 1))
          throw InputError("option --rr: expected auto, off or a termination probability in [0, 1), got '" + m + "'");
        s.rr = RouletteMode::Fixed;
        s.rr_termination = float(p);
      }
    } else if (a == "--rr-depth") s.rr_min_depth = int(r.integer(1, 1 << 20));
    else if (a == "--seed") s.seed = uint64_t(r.integer(0, std::numeric_limits<long long>::max()));
    else if (a == "--tonemap") res.tonemap = r.choice({"srgb", "cs184"}) == 0 ? Tonemap::Srgb : Tonemap::Cs184;
    else if (a == "--hdr") s.hdr_output = r.next();
    else if (a == "--stats-json") s.stats_json = r.next();
    else if (a == "--file-camera") s.camera.file_camera = true;
    else if (a == "--look-from") { s.camera.look_from = r.vec3(); have_look_from = true; }
    else if (a == "--look-at") { s.camera.look_at = r.vec3(); have_look_at = true; }
    else if (a == "--up") s.camera.up = r.vec3();
    else if (a == "--vfov") s.camera.vfov = r.real(1e-3, 179.9);
    else if (a == "--quiet") s.quiet = true;
    else if (a == "--generic-kernels") s.generic_kernels = true;
    else if (a == "--packets") {
      const int k = r.choice({"on|camera", "camera+shadow", "off"});
      s.packets = k != 2;
      s.shadow_packets = k == 1;
    } else if (a == "--streams") {
      const int k = r.choice({"auto", "on", "off"});
      s.streams = k == 0 ? -1 : k == 1 ? 1 : 0;
    } else if (a == "--mis") s.mis = r.choice({"on", "off"}) == 0;
    else if (a == "--area-sampling") s.area_product = r.choice({"product", "uniform"}) == 0;
    else if (a == "--allocate") s.allocate_error = r.choice({"uniform", "error"}) == 1;
    else if (a == "--filter") s.filter = r.choice({"box", "bh|blackman-harris"}) == 0 ? PixelFilter::Box : PixelFilter::BlackmanHarris;
    else if (a == "--sampler") s.sampler = r.choice({"sobol", "random"}) == 0 ? SamplerKind::Sobol : SamplerKind::Random;
    else if (a == "--reference") s.reference = r.next();
    else if (a == "--error-log") s.error_log = r.next();
    else if (a == "--time") s.time_budget = r.real(1e-3, 1e9);
    else if (a == "--target-error") s.target_error = r.real(1e-12, 1e9);
    else if (a == "--no-progress") s.progress = false;
    else if (!a.empty() && a[0] == '-' && a.size() > 1) throw InputError("unknown option '" + a + "' (see --help)");
    else if (s.scene_file.empty()) s.scene_file = a;
    else throw InputError("more than one scene file given: '" + s.scene_file + "' and '" + a + "'");
  }
  if (have_look_from != have_look_at) throw InputError("--look-from and --look-at go together");
  s.camera.has_look = have_look_from;
  if (s.camera.has_look && glm::length(s.camera.look_at - s.camera.look_from) == 0.f)
    throw InputError("--look-from and --look-at must differ");
  if (!res.help && s.scene_file.empty()) throw InputError("no scene file given (see --help)");
  if (s.target_error > 0 && s.reference.empty()) throw InputError("--target-error needs --reference");
  if (!s.error_log.empty() && s.reference.empty()) throw InputError("--error-log needs --reference");
  // A time or error budget without -s: samples are limited by the budget alone.
  if ((s.time_budget > 0 || s.target_error > 0) && !spp_given) s.spp = 1 << 20;
  if (s.threads == 0) s.threads = int(std::max(1u, std::thread::hardware_concurrency()));
  if (s.adaptive && s.batch > s.spp) s.batch = s.spp;
  if (s.adaptive && s.allocate_error) throw InputError("-a and --allocate error are two ways of placing samples: choose one");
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
}

}  // namespace pt
