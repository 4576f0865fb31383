// Light sampling: irradiance under a square light against the closed form (uniform and product
// area sampling), the product density's MIS pdf and its degenerate cases.
#include "render/lights.hpp"
#include "render/vertex_rules.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <random>

using namespace pt;

/// The area light of the square-light tests: side 2a at height h, facing down, radiance L.
static Scene square_light_scene(float a, float h, float L) {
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
  return s;
}

/// Mean and standard error of the next-event estimate of irradiance at p (normal n) from the
/// scene's one light, n samples.
static double light_irradiance(const Scene& s, const LightSet& ls, const Vec3& p, const Vec3& n, int count, unsigned seed, double& se) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  double sum = 0, sum2 = 0;
  for (int i = 0; i < count; ++i) {
    const LightSample smp = ls.sample(s, ls.units[0], p, n, U(rng), U(rng), U(rng));
    const double e = smp.valid ? smp.value.x * std::max(0.f, glm::dot(smp.wi, n)) : 0.0;
    sum += e;
    sum2 += e * e;
  }
  const double mean = sum / count;
  se = std::sqrt(std::max(0.0, sum2 / count - mean * mean) / (count - 1));
  return mean;
}

TEST_CASE("light sampling: irradiance under a square light equals the closed form") {
  // Square of side 2a at height h above the point, radiance L, facing down. Per corner rectangle
  // a x a the form factor is F = (1/pi) x/sqrt(1+x^2) atan(x/sqrt(1+x^2)), x = a/h, so
  // E = 4 pi L F = 4 L x/sqrt(1+x^2) atan(x/sqrt(1+x^2)).
  const float a = 0.5f, h = 1.3f, L = 3.f;
  const Scene s = square_light_scene(a, h, L);
  const double x = a / h, q = x / std::sqrt(1 + x * x);
  const double closed = 4 * L * q * std::atan(q);
  for (bool product : {false, true}) {
    LightSet ls = LightSet::build(s, 1);
    ls.product_area_sampling = product;
    double se;
    const double mean = light_irradiance(s, ls, Vec3(0.f), Vec3(0, 1, 0), 400000, 9, se);
    MESSAGE((product ? "product" : "uniform") << " sampling: estimated E = " << mean << " +- " << se << ", closed form " << closed);
    CHECK(std::fabs(mean - closed) < 5 * se + 1e-6 * closed);
    // From behind the one-sided light: nothing.
    LightSample back = ls.sample(s, ls.units[0], Vec3(0, 2 * h, 0), Vec3(0, -1, 0), 0.5f, 0.5f, 0.5f);
    CHECK_FALSE(back.valid);
  }
}

TEST_CASE("ambient light sampling: irradiance pi L (1 + n_y) / 2 for any receiver, with less noise around its normal") {
  // Uniform radiance L over the +Y hemisphere: a receiver of normal n gets L times the projected
  // solid angle of the sky above its horizon, pi (1 + n_y) / 2.
  const float L = 2.f;
  Scene s;
  s.source = "ambient";
  Light light;
  light.kind = LightKind::Ambient;
  light.radiance = Vec3(L);
  s.lights.push_back(light);
  for (const Vec3& n : {Vec3(0, 1, 0), glm::normalize(Vec3(1, 0.2f, 0)), Vec3(0, 0, 1), glm::normalize(Vec3(0.3f, -0.8f, 0.2f))}) {
    const double closed = L * M_PI * (1 + n.y) / 2;
    double se[2];
    for (int receiver = 0; receiver < 2; ++receiver) {
      LightSet ls = LightSet::build(s, 1);
      ls.ambient_receiver = receiver != 0;
      const double mean = light_irradiance(s, ls, Vec3(0.f), n, 200000, 4, se[receiver]);
      CAPTURE(receiver);
      CAPTURE(n.y);
      CHECK(std::fabs(mean - closed) < 5 * se[receiver] + 1e-6 * closed);
      // Every sample's pdf is the one MIS reads for its direction.
      for (float u : {0.1f, 0.37f, 0.8f}) {
        const LightSample smp = ls.sample(s, ls.units[0], Vec3(0.f), n, u, 1.f - u, 0.5f);
        if (smp.valid) CHECK(ls.ambient_pdf(smp.wi, n) == doctest::Approx(smp.pdf));
        if (smp.valid) CHECK(smp.wi.y > 0.f);
      }
    }
    MESSAGE("n_y " << n.y << ": standard error around +Y " << se[0] << ", around the normal " << se[1]);
    if (n.y < 0.99f) CHECK(se[1] < se[0]);
  }
}

