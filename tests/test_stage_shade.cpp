// shade: cosine sampling (chi-square), BSDF energy bounds, light-sampled irradiance of a square
// light against the closed form, and the stage's queue outputs.
#include "render/integrator.hpp"
#include "render/shade_vertex.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

TEST_CASE("cosine-weighted sampling matches its pdf (chi-square over (cos theta, phi) bins)") {
  ShadingMaterial m;
  m.kind = MaterialKind::Diffuse;
  m.albedo = Vec3(0.7f);
  const int nc = 10, np = 20, n = 1000000;
  std::vector<int> bins(nc * np, 0);
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  const Vec3 normal(0, 0, 1);
  for (int i = 0; i < n; ++i) {
    BsdfSample s = sample_bsdf(m, normal, normal, true, U(rng), U(rng), U(rng));
    REQUIRE(s.valid);
    float c = s.wi.z, phi = std::atan2(s.wi.y, s.wi.x) + kPi;
    int bc = std::min(nc - 1, int(c * nc)), bp = std::min(np - 1, int(phi / (2 * kPi) * np));
    ++bins[bc * np + bp];
  }
  double chi2 = 0;
  for (int bc = 0; bc < nc; ++bc) {
    double c0 = double(bc) / nc, c1 = double(bc + 1) / nc;
    double expect = n * (c1 * c1 - c0 * c0) / np;  // P(cos in [c0, c1]) = c1^2 - c0^2 for pdf cos/pi
    for (int bp = 0; bp < np; ++bp) chi2 += (bins[bc * np + bp] - expect) * (bins[bc * np + bp] - expect) / expect;
  }
  MESSAGE("chi2 = " << chi2 << " over " << nc * np << " bins");
  CHECK(chi2 < 265.0);  // 199 dof, alpha = 1e-3
  CHECK(cosine_hemisphere_pdf(1.f) == doctest::Approx(kInvPi));
}

TEST_CASE("BSDF energy never exceeds albedo") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  auto mean_weight = [&](const ShadingMaterial& m, const Vec3& wo, bool front) {
    glm::dvec3 sum(0.0);
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
      BsdfSample s = sample_bsdf(m, wo, Vec3(0, 0, 1), front, U(rng), U(rng), U(rng));
      if (s.valid) sum += glm::dvec3(s.weight);
    }
    return Vec3(sum / double(n));
  };
  ShadingMaterial d;
  d.kind = MaterialKind::Diffuse;
  d.albedo = Vec3(0.9f, 0.5f, 0.1f);
  Vec3 w = mean_weight(d, glm::normalize(Vec3(0.3f, 0.2f, 0.9f)), true);
  CHECK(w.x <= 0.9f + 1e-5f);
  CHECK(w.x == doctest::Approx(0.9f));
  CHECK(w.z <= 0.1f + 1e-6f);
  ShadingMaterial mi;
  mi.kind = MaterialKind::Mirror;
  mi.reflectance = Vec3(0.8f);
  CHECK(mean_weight(mi, glm::normalize(Vec3(1, 0, 1)), true).x == doctest::Approx(0.8f));
  ShadingMaterial g;
  g.kind = MaterialKind::Glass;
  g.reflectance = g.transmittance = Vec3(1.f);
  g.ior = 1.5f;
  // Entering glass, radiance is compressed by 1/eta^2 < 1; leaving, total internal reflection and
  // the eta^2 gain balance to at most the transmittance times eta^2 (radiance, not energy).
  Vec3 in = mean_weight(g, glm::normalize(Vec3(0.5f, 0, 1)), true);
  CHECK(in.x <= 1.f);
  CHECK(resolve_material(Material{}).albedo.x == doctest::Approx(0.5f));
}

