// The environment light: its direction convention, its sampling against its pdf (chi-square), and
// whole renders with known answers under constant and varying maps.
#include "chi2.hpp"
#include "render/bsdf.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <memory>

using namespace pt;

namespace {

/// A map of w x h texels: a sky gradient, a bright broad spot, and a black band (nothing to sample).
RgbImage test_map(int w, int h, bool sun) {
  RgbImage img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v = (float(y) + 0.5f) / float(h), u = (float(x) + 0.5f) / float(w);
      Vec3 L = Vec3(0.3f, 0.5f, 1.f) * (1.2f - v) + Vec3(0.1f) * u;
      const float du = u - 0.3f, dv = v - 0.35f;
      if (sun) L += Vec3(40.f, 30.f, 20.f) * std::exp(-(du * du + dv * dv) / 0.004f);
      if (y >= h * 3 / 4 && x < w / 4) L = Vec3(0.f);
      img.at(x, y) = L;
    }
  return img;
}

RgbImage constant_map(float L) {
  RgbImage img(32, 16);
  for (auto& p : img.px) p = Vec3(L);
  return img;
}

/// A sphere of radius 1 at the origin, of material m, seen from +z.
Scene sphere_scene(const Material& m) {
  Scene s;
  s.source = "env-sphere";
  s.spheres.add(Vec3(0.f), 1.f, s.add_material(m));
  s.finalize();
  return s;
}

RenderSettings sphere_settings(int w, int h, int spp, int depth, float distance, float vfov) {
  RenderSettings s = test::small_settings(w, h, spp);
  s.max_depth = depth;
  s.camera.has_look = true;
  s.camera.look_from = Vec3(0.f, 0.f, distance);
  s.camera.look_at = Vec3(0.f);
  s.camera.vfov = vfov;
  return s;
}

/// Where the ray meets the unit sphere at the origin (false: it misses).
bool unit_sphere_hit(const Ray& r, Vec3& p) {
  const float b = glm::dot(r.o, r.d), c = glm::dot(r.o, r.o) - 1.f, disc = b * b - c;
  if (disc <= 0.f) return false;
  p = r.o + (-b - std::sqrt(disc)) * r.d;
  return true;
}

}  // namespace

TEST_CASE("environment: the course's direction convention, and uv round trips") {
  // Row 0 straight up; phi = atan2(-z, x) + pi.
  CHECK(env_direction_to_uv(Vec3(0, 1, 0)).y == doctest::Approx(0.f));
  CHECK(env_direction_to_uv(Vec3(0, -1, 0)).y == doctest::Approx(1.f));
  CHECK(env_direction_to_uv(Vec3(1, 0, 0)).x == doctest::Approx(0.5f));
  CHECK(env_direction_to_uv(Vec3(0, 0, -1)).x == doctest::Approx(0.75f));
  CHECK(env_direction_to_uv(Vec3(0, 0, 1)).x == doctest::Approx(0.25f));
  for (float u : {0.1f, 0.4f, 0.77f})
    for (float v : {0.05f, 0.5f, 0.93f}) {
      const Vec2 uv = env_direction_to_uv(env_uv_to_direction(u, v));
      CHECK(uv.x == doctest::Approx(u).epsilon(1e-4));
      CHECK(uv.y == doctest::Approx(v).epsilon(1e-4));
    }
  // A map with one bright texel: eval finds it in that direction.
  RgbImage img(16, 8);
  img.at(12, 2) = Vec3(5.f);
  EnvironmentMap env(img, EnvSampling::Importance);
  CHECK(env.eval(env_uv_to_direction(12.5f / 16.f, 2.5f / 8.f)).x == doctest::Approx(5.f));
  CHECK(env.eval(env_uv_to_direction(4.5f / 16.f, 6.5f / 8.f)).x == doctest::Approx(0.f));
  // The texel's whole cell casts its radiance; the smooth lookup falls off toward its neighbours.
  CHECK(env.eval(env_uv_to_direction(12.9f / 16.f, 2.1f / 8.f)).x == doctest::Approx(5.f));
  CHECK(env.eval_smooth(env_uv_to_direction(12.5f / 16.f, 2.5f / 8.f)).x == doctest::Approx(5.f));
  CHECK(env.eval_smooth(env_uv_to_direction(13.f / 16.f, 2.5f / 8.f)).x == doctest::Approx(2.5f));
}

