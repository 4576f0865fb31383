// accumulate: sums in sample order, non-finite samples dropped and counted; adaptive stopping.
#include "render/integrator.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("accumulate sums each pixel's samples in sample order, drops non-finite ones") {
  Film film(4, 1);
  PathQueue paths;
  std::vector<float> vals = {1e8f, 1.f, -1e8f, 1e-3f, NAN, 2.f, INFINITY};
  for (size_t k = 0; k < vals.size(); ++k) {
    size_t i = paths.grow_one();
    paths.pixel[i] = uint32_t(k % 2);
    paths.sample[i] = uint32_t(k / 2);
    paths.L_r[i] = paths.L_g[i] = paths.L_b[i] = vals[k];
  }
  TraceCounters c;
  accumulate_stage(paths, film, c);
  CHECK(c.nonfinite_samples == 2);
  // Pixel 0: 1e8, -1e8, NaN(dropped), inf(dropped); pixel 1: 1, 1e-3, 2.
  double p0 = 0, p1 = 0;
  p0 += double(1e8f);
  p0 += double(-1e8f);
  p1 += 1.0;
  p1 += double(1e-3f);
  p1 += 2.0;
  CHECK(film.n[0] == 2);
  CHECK(film.n[1] == 3);
  CHECK(film.sum_r[0] == p0);
  CHECK(film.sum_r[1] == p1);
  CHECK(std::isfinite(film.mean(0).x));
}

TEST_CASE("double accumulators: a million samples of 0.1 do not drift") {
  Film film(1, 1);
  for (int i = 0; i < 1000000; ++i) film.add(0, Vec3(0.1f));
  CHECK(film.mean(0).x == doctest::Approx(0.1f).epsilon(1e-6));
}

TEST_CASE("adaptive: a constant pixel stops after one batch, a noisy one goes on") {
  RenderSettings s;
  s.spp = 1024;
  s.adaptive = true;
  s.batch = 32;
  s.tolerance = 0.05f;
  Film film(2, 1);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  for (int i = 0; i < 32; ++i) {
    film.add(0, Vec3(0.5f));
    float v = U(rng) < 0.1f ? 10.f : 0.f;  // a firefly pixel
    film.add(1, Vec3(v));
  }
  std::vector<uint32_t> active = {0, 1};
  adaptive_stage(film, s, active);
  REQUIRE(active.size() == 1);
  CHECK(active[0] == 1u);
  // Without -a nothing stops early; with samples used up everything stops.
  RenderSettings plain = s;
  plain.adaptive = false;
  std::vector<uint32_t> all = {0, 1};
  adaptive_stage(film, plain, all);
  CHECK(all.size() == 2);
  plain.spp = 32;
  adaptive_stage(film, plain, all);
  CHECK(all.empty());
}

TEST_CASE("adaptive sampling leaves the image mean unaffected and writes a sample rate") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(48, 36, 256);
  s.camera.file_camera = true;
  s.max_depth = 1;
  Renderer uniform(scene, s);
  RenderOutput a = uniform.render();
  RenderSettings ad = s;
  ad.adaptive = true;
  ad.batch = 16;
  ad.tolerance = 0.05f;
  Renderer adaptive(scene, ad);
  RenderOutput b = adaptive.render();
  REQUIRE(b.has_rate);
  uint64_t sa = a.stats.samples, sb = b.stats.samples;
  MESSAGE("uniform " << sa << " samples, adaptive " << sb);
  CHECK(sb < sa);
  test::ImageMean ma = test::image_mean(a.image), mb = test::image_mean(b.image);
  // Each image mean carries Monte Carlo noise; compare against a generous 5 sigma from the
  // per-pixel variance (pixel means are independent).
  double var = 0;
  for (size_t p = 0; p < b.film.pixels(); ++p) {
    uint32_t n = b.film.n[p];
    if (n < 2) continue;
    double mu = b.film.sum_y[p] / n;
    var += std::max(0.0, b.film.sum_y2[p] / n - mu * mu) / n;
  }
  const double se = std::sqrt(var) / double(b.film.pixels());
  MESSAGE("mean uniform " << ma.mean << ", adaptive " << mb.mean << ", 1 sigma " << se);
  CHECK(std::fabs(ma.mean - mb.mean) < 5 * se * std::sqrt(2.0) + 1e-4);
}
