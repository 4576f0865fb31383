// adaptive: the convergence stop (-a) and the error-driven allocation of samples (--allocate
// error), on hand-made films and in renders.
#include "render/error_metrics.hpp"
#include "render/integrator.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

using namespace pt;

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

TEST_CASE("allocate: samples go as the square root of each pixel's relative variance, within the budget") {
  // 20x10 pixels, 8 samples each: the left half alternates 0.4 / 0.6, the right half 0.3 / 0.7
  // (four times the variance, the same mean), pixel (0, 0) is outside the cell.
  const int W = 20, H = 10;
  Film film(W, H, false, true);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int k = 0; k < 8; ++k) {
        const float d = x < W / 2 ? 0.1f : 0.2f;
        film.add(uint32_t(y * W + x), Vec3(k % 2 ? 0.5f + d : 0.5f - d));
      }
  const double e_left = film.relative_variance(uint32_t(W + 2)), e_right = film.relative_variance(uint32_t(W + 17));
  CHECK(e_right == doctest::Approx(4 * e_left).epsilon(1e-6));
  // Sample variance of 0.4 / 0.6 over 8 samples: 0.01 * 8 / 7, over 0.5^2 + 0.01.
  CHECK(e_left == doctest::Approx(0.01 * 8 / 7 / 0.26).epsilon(1e-6));
  std::vector<uint8_t> active(size_t(W * H), 1);
  active[0] = 0;
  std::vector<uint32_t> taken(size_t(W * H), 8), target;
  taken[0] = 0;
  const uint64_t budget = 96 * uint64_t(W * H - 1);
  allocate_samples(film, active, taken, budget, 1000, target);
  uint64_t sum = 0;
  for (size_t p = 0; p < target.size(); ++p) {
    sum += target[p];
    if (active[p]) CHECK(target[p] >= taken[p]);
    CHECK(target[p] % kAllocateQuantum == 0);
  }
  CHECK(target[0] == 0u);
  CHECK(sum <= budget);
  CHECK(sum + kAllocateQuantum * uint64_t(W * H) >= budget);  // rounding leaves less than a quantum per pixel
  // Away from the boundary (the 3x3 average mixes its two columns) right gets twice left.
  const double left = target[size_t(5 * W + 3)], right = target[size_t(5 * W + 16)];
  MESSAGE("left " << left << ", right " << right);
  CHECK(right / left == doctest::Approx(2.0).epsilon(0.15));
  CHECK(left > 8);
  // The cap binds: nobody above it, the rest of the budget goes to the others.
  allocate_samples(film, active, taken, budget, 104, target);
  for (size_t p = 1; p < target.size(); ++p) CHECK(target[p] <= 104u);
  CHECK(target[size_t(5 * W + 3)] > uint32_t(left));
  // A budget already spent leaves every target at what the pixel has.
  allocate_samples(film, active, taken, 8 * uint64_t(W * H - 1), 1000, target);
  CHECK(target == taken);
  // A pixel whose 3x3 window saw no variance (the middle of a constant 5x5 block) still gets a
  // share: sqrt(kAllocateShrink) = 1/8 of a noisy pixel's.
  Film flat(W, H, false, true);
  auto in_block = [&](int p) { return std::abs(p % W - 10) <= 2 && std::abs(p / W - 5) <= 2; };
  for (int p = 0; p < W * H; ++p)
    for (int k = 0; k < 8; ++k) flat.add(uint32_t(p), Vec3(in_block(p) ? 0.5f : (k % 2 ? 0.6f : 0.4f)));
  std::vector<uint8_t> all(size_t(W * H), 1);
  std::vector<uint32_t> eight(size_t(W * H), 8);
  allocate_samples(flat, all, eight, 512 * uint64_t(W * H), 4096, target);
  const uint32_t middle = target[size_t(5 * W + 10)], noisy = target[size_t(5 * W + 2)];
  MESSAGE("constant block's middle " << middle << ", noisy " << noisy);
  CHECK(middle > 8u);
  CHECK(double(middle) == doctest::Approx(noisy / 8.0).epsilon(0.2));
  // Extreme samples (1e30 against 0): the relative variance stays finite (about 8/7, against
  // 0.044 for the rest), the targets valid, the extreme pixel the most sampled, the budget kept.
  Film wild(W, H, false, true);
  for (int p = 0; p < W * H; ++p)
    for (int k = 0; k < 8; ++k) wild.add(uint32_t(p), Vec3(p == 7 ? (k % 2 ? 1e30f : 0.f) : (k % 2 ? 0.6f : 0.4f)));
  allocate_samples(wild, all, eight, 32 * uint64_t(W * H), 256, target);
  uint64_t wsum = 0;
  for (uint32_t t : target) {
    CHECK(t >= 8u);
    CHECK(t <= 256u);
    wsum += t;
  }
  CHECK(wild.relative_variance(7) == doctest::Approx(8.0 / 7.0).epsilon(1e-3));
  CHECK(target[7] > 2 * target[size_t(5 * W + 12)]);
  CHECK(wsum <= 32 * uint64_t(W * H));
}

TEST_CASE("--allocate error: the same mean, lower relMSE than uniform sampling at the same samples") {
  // CBspheres_lambertian through the file's camera (a ceiling lit only by bounced light, the
  // noisiest pixels, and black around the box) gains; the course's view of cornell_spheres at this
  // size (a crop of an evenly lit wall) loses nothing.
  struct Case {
    Scene scene;
    bool file_camera;
    double most;  // allocated relMSE over uniform at most
  };
  Case cases[] = {{load_dae(test::shared_scene("sky/CBspheres_lambertian.dae")), true, 0.8},
                  {load_dae(test::source_path("scenes/cornell_spheres.dae")), false, 1.03}};
  for (Case& k : cases) {
    CAPTURE(k.scene.source);
    const int shrink = test::kSanitizerSlowdown > 1 ? 2 : 1;  // half the width and height in the sanitizer build
    RenderSettings s = test::small_settings(64 / shrink, 48 / shrink, 384);
    s.camera.file_camera = k.file_camera;
    s.max_depth = 4;
    const RgbImage ref = Renderer(k.scene, s).render().image;
    s.spp = 32;
    s.seed = 7;
    RenderOutput uni = Renderer(k.scene, s).render();
    RenderSettings al = s;
    al.allocate_error = true;
    RenderOutput ada = Renderer(k.scene, al).render();
    REQUIRE(ada.has_rate);
    const uint64_t su = uni.stats.samples, sa = ada.stats.samples;
    MESSAGE("uniform " << su << " samples, allocated " << sa);
    CHECK(sa <= su);
    CHECK(double(sa) >= 0.97 * double(su));
    uint32_t lo = ~0u, hi = 0;
    for (uint32_t n : ada.film.n) {
      lo = std::min(lo, n);
      hi = std::max(hi, n);
    }
    MESSAGE("samples per pixel " << lo << " to " << hi);
    CHECK(lo >= kAllocatePilot);
    CHECK(hi > 32u);
    const double eu = image_error(uni.image, ref).relmse, ea = image_error(ada.image, ref).relmse;
    MESSAGE("relMSE uniform " << eu << ", allocated " << ea);
    CHECK(ea < k.most * eu);
    const test::ImageMean mu = test::image_mean(uni.image), ma = test::image_mean(ada.image), mr = test::image_mean(ref);
    MESSAGE("mean reference " << mr.mean << ", uniform " << mu.mean << ", allocated " << ma.mean);
    CHECK(std::fabs(ma.mean - mr.mean) < 0.01 * mr.mean);
  }
}