TEST_CASE("chi-square: environment importance, product and uniform sampling match their pdfs") {
  // The test's grid has the map's resolution, its pole on the map's +Y: every cell is one texel,
  // so the piecewise-constant density is integrated exactly. Its direction (x, y, z) is the map's
  // (x, -z, y), whose chi-square phi is the map's phi - pi. Product sampling is tested for a
  // receiver facing up, one facing the sun, one facing the black band and one edge-on; the first
  // two see most of the light above their horizon.
  struct Case {
    EnvSampling mode;
    Vec3 n;
    uint32_t seed;
  };
  const Vec3 sun = env_uv_to_direction(0.3f, 0.35f);
  const Case cases[] = {{EnvSampling::Importance, Vec3(0, 1, 0), 22u},
                        {EnvSampling::Uniform, Vec3(0, 1, 0), 21u},
                        {EnvSampling::Product, Vec3(0, 1, 0), 23u},
                        {EnvSampling::Product, sun, 24u},
                        {EnvSampling::Product, env_uv_to_direction(0.125f, 0.875f), 25u},
                        {EnvSampling::Product, glm::normalize(Vec3(1.f, 0.f, 1.f)), 26u}};
  for (const Case& k : cases) {
    const EnvironmentMap env(test_map(test::kPhi, test::kTheta, true), k.mode);
    // pdf(d) of a sampled d is the sample's own pdf, but for points on a texel's edge, which the
    // round trip through the direction may put in the neighbour.
    int mismatched = 0, below = 0, drawn = 0;
    const test::Chi2Result r = test::chi2_test(
        [&](float a, float b, Vec3& w) {
          Vec3 d, L;
          float pdf;
          if (!env.sample(a, b, k.n, d, pdf, L)) return false;
          mismatched += std::fabs(pdf / env.pdf(d, k.n) - 1.f) > 1e-3f;
          below += glm::dot(d, k.n) < 0.f;
          ++drawn;
          w = Vec3(d.x, -d.z, d.y);
          return true;
        },
        [&](const Vec3& w) { return double(env.pdf(Vec3(w.x, w.z, -w.y), k.n)); }, 300000, k.seed);
    INFO(env_sampling_name(k.mode) << " n " << k.n.x << " " << k.n.y << " " << k.n.z << ": chi2 " << r.chi2 << " dof " << r.dof << " p "
                                   << r.p << " integral " << r.pdf_integral << ", below the horizon " << below << " of " << drawn);
    CHECK(mismatched < 300);
    CHECK(r.p > test::sidak_alpha(6));
    CHECK(r.outside == 0);
    CHECK(r.pdf_integral == doctest::Approx(1.0).epsilon(2e-3));
    // Product sampling spends few samples below the receiver's horizon (only in cells that
    // straddle it); the map's own density puts about half there.
    if (k.mode == EnvSampling::Product && k.seed <= 24u) CHECK(below < drawn / 10);
  }
}

TEST_CASE("a diffuse sphere of albedo a under a constant map L: a L on the object, L on the background, at any -m") {
  const float a = 0.6f, L = 2.f;
  Material m;
  m.albedo = Vec3(a);
  const Scene scene = sphere_scene(m);
  for (const EnvSampling mode : {EnvSampling::Importance, EnvSampling::Product})
    for (int depth : {1, 3, 6}) {
      CAPTURE(env_sampling_name(mode));
      RenderSettings s = sphere_settings(32, 32, 128, depth, 4.f, 40.f);
      s.environment = std::make_shared<EnvironmentMap>(constant_map(L), mode);
      Renderer r(scene, s);
      const RenderOutput out = r.render();
      // The sphere (radius 1 at distance 4) covers tan(14.5 deg) / tan(20 deg) = 0.71 of the frame's
      // half-width: the central 12 x 12 pixels are object, the corner pixels background.
      double sum = 0, worst = 0;
      int n = 0;
      for (int y = 10; y < 22; ++y)
        for (int x = 10; x < 22; ++x) {
          const double v = out.image.at(x, y).x;
          sum += v;
          worst = std::max(worst, std::fabs(v / (a * L) - 1));
          ++n;
        }
      const double mean = sum / n;
      MESSAGE(std::string(env_sampling_name(mode))
              << " -m " << depth << ": object mean " << mean << " (a L = " << a * L << "), worst pixel off by " << worst);
      CHECK(mean == doctest::Approx(a * L).epsilon(0.01));
      CHECK(worst < 0.08);
      for (auto [x, y] : {std::pair{0, 0}, {31, 0}, {0, 31}, {31, 31}}) CHECK(out.image.at(x, y).y == doctest::Approx(L).epsilon(1e-5));
    }
}

