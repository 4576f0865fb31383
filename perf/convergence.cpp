// convergence: renders a scene with each sampling strategy against a high-sample reference
// (rendered once and cached under perf/cache, keyed by the scene's bytes and the settings) and
// writes error against time: a CSV, a markdown table (time to relMSE 1e-2 and 1e-3, error at equal
// time) and, through plot_convergence.py (Debian's python3-matplotlib), a log-log plot.
#include "accel/huge_pages.hpp"
#include "bench_common.hpp"
#include "core/error.hpp"
#include "core/log.hpp"
#include "io/exr.hpp"
#include "io/image.hpp"
#include "render/error_metrics.hpp"
#include "render/integrator.hpp"

#include <CLI/CLI.hpp>
#include <tbb/global_control.h>

#include <fstream>
#include <map>
#include <sstream>
#include <sys/stat.h>

using namespace pt;

namespace {

struct Strategy {
  std::string name;
  std::function<void(RenderSettings&)> apply;
};

struct Curve {
  std::string name;
  std::vector<PassReport> passes;
  std::vector<double> relmse;
};

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

/// Time at which the curve first reaches `target` (log-log interpolation between passes); -1 if never.
double time_to(const Curve& c, double target) {
  for (size_t i = 0; i < c.relmse.size(); ++i) {
    if (c.relmse[i] > target) continue;
    if (i == 0) return c.passes[0].seconds;
    double t0 = std::log(c.passes[i - 1].seconds), t1 = std::log(c.passes[i].seconds);
    double e0 = std::log(c.relmse[i - 1]), e1 = std::log(c.relmse[i]);
    double f = (std::log(target) - e0) / (e1 - e0);
    return std::exp(t0 + f * (t1 - t0));
  }
  return -1;
}

/// relMSE at time t (log-log interpolation); -1 if the curve does not reach t.
double error_at(const Curve& c, double t) {
  for (size_t i = 1; i < c.passes.size(); ++i) {
    if (c.passes[i].seconds < t) continue;
    double t0 = std::log(c.passes[i - 1].seconds), t1 = std::log(c.passes[i].seconds);
    double f = (std::log(t) - t0) / (t1 - t0);
    return std::exp(std::log(c.relmse[i - 1]) + f * (std::log(c.relmse[i]) - std::log(c.relmse[i - 1])));
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  pt::keep_freed_memory();
  std::string scene_path, out_dir = "perf/results", cache_dir = "perf/cache", only, env_path, set = "lights";
  int w = 240, h = 180, depth = 5, ref_spp = 4096, max_spp = 1 << 16;
  PixelFilter filter = PixelFilter::Box;
  bool pairs = false;
  int pair_levels = 3;
  double budget = 8.0;
  std::vector<int> size;
  std::string filter_name = "box";
  CLI::App app("convergence: relMSE against time for each sampling strategy", "convergence");
  app.add_option("scene", scene_path, "the scene")->required();
  app.add_option("--size", size, "the image's W H")->expected(2)->check(CLI::Range(1, 1 << 14));
  app.add_option("-m", depth, "maximum ray depth")->check(CLI::Range(0, 64));
  app.add_option("--time", budget, "seconds per strategy")->check(CLI::Range(0.01, 1e5));
  app.add_option("--ref-spp", ref_spp, "the reference's samples per pixel")->check(CLI::Range(1, 1 << 24));
  app.add_option("--max-spp", max_spp, "the most samples per pixel a strategy takes")->check(CLI::Range(1, 1 << 24));
  app.add_option("--out", out_dir, "where the CSV rows go");
  app.add_option("--cache", cache_dir, "where references are kept");
  app.add_option("--only", only, "one strategy by name");
  app.add_option("--env", env_path, "an environment map")->check(CLI::ExistingFile);
  app.add_option("--set", set, "the strategies compared")->check(CLI::IsMember({"lights", "env", "microfacet", "caustics", "ambient"}));
  app.add_flag("--pairs", pairs, "also the per-pixel pairs of fixed sample counts");
  app.add_option("--pair-levels", pair_levels, "pairs 8/4 up to (8<<(K-1))/(4<<(K-1))")->check(CLI::Range(1, 8));
  app.add_option("--filter", filter_name, "pixel filter")->check(CLI::IsMember({"box", "bh"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!size.empty()) w = size[0], h = size[1];
  filter = filter_name == "bh" ? PixelFilter::BlackmanHarris : PixelFilter::Box;
  try {
    set_log_quiet(true);
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
    bench::print_banner("convergence: relMSE against time, 2 threads");
    Scene scene = load_scene(scene_path);
    RenderSettings base = bench::render_settings(w, h, depth, 1);
    base.filter = filter;
    std::string env_bytes;
    if (!env_path.empty()) {
      base.environment = std::make_shared<EnvironmentMap>(read_radiance_image(env_path), EnvSampling::Importance);
      env_bytes = slurp(env_path);
    }
    ::mkdir(out_dir.c_str(), 0755);
    ::mkdir(cache_dir.c_str(), 0755);
    // Reference: light importance sampling, -l 4, ref_spp samples, seed 1000 (independent).
    RenderSettings rs = base;
    rs.spp = ref_spp;
    rs.light_samples = 4;
    rs.seed = 1000;
    const std::string key = reference_cache_key(slurp(scene_path) + env_bytes, rs);
    const std::string ref_path = cache_dir + "/" + key + ".pfm";
    RgbImage ref;
    struct stat st;
    if (::stat(ref_path.c_str(), &st) == 0) {
      ref = read_pfm(ref_path);
      std::printf("reference: cached %s\n", ref_path.c_str());
    } else {
      RenderOutput r = Renderer(scene, rs).render();
      write_pfm(ref_path, r.image);
      ref = r.image;
      std::printf("reference: rendered %d spp in %.1f s -> %s\n", ref_spp, r.stats.render_seconds, ref_path.c_str());
    }
    // The environment's sampling is fixed when its map is built: a strategy that changes it
    // builds its own.
    auto env_with = [&](EnvSampling m) {
      return [&, m](RenderSettings& s) {
        if (!env_path.empty()) s.environment = std::make_shared<EnvironmentMap>(read_radiance_image(env_path), m);
        s.env_sampling = m;
      };
    };
    const std::vector<Strategy> env_strategies = {
        {"env importance -l 1", env_with(EnvSampling::Importance)},
        {"env product -l 1", env_with(EnvSampling::Product)},
        {"env uniform -l 1", env_with(EnvSampling::Uniform)},
        {"env importance -l 4",
         [&](RenderSettings& s) {
           env_with(EnvSampling::Importance)(s);
           s.light_samples = 4;
         }},
        {"env uniform -l 4",
         [&](RenderSettings& s) {
           env_with(EnvSampling::Uniform)(s);
           s.light_samples = 4;
         }},
    };
    const std::vector<Strategy> microfacet_strategies = {
        {"microfacet visible normals", [](RenderSettings& s) { s.microfacet_sampling = MicrofacetSampling::Visible; }},
        {"microfacet D cos normals", [](RenderSettings& s) { s.microfacet_sampling = MicrofacetSampling::Normals; }},
    };
    const std::vector<Strategy> caustic_strategies = {
        {"aim at specular spheres 0 (off)", [](RenderSettings& s) { s.guide_specular = 0.f; }},
        {"aim at specular spheres 0.1", [](RenderSettings& s) { s.guide_specular = 0.1f; }},
        {"aim at specular spheres 0.25", [](RenderSettings& s) { s.guide_specular = 0.25f; }},
        {"aim at specular spheres 0.5", [](RenderSettings& s) { s.guide_specular = 0.5f; }},
    };
    const std::vector<Strategy> ambient_strategies = {
        {"ambient around the receiver's normal", [](RenderSettings& s) { s.ambient_receiver = true; }},
        {"ambient around +Y", [](RenderSettings& s) { s.ambient_receiver = false; }},
    };
    std::vector<Strategy> strategies = {
        {"hemisphere -l 1", [](RenderSettings& s) { s.hemisphere = true; }},
        {"importance -l 1", [](RenderSettings&) {}},
        {"importance -l 1 random", [](RenderSettings& s) { s.sampler = SamplerKind::Random; }},
        {"importance -l 1 no MIS", [](RenderSettings& s) { s.mis = false; }},
        {"importance -l 1 uniform area", [](RenderSettings& s) { s.area_product = false; }},
        {"importance -l 4", [](RenderSettings& s) { s.light_samples = 4; }},
        {"importance -l 16", [](RenderSettings& s) { s.light_samples = 16; }},
        {"importance -l 64", [](RenderSettings& s) { s.light_samples = 64; }},
        {"rr throughput from bounce 1", [](RenderSettings& s) { s.rr_min_depth = 1; }},
        {"rr throughput from bounce 3", [](RenderSettings& s) { s.rr_min_depth = 3; }},
        {"rr fixed 0.35", [](RenderSettings& s) { s.rr = RouletteMode::Fixed; }},
        {"rr off", [](RenderSettings& s) { s.rr = RouletteMode::Off; }},
        {"adaptive 32 0.05",
         [](RenderSettings& s) {
           s.adaptive = true;
           s.batch = 32;
           s.tolerance = 0.05f;
         }},
        {"allocate error", [](RenderSettings& s) { s.allocate_error = true; }},
    };
    if (set == "env")
      strategies = env_strategies;
    else if (set == "microfacet")
      strategies = microfacet_strategies;
    else if (set == "caustics")
      strategies = caustic_strategies;
    else if (set == "ambient")
      strategies = ambient_strategies;
    else if (set != "lights")
      throw InputError("--set: expected lights, env, microfacet, caustics or ambient, got '" + set + "'");
    std::vector<Curve> curves;
    std::string name = scene_path.substr(scene_path.find_last_of('/') + 1);
    name = name.substr(0, name.find_last_of('.'));
    if (!env_path.empty()) {
      std::string e = env_path.substr(env_path.find_last_of('/') + 1);
      name += "_" + e.substr(0, e.find_last_of('.'));
    }
    if (set != "lights") name += "_" + set;  // SCENE[_MAP][_SET]: one file per scene, map and set
    std::ofstream csv(out_dir + "/" + name + "_convergence.csv");
    csv << "strategy,seconds,spp,rays,relmse,converged_fraction\n";
    for (auto& strat : strategies) {
      if (!only.empty() && strat.name.find(only) == std::string::npos) continue;
      RenderSettings s = base;
      s.spp = max_spp;
      s.time_budget = budget;
      s.seed = 1;
      strat.apply(s);
      Curve c;
      c.name = strat.name;
      Renderer r(scene, s);
      r.render({}, [&](const PassReport& rep, const RgbImage& img) {
        c.passes.push_back(rep);
        c.relmse.push_back(image_error(img, ref).relmse);
        return true;
      });
      for (size_t i = 0; i < c.passes.size(); ++i)
        csv << strat.name << "," << c.passes[i].seconds << "," << c.passes[i].spp << "," << c.passes[i].rays << "," << c.relmse[i] << ","
            << c.passes[i].converged << "\n";
      std::printf("%-18s %6u spp in %5.2f s, relMSE %.3e\n", strat.name.c_str(), c.passes.back().spp, c.passes.back().seconds,
                  c.relmse.back());
      curves.push_back(std::move(c));
    }
    if (pairs) {
      std::ofstream pm(out_dir + "/" + name + "_pairs.md");
      pm << "| -s / -l | hemisphere: time (s) | hemisphere: relMSE | importance: time (s) | importance: relMSE |\n|---|---|---|---|---|\n";
      for (int k = 0; k < pair_levels; ++k) {  // 8/4, 16/8, 32/16, ... (64/32 and 128/64 take minutes at -m 6)
        const int spp = 8 << k, l = 4 << k;
        double t[2], e[2];
        for (int hs = 0; hs < 2; ++hs) {
          RenderSettings s = base;
          s.spp = spp;
          s.light_samples = l;
          s.hemisphere = hs == 0;
          s.seed = 1;
          RenderOutput o = Renderer(scene, s).render();
          t[hs] = o.stats.render_seconds;
          e[hs] = image_error(o.image, ref).relmse;
        }
        char row[256];
        std::snprintf(row, sizeof row, "| %d / %d | %.2f | %.3e | %.2f | %.3e |\n", spp, l, t[0], e[0], t[1], e[1]);
        pm << row;
        std::printf("pairs %s", row);
      }
    }
    std::ofstream md(out_dir + "/" + name + "_convergence.md");
    md << "| strategy | time to relMSE 1e-2 (s) | time to 1e-3 (s) | relMSE at " << budget / 4 << " s | relMSE at " << budget << " s |\n";
    md << "|---|---|---|---|---|\n";
    auto fmt = [](double v, const char* f) {
      if (v < 0) return std::string("not reached");
      char b[32];
      std::snprintf(b, sizeof b, f, v);
      return std::string(b);
    };
    for (auto& c : curves)
      md << "| " << c.name << " | " << fmt(time_to(c, 1e-2), "%.3f") << " | " << fmt(time_to(c, 1e-3), "%.3f") << " | "
         << fmt(error_at(c, budget / 4), "%.2e") << " | " << fmt(c.relmse.back(), "%.2e") << " |\n";
    std::printf("wrote %s/%s_convergence.{csv,md}\n", out_dir.c_str(), name.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "convergence: error: %s\n", e.what());
    return 1;
  }
}
