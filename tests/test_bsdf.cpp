// BSDFs: the energy each sample carries never exceeds the albedo (diffuse, mirror, glass).
#include "render/bsdf.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <random>

using namespace pt;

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

TEST_CASE("microfacet: the branch-free exp, log, erf and erfinv are within their bounds of libm") {
  double ee = 0, el = 0, er = 0, ei = 0;
  for (int i = 0; i <= 200000; ++i) {
    const float x = -87.f + 175.f * float(i) / 200000.f;
    ee = std::max(ee, std::fabs(double(batch_exp(x)) - std::exp(double(x))) / std::exp(double(x)));
    const float y = 4.f * float(i + 1) / 200001.f;
    el = std::max(el, std::fabs(double(batch_log(y)) - std::log(double(y))) / std::max(1.0, std::fabs(std::log(double(y)))));
    const float z = -6.f + 12.f * float(i) / 200000.f;
    er = std::max(er, std::fabs(double(batch_erf(z)) - std::erf(double(z))));
    const float b = -0.9999f + 1.9998f * float(i) / 200000.f;
    ei = std::max(ei, std::fabs(std::erf(double(erfinv(b))) - double(b)));  // erf(erfinv(b)) = b
  }
  CHECK(ee < 1.5e-7);  // relative
  CHECK(el < 1.5e-7);  // relative above 1, absolute below
  CHECK(er < 6e-7);
  CHECK(ei < 1e-6);
  CHECK(batch_exp(-100.f) == 0.f);
}

TEST_CASE("microfacet: visible_slopes over a block of lanes gives each lane's answer alone") {
  // Views from grazing to normal incidence, numbers at the ends of [0, 1) and between.
  constexpr size_t m = MicrofacetLobe::kLanes;
  float c[m], u1[m], u2[m], sx[m], sy[m];
  for (size_t l = 0; l < m; ++l) {
    c[l] = l == 0 ? 1.f : (l == 1 ? 0.f : float(l) / float(m));  // a view on the horizon steps not at all
    u1[l] = l == 2 ? 0.f : float((l * 7) % m) / float(m) + 0.01f;
    u2[l] = l == 3 ? 1.f - 0x1p-24f : float((l * 5) % m) / float(m);
  }
  MicrofacetLobe::visible_slopes(m, c, u1, u2, sx, sy);
  for (size_t l = 0; l < m; ++l) {
    CAPTURE(l);
    float x, y;
    MicrofacetLobe::visible_slopes(1, &c[l], &u1[l], &u2[l], &x, &y);
    CHECK(x == sx[l]);
    CHECK(y == sy[l]);
    if (l != 1) CHECK(std::isfinite(sx[l]));
  }
}