TEST_CASE("environment importance, product and uniform sampling converge to the same image") {
  Material m;
  m.albedo = Vec3(0.7f, 0.5f, 0.3f);
  const Scene scene = sphere_scene(m);
  const EnvSampling modes[] = {EnvSampling::Importance, EnvSampling::Product, EnvSampling::Uniform};
  RgbImage imgs[3];
  for (int k = 0; k < 3; ++k) {
    RenderSettings s = sphere_settings(16, 16, 1024, 3, 4.f, 40.f);
    s.environment = std::make_shared<EnvironmentMap>(test_map(64, 32, false), modes[k]);
    s.seed = uint64_t(k + 1);
    Renderer r(scene, s);
    imgs[k] = r.render().image;
  }
  const test::ImageMean a = test::image_mean(imgs[0]);
  for (int k = 1; k < 3; ++k) {
    const test::ImageMean b = test::image_mean(imgs[k]);
    MESSAGE("importance " << a.mean << ", " << std::string(env_sampling_name(modes[k])) << " " << b.mean);
    CHECK(a.mean == doctest::Approx(b.mean).epsilon(0.01));
    double err = 0;
    for (size_t i = 0; i < imgs[0].px.size(); ++i)
      err = std::max(err, double(std::fabs(luminance(imgs[0].px[i]) - luminance(imgs[k].px[i]))));
    CHECK(err < 0.05 * a.mean);
  }
}

TEST_CASE("a conductor sphere under a constant map: each pixel is L times the directional albedo at its viewing angle") {
  const float L = 1.5f;
  Material m;
  m.kind = MaterialKind::Microfacet;
  m.alpha = 0.3f;
  m.eta = Vec3(0.2f, 0.92f, 1.1f);  // copper's
  m.k = Vec3(3.91f, 2.45f, 2.14f);
  const Scene scene = sphere_scene(m);
  const ShadingMaterial sm = resolve_material(m);
  // Directional albedo (green channel) at cos_o = i / 64 by quadrature of f cos over (theta, phi).
  std::vector<double> albedo(65, 0.0);
  for (int i = 1; i <= 64; ++i) {
    const float c = float(i) / 64.f;
    const Vec3 wo(std::sqrt(std::max(0.f, 1.f - c * c)), 0.f, c);
    const int nt = 400, np = 400;
    double q = 0;
    for (int it = 0; it < nt; ++it)
      for (int ip = 0; ip < np; ++ip) {
        const double th = (it + 0.5) / nt * 0.5 * kPi, ph = (ip + 0.5) / np * kPi;
        const Vec3 wi = test::grid_direction(std::cos(th), ph);
        q += double(eval_bsdf(sm, wo, wi, Vec3(0, 0, 1)).f.y) * std::cos(th) * std::sin(th);
      }
    albedo[size_t(i)] = 2 * q * (0.5 * kPi / nt) * (kPi / np);
  }
  for (const EnvSampling mode : {EnvSampling::Importance, EnvSampling::Product}) {
    CAPTURE(env_sampling_name(mode));
    RenderSettings s = sphere_settings(24, 24, 512, 2, 40.f, 3.6f);
    s.environment = std::make_shared<EnvironmentMap>(constant_map(L), mode);
    Renderer r(scene, s);
    const RenderOutput out = r.render();
    const Camera cam = make_camera(scene, s.width, s.height, s.camera);
    double sum_rel = 0, worst = 0;
    int n = 0;
    for (int y = 0; y < s.height; ++y)
      for (int x = 0; x < s.width; ++x) {
        // Only pixels whose whole footprint is on the sphere, seen at cos > 0.25.
        bool inside = true;
        for (float cx : {0.f, 1.f})
          for (float cy : {0.f, 1.f}) {
            Vec3 p;
            inside =
                inside && unit_sphere_hit(cam.generate_ray((float(x) + cx) / float(s.width), 1.f - (float(y) + cy) / float(s.height)), p);
          }
        Vec3 p;
        const Ray c = cam.generate_ray((float(x) + 0.5f) / float(s.width), 1.f - (float(y) + 0.5f) / float(s.height));
        if (!inside || !unit_sphere_hit(c, p)) continue;
        const float cos_o = -glm::dot(glm::normalize(p), c.d);
        if (cos_o < 0.25f) continue;
        const float t = cos_o * 64.f;
        const int i = std::min(63, int(t));
        const double expect = L * (albedo[size_t(i)] + (albedo[size_t(i) + 1] - albedo[size_t(i)]) * (t - float(i)));
        const double rel = out.image.at(x, y).y / expect - 1;
        sum_rel += rel;
        worst = std::max(worst, std::fabs(rel));
        ++n;
      }
    MESSAGE(n << " pixels: mean relative error " << sum_rel / n << ", worst " << worst);
    CHECK(n > 150);
    CHECK(std::fabs(sum_rel / n) < 0.01);
    CHECK(worst < 0.05);
  }
}

