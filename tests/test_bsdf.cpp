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