TEST_CASE("product area-light sampling: unbiased where the light is near, grazing or half below the horizon, and less noisy") {
  // The integrand E = int L cos_s cos_l / d^2 dA over the light, computed by a 2048^2 midpoint sum
  // in double, against 200k product samples; and the product estimate's standard error against
  // uniform area sampling's at the same count.
  const float a = 0.5f, h = 1.f, L = 2.f;
  const Scene s = square_light_scene(a, h, L);
  const Light& light = s.lights[0];
  auto reference = [&](const Vec3& p, const Vec3& n) {
    const int k = 2048;
    double sum = 0;
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j) {
        const glm::dvec3 q = glm::dvec3(light.position) + ((i + 0.5) / k - 0.5) * glm::dvec3(light.edge_u) +
                             ((j + 0.5) / k - 0.5) * glm::dvec3(light.edge_v);
        const glm::dvec3 d = q - glm::dvec3(p);
        const double d2 = glm::dot(d, d), len = std::sqrt(d2);
        const double cs = glm::dot(glm::dvec3(n), d) / len, cl = -glm::dot(glm::dvec3(light.direction), d) / len;
        if (cs > 0 && cl > 0) sum += cs * cl / d2;
      }
    return L * sum * double(light.area) / (double(k) * k);
  };
  struct Case {
    const char* what;
    Vec3 p, n;
  };
  const Case cases[] = {
      {"just below, off the centre (h / 20)", Vec3(0.3f, h - 0.05f, -0.2f), Vec3(0, 1, 0)},
      {"near a corner, tilted", Vec3(0.45f, h - 0.1f, 0.4f), glm::normalize(Vec3(-0.3f, 1.f, 0.2f))},
      {"beside the light, grazing (a wall below it)", Vec3(1.2f * a, h - 0.02f, 0.1f), Vec3(-1, 0, 0)},
      {"half the light below the horizon", Vec3(0.f, 0.2f, 0.f), Vec3(1, 0, 0)},
      {"far away", Vec3(3.f, -20.f, 1.f), Vec3(0, 1, 0)},
  };
  for (const Case& c : cases) {
    const double ref = reference(c.p, c.n);
    LightSet uniform = LightSet::build(s, 1), product = LightSet::build(s, 1);
    uniform.product_area_sampling = false;
    product.product_area_sampling = true;
    double se_u, se_p;
    const double eu = light_irradiance(s, uniform, c.p, c.n, 200000, 3, se_u);
    const double ep = light_irradiance(s, product, c.p, c.n, 200000, 3, se_p);
    MESSAGE(std::string(c.what) << ": reference " << ref << ", product " << ep << " +- " << se_p << ", uniform " << eu << " +- " << se_u);
    CHECK(std::fabs(ep - ref) < 5 * se_p + 1e-4 * ref);
    CHECK(std::fabs(eu - ref) < 5 * se_u + 1e-4 * ref);
    CHECK(se_p < se_u);
  }
}

TEST_CASE("product area-light sampling: a BSDF ray that finds the light gets the pdf the light sample had (MIS)") {
  const Scene s = square_light_scene(0.5f, 1.f, 1.f);
  LightSet ls = LightSet::build(s, 1);
  std::mt19937 rng(21);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  const Vec3 origins[] = {Vec3(0.f), Vec3(0.4f, 0.9f, -0.3f), Vec3(0.7f, 0.95f, 0.f), Vec3(-5.f, -3.f, 2.f)};
  const Vec3 normals[] = {Vec3(0, 1, 0), glm::normalize(Vec3(0.2f, 1.f, -0.4f)), Vec3(-1, 0, 0), glm::normalize(Vec3(1, 1, 0))};
  int checked = 0;
  for (int o = 0; o < 4; ++o)
    for (int i = 0; i < 2000; ++i) {
      const LightSample smp = ls.sample(s, ls.units[0], origins[o], normals[o], U(rng), U(rng), 0.f);
      if (!smp.valid) continue;
      Ray r;
      r.o = origins[o];
      r.d = smp.wi;
      float t, pdf = 0.f;
      Vec3 Le;
      REQUIRE(ls.hit_area_light(r, kInf, t, Le, &pdf, normals[o]));
      CHECK(pdf == doctest::Approx(smp.pdf).epsilon(2e-3));
      ++checked;
    }
  CHECK(checked > 6000);
}

