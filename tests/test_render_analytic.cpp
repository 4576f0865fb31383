// Whole renders with analytic answers, bounds from the estimator's variance (5 sigma).
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {

RenderSettings inside_camera(int w, int h, int spp, int depth) { return test::inside_camera(w, h, spp, depth, Vec3(0.3f, 0.2f, -1.f)); }

}  // namespace

TEST_CASE("furnace: inside a closed diffuse sphere emitting Le, every pixel converges to Le / (1 - albedo)") {
  for (float albedo : {0.5f, 0.9f}) {
    Scene s = test::emitting_furnace(albedo, 12, 24, "furnace");
    REQUIRE(s.features.emissive_triangle_lights);
    RenderSettings set = inside_camera(16, 12, 64, 10000);
    Renderer r(s, set);
    RenderOutput out = r.render();
    const double expected = 1.0 / (1.0 - albedo);
    test::PixelStats st = test::stats_against(out, expected);
    const double rays_per_path = double(out.stats.counters.rays()) / double(out.stats.samples);
    MESSAGE("albedo " << albedo << ": mean " << st.mean << " +- " << st.se << " (expected " << expected << "), worst pixel z " << st.worst_z
                      << ", " << rays_per_path << " rays per path");
    CHECK(std::fabs(st.mean - expected) < 5 * st.se);
    CHECK(st.worst_z < 6.0);
    CHECK(out.stats.counters.nonfinite_samples == 0);
  }
}

TEST_CASE("point light at the centre of a diffuse sphere: albedo I / (pi R^2 (1 - albedo))") {
  const float R = 2.f, I = 5.f, albedo = 0.6f;
  Scene s;
  s.source = "point-furnace";
  Material m;
  m.albedo = Vec3(albedo);
  uint32_t mid = s.add_material(m);
  s.spheres.add(Vec3(0.f), R, mid);
  Light L;
  L.kind = LightKind::Point;
  L.position = Vec3(0.f);
  L.radiance = Vec3(I);
  s.lights.push_back(L);
  s.finalize();
  RenderSettings set = inside_camera(16, 12, 64, 10000);
  Renderer r(s, set);
  RenderOutput out = r.render();
  const double expected = albedo * I / (kPi * R * R * (1 - albedo));
  test::PixelStats st = test::stats_against(out, expected);
  MESSAGE("mean " << st.mean << " +- " << st.se << " (expected " << expected << "), worst pixel z " << st.worst_z);
  CHECK(std::fabs(st.mean - expected) < 5 * st.se);
  CHECK(st.worst_z < 6.0);
}

TEST_CASE("hemisphere and light importance sampling converge to the same image of CBspheres_lambertian") {
  Scene scene = load_dae(test::shared_scene("sky/CBspheres_lambertian.dae"));
  for (int depth : {1, 3}) {
    RenderSettings is = test::small_settings(32, 24, 64);
    is.camera.file_camera = true;
    is.max_depth = depth;
    is.light_samples = 2;
    RenderSettings hs = is;
    hs.hemisphere = true;
    hs.spp = 256;
    hs.light_samples = 4;
    RenderOutput a = Renderer(scene, is).render();
    RenderOutput b = Renderer(scene, hs).render();
    double diff = 0, var = 0, sum_a = 0;
    int outliers = 0;
    const size_t np = a.film.pixels();
    for (size_t p = 0; p < np; ++p) {
      auto mv = [&](const Film& f, double& mu, double& v) {
        uint32_t n = f.n[p];
        mu = f.sum_y[p] / n;
        v = std::max(0.0, (f.sum_y2[p] - n * mu * mu) / (n - 1)) / n;
      };
      double ma, va, mb, vb;
      mv(a.film, ma, va);
      mv(b.film, mb, vb);
      diff += ma - mb;
      var += va + vb;
      sum_a += ma;
      if (std::fabs(ma - mb) > 5 * std::sqrt(va + vb) + 1e-6) ++outliers;
    }
    const double se = std::sqrt(var);
    MESSAGE("-m " << depth << ": image mean difference " << diff / np << " (importance mean " << sum_a / np << "), 1 sigma " << se / np
                  << ", pixels beyond 5 sigma: " << outliers << " of " << np);
    CHECK(std::fabs(diff) < 5 * se);
    CHECK(outliers <= int(np / 200));
  }
}

TEST_CASE("--min-depth: the bounces below it and those from it add up to the whole image, sample for sample") {
  // The same samples trace the same paths whatever is recorded (counter-based numbers), so per
  // pixel, without MIS (whose weights split a bounce's light between two strategies that -m and
  // --min-depth cut differently): bounces 0..4 = bounces 0..k-1 (-m k-1) + bounces k..4
  // (--min-depth k), up to float rounding of the sums.
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(24, 18, 8);
  s.max_depth = 4;
  s.rr = RouletteMode::Off;
  s.mis = false;
  const RenderOutput all = Renderer(scene, s).render();
  for (int k : {1, 2}) {
    CAPTURE(k);
    RenderSettings low_s = s;
    low_s.max_depth = k - 1;
    const RenderOutput low = Renderer(scene, low_s).render();
    RenderSettings high_s = s;
    high_s.min_depth = k;
    const RenderOutput high = Renderer(scene, high_s).render();
    double worst = 0, sum_high = 0, sum_all = 0;
    for (size_t i = 0; i < all.image.px.size(); ++i)
      for (int c = 0; c < 3; ++c) {
        const double a = all.image.px[i][c], b = double(low.image.px[i][c]) + double(high.image.px[i][c]);
        worst = std::max(worst, std::fabs(a - b) / std::max(1e-3, a));
        sum_high += high.image.px[i][c];
        sum_all += a;
      }
    CHECK(worst < 1e-4);
    CHECK(sum_high > 0.0);
    CHECK(sum_high <= sum_all);
    if (k == 2) CHECK(sum_high < 0.9 * sum_all);  // direct light is most of it
  }
}
