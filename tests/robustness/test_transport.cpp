// Robustness, light-transport cases: scale invariance, stiff furnaces, tiny bright lights, grazing
// light, extreme sample counts and depths, non-finite samples. Each prints what it measured.
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {

Scene scaled(const Scene& base, float k) {
  Scene s = base;
  for (auto* a : {&s.tris.px, &s.tris.py, &s.tris.pz})
    for (float& v : *a) v *= k;
  for (auto* a : {&s.spheres.cx, &s.spheres.cy, &s.spheres.cz, &s.spheres.r})
    for (float& v : *a) v *= k;
  for (Light& l : s.lights) {
    l.position *= k;
    l.edge_u *= k;
    l.edge_v *= k;
    l.area *= k * k;
  }
  s.camera.position *= k;
  s.finalize();
  return s;
}

/// relMSE of the paper's error section: mean over pixels and channels of (x - r)^2 / (r^2 + 0.01).
double rel_mse(const RgbImage& x, const RgbImage& r) {
  double sum = 0;
  for (size_t i = 0; i < x.px.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      double d = double(x.px[i][c]) - double(r.px[i][c]);
      sum += d * d / (double(r.px[i][c]) * r.px[i][c] + 0.01);
    }
  return sum / double(3 * x.px.size());
}

bool all_finite_image(const RgbImage& img) {
  for (auto& p : img.px)
    if (!all_finite(p)) return false;
  return true;
}

}  // namespace

TEST_CASE("scale: the default Cornell box at 1e-4, 1e-2, 1e2 and 1e5 renders the same image") {
  Scene base = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(48, 36, 16);
  s.max_depth = 3;
  s.light_samples = 2;
  s.camera.file_camera = true;
  RenderOutput ref = Renderer(base, s).render();
  RenderSettings other = s;
  other.seed = 99;
  const double noise = rel_mse(Renderer(base, other).render().image, ref.image);
  for (float k : {1e-4f, 1e-2f, 1e2f, 1e5f}) {
    Scene sc = scaled(base, k);
    RenderOutput out = Renderer(sc, s).render();
    const double e = rel_mse(out.image, ref.image);
    const double mean_ratio = test::image_mean(out.image).mean / test::image_mean(ref.image).mean;
    MESSAGE("scale " << k << ": relMSE vs scale 1 = " << e << " (two seeds at scale 1: " << noise << "), mean ratio " << mean_ratio);
    CHECK(e < noise);                                         // same random numbers: closer than two independent renders
    CHECK(mean_ratio == doctest::Approx(1.0).epsilon(0.01));  // no acne darkening, no leaks
  }
}

TEST_CASE("stiff transport: emitting furnace at albedo 0.99 and 0.999, -m 10000, stays unbiased and finishes") {
  for (float albedo : {0.99f, 0.999f}) {
    Scene s = test::emitting_furnace(albedo, 8, 16, "stiff furnace");
    RenderSettings set = test::inside_camera(8, 6, 64 / test::kSanitizerSlowdown, 10000, Vec3(0, 0, -1));
    RenderOutput out = Renderer(s, set).render();
    const double expected = 1.0 / (1.0 - albedo);
    const test::PixelStats st = test::stats_against(out, expected);
    const double mean = st.mean, se = st.se;
    const double path_len = double(out.stats.counters.camera_rays + out.stats.counters.bounce_rays) / double(out.stats.samples);
    MESSAGE("albedo " << albedo << ": mean " << mean << " +- " << se << " (expected " << expected << "), mean path length " << path_len
                      << " segments, " << out.stats.render_seconds << " s");
    CHECK(std::fabs(mean - expected) < 5 * se);
    CHECK(out.stats.counters.nonfinite_samples == 0);
  }
}

TEST_CASE("a light of area 1e-8 and radiance 1e8 gives the irradiance of a light of area 1 and radiance 1") {
  auto irradiance = [](float side, float L, double& se) {
    Scene s;
    Light light;
    light.kind = LightKind::Area;
    light.radiance = Vec3(L);
    light.position = Vec3(0, 10.f, 0);
    light.direction = Vec3(0, -1, 0);
    light.edge_u = Vec3(side, 0, 0);
    light.edge_v = Vec3(0, 0, side);
    light.area = side * side;
    s.lights.push_back(light);
    LightSet ls = LightSet::build(s, 1);
    std::mt19937 rng(4);
    std::uniform_real_distribution<float> U(0.f, 1.f);
    double sum = 0, sum2 = 0;
    const int n = 100000;
    for (int i = 0; i < n; ++i) {
      LightSample smp = ls.sample(s, ls.units[0], Vec3(0.f), Vec3(0, 1, 0), U(rng), U(rng), U(rng));
      double e = smp.valid ? double(smp.value.x) * std::max(0.f, smp.wi.y) : 0.0;
      sum += e;
      sum2 += e * e;
    }
    se = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)) / n);
    return sum / n;
  };
  double se_small, se_big;
  const double small = irradiance(1e-4f, 1e8f, se_small), big = irradiance(1.f, 1.f, se_big);
  // Closed form for the unit square at h = 10 (square side 2a, x = a/h): 4 L q atan(q), q = x/sqrt(1+x^2).
  const double q = 0.05 / std::sqrt(1 + 0.0025), closed_big = 4 * q * std::atan(q), closed_small = 1e8 * 1e-8 / 100.0;
  MESSAGE("area 1e-8 x 1e8: E = " << small << " +- " << se_small << " (point limit " << closed_small << "); area 1 x 1: E = " << big
                                  << " +- " << se_big << " (closed form " << closed_big << ")");
  CHECK(small == doctest::Approx(closed_small).epsilon(1e-5));
  CHECK(std::fabs(big - closed_big) < 5 * se_big + 1e-9);
  CHECK(small == doctest::Approx(big).epsilon(0.005));
}