TEST_CASE("environment sampling: the guided CDF search finds the texel the pdf reads, on black rows and up to u = 1") {
  // Mostly black (zero-width cells in both CDFs) with a few bright texels; u over a grid that
  // hits the guide tables' boundaries k / 128 and ends at 1 - 2^-12 (a direction drawn at
  // u = 1 - 2^-24 in the last column rounds onto the seam and reads the first column: the map's
  // wrap, not the search).
  RgbImage img(64, 32);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 64; ++x) img.at(x, y) = Vec3(0.f);
  img.at(3, 5) = Vec3(50.f);
  img.at(40, 5) = Vec3(2.f);
  img.at(63, 20) = Vec3(7.f, 1.f, 0.5f);
  img.at(0, 31) = Vec3(1.f);
  // Product sampling's receiver faces the horizon: a cell CDF with zero-width cells of its own.
  const Vec3 n = glm::normalize(Vec3(1.f, 0.2f, 0.5f));
  for (const EnvSampling mode : {EnvSampling::Importance, EnvSampling::Product}) {
    CAPTURE(env_sampling_name(mode));
    const EnvironmentMap env(img, mode);
    size_t valid = 0;
    for (int a = 0; a <= 256; ++a)
      for (int b = 0; b <= 256; ++b) {
        const float u1 = std::min(float(a) / 256.f, 1.f - 0x1p-12f), u2 = std::min(float(b) / 256.f, 1.f - 0x1p-12f);
        Vec3 wi, L;
        float pdf = 0.f;
        if (!env.sample(u1, u2, n, wi, pdf, L)) continue;
        ++valid;
        CAPTURE(u1);
        CAPTURE(u2);
        CHECK(pdf > 0.f);
        CHECK(L.x > 0.f);  // never a black texel
        CHECK(env.pdf(wi, n) == doctest::Approx(pdf).epsilon(1e-3));
      }
    CHECK(valid > 60000);
  }
}

TEST_CASE("environment: the branch-free trig is within a few ulp of libm, with atan2's signs") {
  double es = 0, ec = 0, ea = 0, eacos = 0;
  for (int i = 0; i <= 400000; ++i) {
    const float u = float(i) / 400000.f;  // a turn
    float s, c;
    sincos_2pi(u, s, c);
    es = std::max(es, std::fabs(double(s) - std::sin(2.0 * M_PI * double(u))));
    ec = std::max(ec, std::fabs(double(c) - std::cos(2.0 * M_PI * double(u))));
    const float y = -1.f + 2.f * float(i) / 400000.f;
    eacos = std::max(eacos, std::fabs(double(batch_acos(y)) - std::acos(double(y))));
  }
  for (int i = 0; i <= 600; ++i)
    for (int j = 0; j <= 600; ++j) {
      const float y = -2.f + 4.f * float(i) / 600.f, x = -2.f + 4.f * float(j) / 600.f;
      ea = std::max(ea, std::fabs(double(batch_atan2(y, x)) - std::atan2(double(y), double(x))));
    }
  // An ulp of pi is 2.4e-7: the angles are within 1.5 ulp, sin and cos within 1e-7.
  CHECK(es < 1e-7);
  CHECK(ec < 1e-7);
  CHECK(ea < 3.6e-7);
  CHECK(eacos < 3.6e-7);
  CHECK(batch_atan2(-0.f, -1.f) == -kPi);
  CHECK(batch_atan2(0.f, -1.f) == kPi);
  CHECK(batch_atan2(0.f, 0.f) == 0.f);
  CHECK(batch_atan2(1.f, 0.f) == doctest::Approx(0.5 * kPi));
  CHECK(batch_atan2(-1.f, 0.f) == doctest::Approx(-0.5 * kPi));
}

