// Diffuse bounces aimed at specular spheres (render/guiding.hpp): the mixture's pdf integrates to
// one, its samples follow it, and a render with it converges to the image without it.
#include "render/guiding.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

namespace {

/// Two spheres above a receiver at the origin facing +z: one wholly above its horizon, one half
/// below it; a third the receiver is inside of (never aimed at).
GuideTargets three_targets(float q) {
  GuideTargets t;
  t.q = q;
  t.count = 3;
  const float c[3][4] = {{0.5f, 0.2f, 1.5f, 0.6f}, {-2.f, 0.5f, 0.f, 0.8f}, {0.f, 0.f, 0.1f, 0.5f}};
  for (int j = 0; j < 3; ++j) t.cx[j] = c[j][0], t.cy[j] = c[j][1], t.cz[j] = c[j][2], t.r[j] = c[j][3];
  return t;
}

Vec3 sphere_direction(double ct, double phi) {
  const double st = std::sqrt(std::max(0.0, 1 - ct * ct));
  return Vec3(float(st * std::cos(phi)), float(st * std::sin(phi)), float(ct));
}

}  // namespace

TEST_CASE("guiding: the cones of the targets a receiver can aim at") {
  const GuideCones c = guide_cones(three_targets(0.3f), Vec3(0.f), Vec3(0, 0, 1));
  CHECK(c.q == doctest::Approx(0.3f));
  // Sphere 0 at distance 1.63 with r 0.6; sphere 1 at 2.06 with r 0.8; sphere 2 contains the point.
  const double d0 = std::sqrt(0.25 + 0.04 + 2.25), d1 = std::sqrt(4.0 + 0.25);
  const double o0 = 2 * M_PI * (1 - std::sqrt(1 - 0.36 / (d0 * d0))), o1 = 2 * M_PI * (1 - std::sqrt(1 - 0.64 / (d1 * d1)));
  CHECK(c.cos_max[0] == doctest::Approx(std::sqrt(1 - 0.36 / (d0 * d0))));
  CHECK(c.cos_max[2] > 1.f);  // inside: not aimed at
  CHECK(c.cos_max[3] > 1.f);  // no fourth target
  CHECK(c.density == doctest::Approx(1 / (o0 + o1)).epsilon(1e-5));
  CHECK(c.cdf[0] == doctest::Approx(o0 / (o0 + o1)).epsilon(1e-5));
  CHECK(c.cdf[3] == doctest::Approx(1.0));
  // A receiver with no target above its horizon does not aim.
  GuideTargets one = three_targets(0.3f);
  one.count = 1;
  CHECK(guide_cones(one, Vec3(0.f), Vec3(0, 0, -1)).q == 0.f);
}

TEST_CASE("guiding: the mixture's pdf integrates to one and its samples follow it") {
  const Vec3 n(0, 0, 1);
  const GuideCones c = guide_cones(three_targets(0.3f), Vec3(0.f), n);
  // The pdf over the sphere by a midpoint rule (the cone edges cost a few parts in 1e4).
  double integral = 0;
  const int nt = 1000, np = 1000;
  for (int it = 0; it < nt; ++it)
    for (int ip = 0; ip < np; ++ip) {
      const double ct = -1 + 2 * (it + 0.5) / nt, phi = 2 * M_PI * (ip + 0.5) / np;
      integral += guided_pdf(c, n, sphere_direction(ct, phi));
    }
  integral *= (2.0 / nt) * (2 * M_PI / np);
  CHECK(integral == doctest::Approx(1.0).epsilon(2e-3));
  // E[g / pdf] over the samples is the integral of g, for g: the cosine over pi (1), each cone's
  // indicator above the horizon, and the four quadrants of the upper hemisphere (pi / 2 each). A
  // sampling that did not follow its pdf on any of them would miss it.
  const int N = 400000;
  Pcg32 rng(11, 3);
  auto u = [&] { return float(rng.next() >> 8) * 0x1p-24f; };
  double cosine = 0, cone[2] = {0, 0}, quadrant[4] = {0, 0, 0, 0};
  int invalid = 0;
  const Vec3 albedo(0.5f);
  for (int i = 0; i < N; ++i) {
    const float u1 = u(), u2 = u(), u3 = u();  // (in this order: arguments' order is unspecified)
    const BsdfSample bs = guided_diffuse_sample(c, albedo, n, u1, u2, u3);
    const Vec3 wi = bs.wi, weight = bs.weight;
    const float pdf = bs.pdf;
    if (!bs.valid) {
      ++invalid;
      continue;
    }
    CHECK(pdf == doctest::Approx(guided_pdf(c, n, wi)).epsilon(1e-6));
    CHECK(weight.x == doctest::Approx(0.5f * wi.z / (kPi * pdf)).epsilon(1e-5));
    cosine += wi.z / kPi / pdf;
    for (int j = 0; j < 2; ++j) cone[j] += (wi.x * c.ax[j] + wi.y * c.ay[j] + wi.z * c.az[j] >= c.cos_max[j]) ? 1.0 / pdf : 0.0;
    quadrant[(wi.x > 0 ? 1 : 0) + (wi.y > 0 ? 2 : 0)] += 1.0 / pdf;
  }
  MESSAGE(invalid << " of " << N << " samples below the horizon");
  CHECK(invalid < N / 10);  // only the half-buried sphere's lower part
  CHECK(cosine / N == doctest::Approx(1.0).epsilon(0.01));
  // The cones' solid angles above the horizon, by the same midpoint rule.
  for (int j = 0; j < 2; ++j) {
    double omega = 0;
    for (int it = 0; it < nt; ++it)
      for (int ip = 0; ip < np; ++ip) {
        const double ct = (it + 0.5) / nt, phi = 2 * M_PI * (ip + 0.5) / np;
        const Vec3 d = sphere_direction(ct, phi);
        omega += (d.x * c.ax[j] + d.y * c.ay[j] + d.z * c.az[j] >= c.cos_max[j]) ? 1.0 : 0.0;
      }
    omega *= (1.0 / nt) * (2 * M_PI / np);
    CAPTURE(j);
    CHECK(cone[j] / N == doctest::Approx(omega).epsilon(0.01));
  }
  for (double q : quadrant) CHECK(q / N == doctest::Approx(M_PI / 2).epsilon(0.01));
}

TEST_CASE("guiding: CBspheres aimed at its spheres converges to the image without") {
  const Scene scene = load_dae(test::shared_scene("sky/CBspheres.dae"));
  test::ImageMean m[2];
  for (int k = 0; k < 2; ++k) {
    RenderSettings s = test::small_settings(48, 36, 256);
    s.max_depth = 5;
    s.guide_specular = k == 0 ? 0.f : 0.25f;
    s.seed = uint64_t(k + 1);
    m[k] = test::image_mean(Renderer(scene, s).render().image);
  }
  MESSAGE("without " << m[0].mean << " +- " << m[0].stderr_ << ", aimed " << m[1].mean << " +- " << m[1].stderr_);
  CHECK(m[1].mean == doctest::Approx(m[0].mean).epsilon(0.01));
}
