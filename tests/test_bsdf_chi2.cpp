// BSDF sampling routines against their pdfs (tests/chi2.hpp: Pearson's chi-square over a grid of
// directions); the pdf's integral; reciprocity; a white conductor's energy and its directional
// albedo against a numerical integral; glass's reflect/refract choice.
#include "chi2.hpp"
#include "render/bsdf.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <functional>
#include <random>
#include <vector>

using namespace pt;
using namespace pt::test;

namespace {

Vec3 incident(float degrees) {
  const float t = degrees * kPi / 180.f;
  return Vec3(std::sin(t), 0.f, std::cos(t));
}

ShadingMaterial conductor(float alpha, MicrofacetSampling s, Vec3 eta = Vec3(0.2f, 0.9f, 1.1f), Vec3 k = Vec3(3.9f, 2.4f, 2.2f)) {
  Material m;
  m.kind = MaterialKind::Microfacet;
  m.alpha = alpha;
  m.eta = eta;
  m.k = k;
  return resolve_material(m, s);
}

const Vec3 kN(0, 0, 1);
/// This file's 33 chi-square tests together at 1%.
const double kAlpha = sidak_alpha(33);

}  // namespace

TEST_CASE("chi-square: the incomplete gamma function gives known p-values") {
  // chi-square with 1 dof at 3.841: p = 0.05; with 10 dof at 23.209: p = 0.01.
  CHECK(gamma_q(0.5, 3.841459 / 2) == doctest::Approx(0.05).epsilon(1e-4));
  CHECK(gamma_q(5.0, 23.209251 / 2) == doctest::Approx(0.01).epsilon(1e-4));
  CHECK(gamma_q(50.0, 50.0) == doctest::Approx(0.4811864).epsilon(1e-5));
}

TEST_CASE("chi-square: diffuse sampling matches cos/pi") {
  ShadingMaterial d;
  d.kind = MaterialKind::Diffuse;
  d.albedo = Vec3(0.7f);
  const Vec3 wo = incident(40.f);
  const Chi2Result r = chi2_test(
      [&](float a, float b, Vec3& wi) {
        const BsdfSample s = sample_bsdf(d, wo, kN, true, a, b, 0.f);
        wi = s.wi;
        return s.valid;
      },
      [&](const Vec3& wi) { return double(eval_bsdf(d, wo, wi, kN).pdf); }, 400000, 3);
  INFO("chi2 " << r.chi2 << " dof " << r.dof << " p " << r.p);
  CHECK(r.p > kAlpha);
  CHECK(r.outside == 0);
  CHECK(r.pdf_integral == doctest::Approx(1.0).epsilon(2e-3));
}

TEST_CASE("chi-square: microfacet sampling matches its pdf, both samplers, alpha 0.05-0.5, 0-85 degrees") {
  int seed = 10;
  for (MicrofacetSampling s : {MicrofacetSampling::Visible, MicrofacetSampling::Normals})
    for (float alpha : {0.05f, 0.25f, 0.5f})
      for (float deg : {0.f, 30.f, 60.f, 85.f}) {
        const ShadingMaterial m = conductor(alpha, s);
        const Vec3 wo = incident(deg);
        const Chi2Result r = chi2_test(
            [&](float a, float b, Vec3& wi) {
              const BsdfSample bs = sample_bsdf(m, wo, kN, true, a, b, 0.f);
              wi = bs.wi;
              return bs.valid;
            },
            [&](const Vec3& wi) { return double(eval_bsdf(m, wo, wi, kN).pdf); }, 300000, uint32_t(++seed));
        INFO((s == MicrofacetSampling::Visible ? "visible" : "normals")
             << " alpha " << alpha << " at " << deg << " deg: chi2 " << r.chi2 << " dof " << r.dof << " p " << r.p << " integral "
             << r.pdf_integral);
        CHECK(r.p > kAlpha);
        CHECK(r.outside == 0);
        CHECK(r.pdf_integral <= 1.0 + 3e-3);
        if (s == MicrofacetSampling::Visible && deg == 0.f) CHECK(r.pdf_integral > 0.98);
      }
}