TEST_CASE("environment: the batch lookups and samples give each entry's one-direction answer") {
  // A sun (a guide range of many cells), black texels, and an odd count of entries (a last block
  // of lanes not full).
  const size_t n = 1001;
  std::vector<float> u1(n), u2(n), nx(n), ny(n), nz(n);
  Pcg32 rng(7, 1);
  for (size_t i = 0; i < n; ++i) {
    u1[i] = float(rng.next() >> 8) * 0x1p-24f;
    u2[i] = float(rng.next() >> 8) * 0x1p-24f;
    const float z = 1.f - 2.f * float(rng.next() >> 8) * 0x1p-24f, phi = 2.f * kPi * float(rng.next() >> 8) * 0x1p-24f;
    const float rr = std::sqrt(std::max(0.f, 1.f - z * z));
    nx[i] = rr * std::cos(phi), ny[i] = z, nz[i] = rr * std::sin(phi);  // receivers facing every way
  }
  u1[0] = 0.f, u2[0] = 0.f, u1[1] = 1.f - 0x1p-24f, u2[1] = 1.f - 0x1p-24f;
  for (const EnvSampling mode : {EnvSampling::Importance, EnvSampling::Product}) {
    CAPTURE(env_sampling_name(mode));
    const EnvironmentMap env(test_map(96, 48, true), mode);
    std::vector<float> x(n), y(n), z(n), r(n), g(n), b(n), pdf(n);
    env.sample(n, u1.data(), u2.data(), {nx.data(), ny.data(), nz.data()},
               {x.data(), y.data(), z.data(), r.data(), g.data(), b.data(), pdf.data()});
    size_t valid = 0;
    for (size_t i = 0; i < n; ++i) {
      const Vec3 nrm(nx[i], ny[i], nz[i]);
      Vec3 wi, L;
      float p = 0.f;
      const bool one = env.sample(u1[i], u2[i], nrm, wi, p, L);
      CHECK(one == (pdf[i] > 0.f));  // a pdf of 0: no sample
      if (!one) continue;
      ++valid;
      CHECK(Vec3(x[i], y[i], z[i]) == wi);
      CHECK(Vec3(r[i], g[i], b[i]) == L);
      CHECK(pdf[i] == p);
    }
    CHECK(valid > n * 7 / 10);
    for (const bool smooth : {false, true}) {
      CAPTURE(smooth);
      std::vector<float> lr(n), lg(n), lb(n), lp(n);
      env.lookup(n, smooth, {x.data(), y.data(), z.data(), lr.data(), lg.data(), lb.data(), lp.data()}, {nx.data(), ny.data(), nz.data()});
      for (size_t i = 0; i < n; ++i) {
        const Vec3 d(x[i], y[i], z[i]);
        CHECK(Vec3(lr[i], lg[i], lb[i]) == (smooth ? env.eval_smooth(d) : env.eval(d)));
        CHECK(lp[i] == env.pdf(d, Vec3(nx[i], ny[i], nz[i])));
      }
    }
  }
}

TEST_CASE("environment product sampling on maps of fewer texels than cells: 1 x 1, 3 x 2 and 1 x 64") {
  // The cells shrink to the texels (min(32, w) x min(16, h)); every sample is a texel's, with the
  // pdf the lookup gives, and the pdf still integrates to 1 over the sphere.
  for (const auto& [w, h] : {std::pair{1, 1}, {3, 2}, {1, 64}}) {
    CAPTURE(w);
    CAPTURE(h);
    RgbImage img(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) img.at(x, y) = Vec3(1.f + float(x) + 0.25f * float(y));
    const EnvironmentMap env(img, EnvSampling::Product);
    for (const Vec3& n : {Vec3(0, 1, 0), Vec3(0, -1, 0), glm::normalize(Vec3(1, 0.3f, -2))}) {
      Pcg32 rng(3, 5);
      int valid = 0, mismatched = 0;
      double estimate = 0;  // E[1 / pdf] over the samples above n's horizon
      const int N = 20000;
      for (int i = 0; i < N; ++i) {
        Vec3 wi, L;
        float pdf;
        if (!env.sample(float(rng.next() >> 8) * 0x1p-24f, float(rng.next() >> 8) * 0x1p-24f, n, wi, pdf, L)) continue;
        ++valid;
        REQUIRE(std::isfinite(pdf));
        // The round trip through the direction loses digits of sin(theta) near a pole, where the
        // pdf goes as 1 / sin(theta) (as for the map's own sampling).
        mismatched += std::fabs(env.pdf(wi, n) / pdf - 1.f) > 1e-3f;
        estimate += glm::dot(wi, n) > 0.f ? 1.0 / pdf : 0.0;
      }
      CHECK(valid > N / 2);
      CHECK(mismatched < N / 100);
      // Over the upper hemisphere of n, where the bound keeps every cell: 2 pi.
      CHECK(estimate / N == doctest::Approx(2 * M_PI).epsilon(0.03));
    }
  }
}