TEST_CASE("grazing light at 89.9 degrees: the exact cosine, no acne") {
  Scene s;
  s.source = "grazing";
  Material m;
  m.albedo = Vec3(0.8f);
  uint32_t mid = s.add_material(m);
  const float R = 100.f;
  uint32_t a = s.tris.add_vertex(Vec3(-R, 0, -R)), b = s.tris.add_vertex(Vec3(R, 0, -R)), c = s.tris.add_vertex(Vec3(R, 0, R)),
           d = s.tris.add_vertex(Vec3(-R, 0, R));
  s.tris.add_triangle(a, c, b, mid);
  s.tris.add_triangle(a, d, c, mid);
  Light sun;
  sun.kind = LightKind::Directional;
  const float theta = 89.9f * kPi / 180.f;
  sun.direction = Vec3(std::sin(theta), std::cos(theta), 0.f);
  sun.radiance = Vec3(1.f);
  s.lights.push_back(sun);
  s.finalize();
  RenderSettings set = test::small_settings(16, 16, 4);
  set.camera.has_look = true;
  set.camera.look_from = Vec3(0, 5, 0.01f);
  set.camera.look_at = Vec3(0, 0, 0);
  set.camera.vfov = 60.f;
  RenderOutput out = Renderer(s, set).render();
  const double expected = 0.8 / kPi * std::cos(double(theta));
  double lo = 1e9, hi = 0;
  for (auto& p : out.image.px) {
    lo = std::min(lo, double(p.x));
    hi = std::max(hi, double(p.x));
  }
  MESSAGE("pixels in [" << lo << ", " << hi << "], expected " << expected);
  CHECK(lo == doctest::Approx(expected).epsilon(1e-3));
  CHECK(hi == doctest::Approx(expected).epsilon(1e-3));
}

TEST_CASE("-s 1 and -s 65536 on a tiny image; -m 0, 1 and 100") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  for (int spp : {1, 65536}) {
    RenderSettings s = test::small_settings(2, 2, spp);
    s.camera.file_camera = true;
    s.max_depth = 2;
    RenderOutput out = Renderer(scene, s).render();
    MESSAGE("-s " << spp << ": " << out.stats.samples << " samples, mean " << test::image_mean(out.image).mean << ", "
                  << out.stats.render_seconds << " s");
    CHECK(out.stats.samples == uint64_t(spp) * 4);
    CHECK(all_finite_image(out.image));
  }
  double prev = -1;
  for (int m : {0, 1, 100}) {
    RenderSettings s = test::small_settings(24, 18, 16);
    s.camera.file_camera = true;
    s.max_depth = m;
    RenderOutput out = Renderer(scene, s).render();
    double mean = test::image_mean(out.image).mean;
    MESSAGE("-m " << m << ": image mean " << mean);
    CHECK(all_finite_image(out.image));
    CHECK(mean > prev);  // more bounces, more light
    prev = mean;
  }
}

TEST_CASE("non-finite samples are dropped, counted, and never reach a pixel") {
  Scene s = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  // The light quad's emission becomes inf: camera rays that see it carry inf (and inf - inf = NaN
  // downstream would follow); light samples with non-finite values are refused at the source.
  for (Material& m : s.materials)
    if (m.emissive()) m.emission = Vec3(INFINITY, 1.f, 1.f);
  RenderSettings set = test::small_settings(16, 12, 4);
  set.camera.file_camera = true;
  set.max_depth = 2;
  RenderOutput out = Renderer(s, set).render();
  MESSAGE(out.stats.counters.nonfinite_samples << " non-finite samples dropped of "
                                               << out.stats.samples + out.stats.counters.nonfinite_samples);
  CHECK(out.stats.counters.nonfinite_samples > 0);
  CHECK(all_finite_image(out.image));
}