TEST_CASE("microfacet: the sample's weight is f cos / pdf, and f is reciprocal") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  for (MicrofacetSampling s : {MicrofacetSampling::Visible, MicrofacetSampling::Normals})
    for (float alpha : {0.05f, 0.25f, 0.5f}) {
      const ShadingMaterial m = conductor(alpha, s);
      int checked = 0;
      for (int i = 0; i < 2000; ++i) {
        const Vec3 wo = incident(85.f * U(rng));
        const BsdfSample bs = sample_bsdf(m, wo, kN, true, U(rng), U(rng), 0.f);
        if (!bs.valid) continue;
        const BsdfEval e = eval_bsdf(m, wo, bs.wi, kN);
        const Vec3 expect = e.f * bs.wi.z / e.pdf;
        CHECK(bs.weight.x == doctest::Approx(expect.x).epsilon(2e-3));
        CHECK(bs.pdf == doctest::Approx(e.pdf).epsilon(2e-3));
        const Vec3 back = eval_bsdf(m, bs.wi, wo, kN).f;
        CHECK(back.y == doctest::Approx(e.f.y).epsilon(1e-4));
        ++checked;
      }
      CHECK(checked > 1000);
    }
}

TEST_CASE("microfacet: a white conductor keeps at most the energy it receives; albedo by sampling equals the integral") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  // Each quadrature is 2M evaluations: the sanitizer build checks the ends only.
  const std::vector<float> angles =
      test::kSanitizerSlowdown > 1 ? std::vector<float>{0.f, 85.f} : std::vector<float>{0.f, 45.f, 70.f, 85.f};
  for (float alpha : {0.05f, 0.25f, 0.5f})
    for (float deg : angles) {
      // k = 1e3: the Fresnel term is 1 to within 1e-5 at every angle.
      const ShadingMaterial m = conductor(alpha, MicrofacetSampling::Visible, Vec3(1.f), Vec3(1000.f));
      const Vec3 wo = incident(deg);
      // Directional albedo by quadrature: f cos sin(theta) over the hemisphere, (theta, phi)
      // midpoints; phi over [0, pi] doubled (f is symmetric about wo's plane). At 2000 x 1000 it is
      // within 1e-5 of 8000 x 4000 at alpha 0.05, 85 degrees; 2000 x 250 is 0.03 short there.
      const int nt = 2000, np = 1000;
      double quad = 0;
      for (int it = 0; it < nt; ++it)
        for (int ip = 0; ip < np; ++ip) {
          const double theta = (it + 0.5) / nt * 0.5 * kPi, phi = (ip + 0.5) / np * kPi;
          const Vec3 wi = grid_direction(std::cos(theta), phi);
          quad += double(eval_bsdf(m, wo, wi, kN).f.x) * std::cos(theta) * std::sin(theta);
        }
      quad *= 2 * (0.5 * kPi / nt) * (kPi / np);
      double sum = 0, sum2 = 0, most = 0;
      const int n = 200000;
      for (int i = 0; i < n; ++i) {
        const BsdfSample bs = sample_bsdf(m, wo, kN, true, U(rng), U(rng), 0.f);
        const double w = bs.valid ? bs.weight.x : 0.0;
        most = std::max(most, w);
        sum += w;
        sum2 += w * w;
      }
      CHECK_MESSAGE(most <= 1.0 + 1e-4, "a sample carries more than it received");
      const double mean = sum / n, sigma = std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n);
      INFO("alpha " << alpha << " at " << deg << " deg: quadrature " << quad << ", sampled " << mean << " +- " << sigma);
      CHECK(quad <= 1.0 + 2e-3);
      CHECK(mean <= 1.0);
      CHECK(std::fabs(mean - quad) < 1e-3 + 4 * sigma);
      // Single scattering loses what the masking hides: little at normal incidence.
      if (deg == 0.f) CHECK(mean > (alpha < 0.3f ? 0.98 : 0.93));
    }
}