TEST_CASE("light sampling: irradiance under a square light equals the closed form") {
  // Square of side 2a at height h above the point, radiance L, facing down. Per corner rectangle
  // a x a the form factor is F = (1/pi) x/sqrt(1+x^2) atan(x/sqrt(1+x^2)), x = a/h, so
  // E = 4 pi L F = 4 L x/sqrt(1+x^2) atan(x/sqrt(1+x^2)).
  const float a = 0.5f, h = 1.3f, L = 3.f;
  Scene s;
  s.source = "square";
  Light light;
  light.kind = LightKind::Area;
  light.radiance = Vec3(L);
  light.position = Vec3(0, h, 0);
  light.direction = Vec3(0, -1, 0);
  light.edge_u = Vec3(2 * a, 0, 0);
  light.edge_v = Vec3(0, 0, 2 * a);
  light.area = 4 * a * a;
  s.lights.push_back(light);
  LightSet ls = LightSet::build(s, 1);
  const double x = a / h, q = x / std::sqrt(1 + x * x);
  const double closed = 4 * L * q * std::atan(q);
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  const int n = 400000;
  double sum = 0, sum2 = 0;
  for (int i = 0; i < n; ++i) {
    LightSample smp = ls.sample(s, ls.units[0], Vec3(0.f), U(rng), U(rng), U(rng));
    double e = smp.valid ? smp.value.x * std::max(0.f, smp.wi.y) : 0.0;
    sum += e;
    sum2 += e * e;
  }
  double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / (n - 1));
  MESSAGE("estimated E = " << mean << " +- " << se << ", closed form " << closed);
  CHECK(std::fabs(mean - closed) < 5 * se);
  // From behind the one-sided light: nothing.
  LightSample back = ls.sample(s, ls.units[0], Vec3(0, 2 * h, 0), 0.5f, 0.5f, 0.5f);
  CHECK_FALSE(back.valid);
}

TEST_CASE("shade stage: emission at the camera hit, l shadow rays per light, one continuation") {
  Scene scene = load_dae(test::source_path("scenes/cornell_spheres.dae"));
  RenderSettings s = test::small_settings(32, 24, 1);
  s.light_samples = 3;
  s.max_depth = 4;
  Renderer r(scene, s);
  PathQueue paths;
  RayQueue rays, next;
  HitQueue hits;
  ShadowQueue shadows;
  // Straight down onto the floor, and straight up into the emissive quad.
  for (int k = 0; k < 2; ++k) {
    size_t i = paths.grow_one();
    paths.beta_r[i] = paths.beta_g[i] = paths.beta_b[i] = 1.f;
    paths.L_r[i] = paths.L_g[i] = paths.L_b[i] = 0.f;
    paths.pixel[i] = uint32_t(k);
    paths.sample[i] = 0;
    paths.depth[i] = 0;
    paths.specular[i] = 0;
    Ray ray;
    ray.o = Vec3(0.1f, 1.f, 0.1f);
    ray.d = k == 0 ? Vec3(0, -1, 0) : Vec3(0, 1, 0);
    rays.push(ray, uint32_t(i));
  }
  TraceCounters c;
  intersect_stage(r.context(), rays, hits, true, c);
  shade_stage(r.context(), rays, hits, paths, next, shadows);
  CHECK(paths.radiance(0).x == 0.f);
  CHECK(paths.radiance(1).x == doctest::Approx(12.f));  // the quad's radiance, seen by a camera ray
  CHECK(shadows.size() == 3);  // the floor: 3 samples of the one area light; the quad: no BSDF
  for (size_t i = 0; i < shadows.size(); ++i) CHECK(shadows.path[i] == 0u);
  REQUIRE(next.size() == 1);
  CHECK(next.path[0] == 0u);
  CHECK(paths.depth[0] == 1);
  CHECK(paths.beta(0).x == doctest::Approx(0.75f));  // white floor albedo
  CHECK(next.ray(0).d.y > 0.f);
}

TEST_CASE("sincos_2pi: sin and cos of 2 pi u within float rounding over all 2^24 grid values") {
  double worst = 0.0;
  for (uint32_t i = 0; i <= (1u << 24); ++i) {
    const float u = float(i) * 0x1p-24f;
    float s, c;
    sincos_2pi(u, s, c);
    const double phi = 2.0 * 3.14159265358979323846 * double(u);
    worst = std::max(worst, std::max(std::fabs(double(s) - std::sin(phi)), std::fabs(double(c) - std::cos(phi))));
  }
  CHECK(worst < 2e-7);
  float s, c;
  sincos_2pi(0.25f, s, c);
  CHECK(s == 1.f);
  CHECK(c == doctest::Approx(0.0).epsilon(1e-7));
}