TEST_CASE("product area-light sampling: degenerate corner weights fall back to uniform, never NaN") {
  const Scene s = square_light_scene(0.5f, 1.f, 1.f);
  const Light& light = s.lights[0];
  float w[4];
  // The whole light below the horizon: no corner weight is positive.
  area_light_weights(light, Vec3(0.f), Vec3(0, -1, 0), w);
  for (float x : w) CHECK(x == 1.f);
  // A NaN point.
  area_light_weights(light, Vec3(std::nanf(""), 0.f, 0.f), Vec3(0, 1, 0), w);
  for (float x : w) CHECK(x == 1.f);
  // At a corner (distance 0 to it) and 1e-30 from the light's plane: finite, positive weights.
  area_light_weights(light, light.position - 0.5f * (light.edge_u + light.edge_v), Vec3(0, 1, 0), w);
  for (float x : w) CHECK((std::isfinite(x) && x > 0.f));
  area_light_weights(light, Vec3(0.1f, 1.f - 1e-30f, 0.2f), Vec3(0, 1, 0), w);
  for (float x : w) CHECK((std::isfinite(x) && x > 0.f));
  // Samples stay on the light and their pdf is finite for extreme numbers.
  for (float u : {0.f, 1e-30f, 0.5f, 0x1.fffffep-1f})
    for (float v : {0.f, 1e-30f, 0.5f, 0x1.fffffep-1f}) {
      float x, y;
      const float ww[4] = {1e-20f, 1.f, 1e-20f, 1e20f};
      sample_bilinear(u, v, ww, x, y);
      CHECK((x >= 0.f && x < 1.f && y >= 0.f && y < 1.f));
      CHECK(std::isfinite(bilinear_pdf(x, y, ww)));
    }
}

TEST_CASE("point lights fall off as the file's COLLADA attenuation says, or as --point-falloff overrides") {
  // CBempty: technique_common/point gives constant 1, linear 0, quadratic 0.0016 (Blender's
  // inverse-square lamp of distance 25); its CGL extra gives only the colour.
  const Scene cb = load_dae(test::shared_scene("sky/CBempty.dae"));
  const Light* point = nullptr;
  for (const Light& L : cb.lights)
    if (L.kind == LightKind::Point) point = &L;
  REQUIRE(point);
  CHECK(point->attenuation_given);
  CHECK(point->attenuation.x == doctest::Approx(1.f));
  CHECK(point->attenuation.y == doctest::Approx(0.f));
  CHECK(point->attenuation.z == doctest::Approx(0.0016f).epsilon(0.01));
  Scene s;
  s.source = "point";
  Light L;
  L.kind = LightKind::Point;
  L.radiance = Vec3(10.f);
  L.position = Vec3(0.f, 2.f, 0.f);
  L.attenuation = Vec3(1.f, 0.5f, 0.25f);
  L.attenuation_given = true;
  s.lights.push_back(L);
  const Vec3 p(0.f), n(0.f, 1.f, 0.f);
  auto value = [&](PointFalloff f) {
    const LightSet ls = LightSet::build(s, 1, f);
    const LightSample smp = ls.sample(s, ls.units[0], p, n, 0.5f, 0.5f, 0.5f);
    REQUIRE(smp.valid);
    CHECK(smp.delta);
    CHECK(smp.dist == doctest::Approx(2.f));
    return smp.value.x;
  };
  CHECK(value(PointFalloff::File) == doctest::Approx(10.f / (1.f + 0.5f * 2.f + 0.25f * 4.f)));
  CHECK(value(PointFalloff::InverseSquare) == doctest::Approx(10.f / 4.f));
  CHECK(value(PointFalloff::None) == doctest::Approx(10.f));
  // No attenuation in the file: inverse square.
  s.lights[0] = Light{};
  s.lights[0].kind = LightKind::Point;
  s.lights[0].radiance = Vec3(10.f);
  s.lights[0].position = Vec3(0.f, 2.f, 0.f);
  CHECK(value(PointFalloff::File) == doctest::Approx(10.f / 4.f));
}