TEST_CASE("glass picks reflection with probability F (chi-square, 1 dof); refraction and mirror are exact") {
  std::mt19937 rng(13);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  ShadingMaterial g;
  g.kind = MaterialKind::Glass;
  g.reflectance = g.transmittance = Vec3(1.f);
  g.ior = 1.5f;
  for (bool front : {true, false})
    for (float deg : {0.f, 30.f, 60.f, 85.f}) {
      const Vec3 wo = incident(deg);
      const float eta = front ? 1.5f : 1.f / 1.5f;
      const double F = fresnel_dielectric(wo.z, eta);
      const int n = 100000;
      int reflected = 0;
      for (int i = 0; i < n; ++i) {
        const BsdfSample s = sample_bsdf(g, wo, kN, front, U(rng), U(rng), U(rng));
        REQUIRE(s.valid);
        CHECK(std::fabs(glm::length(s.wi) - 1.f) < 1e-4f);
        reflected += s.wi.z > 0.f;
      }
      if (F >= 1.0) {
        CHECK(reflected == n);  // total internal reflection
        continue;
      }
      const double e1 = F * n, e0 = (1 - F) * n;
      const double chi2 = (reflected - e1) * (reflected - e1) / e1 + (n - reflected - e0) * (n - reflected - e0) / e0;
      INFO((front ? "entering" : "leaving") << " at " << deg << " deg: F " << F << ", reflected " << reflected);
      CHECK(gamma_q(0.5, 0.5 * chi2) > kAlpha);
    }
  ShadingMaterial r = g;
  r.kind = MaterialKind::Refraction;
  const Vec3 wo = incident(30.f);
  const BsdfSample s = sample_bsdf(r, wo, kN, true, 0.5f, 0.5f, 0.f);
  // Snell: sin_t = sin_i / 1.5.
  CHECK(std::sqrt(s.wi.x * s.wi.x + s.wi.y * s.wi.y) == doctest::Approx(std::sin(30.f * kPi / 180.f) / 1.5f).epsilon(1e-4));
  CHECK(s.wi.z < 0.f);
  ShadingMaterial mi;
  mi.kind = MaterialKind::Mirror;
  mi.reflectance = Vec3(0.8f);
  const BsdfSample m = sample_bsdf(mi, wo, kN, true, 0.3f, 0.7f, 0.f);
  CHECK(m.wi.x == doctest::Approx(-wo.x));
  CHECK(m.wi.z == doctest::Approx(wo.z));
  CHECK(m.weight.x == doctest::Approx(0.8f));
}

TEST_CASE("microfacet: erfinv inverts erf; conductor Fresnel matches its normal-incidence closed form") {
  for (float x = -0.999f; x < 1.f; x += 0.037f) CHECK(std::erf(erfinv(x)) == doctest::Approx(x).epsilon(2e-5));
  const float e = 0.2f, k = 3.9f;
  CHECK(fresnel_conductor(1.f, e, k) == doctest::Approx(((e - 1) * (e - 1) + k * k) / ((e + 1) * (e + 1) + k * k)).epsilon(1e-5));
  CHECK(fresnel_conductor(0.f, e, k) == doctest::Approx(1.f).epsilon(1e-5));
  // At every angle: Born and Wolf's amplitudes in complex double precision.
  for (const auto& [eta, kappa] : {std::pair{0.2f, 3.9f}, std::pair{1.1f, 6.7f}, std::pair{2.7f, 0.3f}, std::pair{0.05f, 1.f}})
    for (double c = 0.0; c <= 1.0; c += 0.0625) {
      using C = std::complex<double>;
      const C n(eta, kappa), cos_t = std::sqrt(C(1.0) - (1.0 - c * c) / (n * n));
      const double r = 0.5 * (std::norm((n * c - cos_t) / (n * c + cos_t)) + std::norm((c - n * cos_t) / (c + n * cos_t)));
      CAPTURE(eta);
      CAPTURE(c);
      CHECK(fresnel_conductor(float(c), eta, kappa) == doctest::Approx(r).epsilon(1e-5));
    }
}
