// roulette: the expectation of the throughput is preserved; compaction keeps exactly the survivors.
#include "render/stage_resources.hpp"
#include "render/vertex_rules.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {
void fill(PathQueue& paths, RayQueue& rays, size_t n, float beta, uint32_t depth) {
  paths.clear();
  rays.clear();
  for (size_t k = 0; k < n; ++k) {
    const size_t i = paths.start(uint32_t(k % 1024), uint32_t(k / 1024));
    paths.set_beta(i, Vec3(beta));
    paths.depth[i] = depth;
    Ray r;
    r.o = Vec3(float(k), 0, 0);
    r.d = Vec3(0, 0, 1);
    rays.push(r, uint32_t(i));
  }
}
}  // namespace

TEST_CASE("roulette keeps the expected throughput over 1e6 paths (throughput and fixed)") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  for (RouletteMode mode : {RouletteMode::Throughput, RouletteMode::Fixed}) {
    RenderSettings s = test::small_settings(32, 32, 1);
    s.rr = mode;
    StageResources r(scene, s);
    PathQueue paths;
    RayQueue rays;
    const size_t n = 1000000;
    const float beta = 0.3f;
    fill(paths, rays, n, beta, 5);
    roulette_stage(r.context(), rays, paths);
    const double p = mode == RouletteMode::Fixed ? 0.65 : std::sqrt(0.3);  // throughput: sqrt(max beta)
    double sum = 0;
    for (size_t i = 0; i < rays.size(); ++i) sum += paths.beta_r[rays.path[i]];
    const double mean = sum / n;
    // Each path contributes beta/p with probability p: variance beta^2 (1 - p) / p.
    const double se = beta * std::sqrt((1 - p) / p / n);
    MESSAGE("mode " << int(mode) << ": kept " << rays.size() << " of " << n << ", mean throughput " << mean << " (expected " << beta
                    << " +- " << se << ")");
    CHECK(std::fabs(mean - beta) < 5 * se);
    CHECK(std::fabs(double(rays.size()) / n - p) < 5 * std::sqrt(p * (1 - p) / n));
  }
}

namespace {
void check_compaction(SamplerKind kind);
}

TEST_CASE("roulette compaction keeps exactly the survivors, in order (both samplers)") {
  for (SamplerKind kind : {SamplerKind::Sobol, SamplerKind::Random}) check_compaction(kind);
}

namespace {
void check_compaction(SamplerKind kind) {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(32, 32, 1);
  s.sampler = kind;
  StageResources r(scene, s);
  PathQueue paths;
  RayQueue rays;
  fill(paths, rays, 5000, 0.2f, 6);
  // Expected survivors from the rule written out path by path: survive when the path's roulette
  // number is below q, and then carry beta / q.
  std::vector<uint32_t> expect;
  std::vector<float> expect_beta(paths.size(), 0.f);
  for (size_t i = 0; i < rays.size(); ++i) {
    const uint32_t p = rays.path[i];
    const float q = survival_probability(s, paths.depth[p], paths.beta(p));
    const PixelSampler rng = PixelSampler::make(s.sampler, s.seed, paths.pixel[p], paths.sample[p]);
    if (q < 1.f && rng.get1(paths.depth[p], kSlotRoulette) >= q) continue;
    expect.push_back(p);
    expect_beta[p] = paths.beta_r[p] / q;
  }
  CHECK(expect.size() > 100);
  CHECK(expect.size() < 4900);
  roulette_stage(r.context(), rays, paths);
  REQUIRE(rays.size() == expect.size());
  for (size_t i = 0; i < rays.size(); ++i) {
    CHECK(rays.path[i] == expect[i]);
    CHECK(rays.ray(i).o.x == float(expect[i]));  // the ray moved with its path
    CHECK(paths.beta_r[expect[i]] == expect_beta[expect[i]]);
  }
  // Before the minimum depth nothing is terminated.
  fill(paths, rays, 1000, 0.01f, 1);
  roulette_stage(r.context(), rays, paths);
  CHECK(rays.size() == 1000);
  RenderSettings off = s;
  off.rr = RouletteMode::Off;
  StageResources r2(scene, off);
  fill(paths, rays, 1000, 0.01f, 50);
  roulette_stage(r2.context(), rays, paths);
  CHECK(rays.size() == 1000);
}
}  // namespace
