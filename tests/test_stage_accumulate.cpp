// accumulate: sums in sample order, non-finite samples dropped and counted, double accumulators.
#include "render/stages.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace pt;

TEST_CASE("accumulate sums each pixel's samples in sample order, drops non-finite ones") {
  Film film(4, 1);
  PathQueue paths;
  std::vector<float> vals = {1e8f, 1.f, -1e8f, 1e-3f, NAN, 2.f, INFINITY};
  for (size_t k = 0; k < vals.size(); ++k) {
    const size_t i = paths.start(uint32_t(k % 2), uint32_t(k / 2));
    paths.add_radiance(i, Vec3(vals[k]));
  }
  TraceCounters c;
  accumulate_stage(paths, film, c);
  CHECK(c.nonfinite_samples == 2);
  // Pixel 0: 1e8, -1e8, NaN(dropped), inf(dropped); pixel 1: 1, 1e-3, 2.
  double p0 = 0, p1 = 0;
  p0 += double(1e8f);
  p0 += double(-1e8f);
  p1 += 1.0;
  p1 += double(1e-3f);
  p1 += 2.0;
  CHECK(film.n[0] == 2);
  CHECK(film.n[1] == 3);
  CHECK(film.sum_r[0] == p0);
  CHECK(film.sum_r[1] == p1);
  CHECK(std::isfinite(film.mean(0).x));
}

TEST_CASE("double accumulators: a million samples of 0.1 do not drift") {
  Film film(1, 1);
  for (int i = 0; i < 1000000; ++i) film.add(0, Vec3(0.1f));
  CHECK(film.mean(0).x == doctest::Approx(0.1f).epsilon(1e-6));
}

TEST_CASE("accumulate's runs of one pixel give the sums add() gives sample by sample") {
  // Pixel-major paths as the generate stage makes them: runs of 1, 63, 64, 65 and 200 samples
  // (the stage takes at most 64 at a time), non-finite ones among them, every moment kept.
  Film runs(5, 1, true, true), one_by_one(5, 1, true, true);
  PathQueue paths;
  Pcg32 g(3, 1);
  const uint32_t lengths[] = {1, 63, 64, 65, 200};
  for (uint32_t p = 0; p < 5; ++p)
    for (uint32_t s = 0; s < lengths[p]; ++s) {
      const size_t i = paths.start(p, s);
      Vec3 L(float(g.u01()) * 3.f, float(g.u01()), float(g.u01()) * 1e-3f);
      if (s % 37 == 5) L.y = NAN;
      paths.add_radiance(i, L);
    }
  TraceCounters c, c2;
  accumulate_stage(paths, runs, c);
  for (size_t i = 0; i < paths.size(); ++i) accumulate_sample(one_by_one, paths.pixel[i], paths.radiance(i), c2);
  CHECK(c.nonfinite_samples == c2.nonfinite_samples);
  CHECK(c.nonfinite_samples > 0);
  for (uint32_t p = 0; p < 5; ++p) {
    CHECK(runs.n[p] == one_by_one.n[p]);
    for (auto [a, b] : {std::pair{&runs.sum_r, &one_by_one.sum_r},
                        {&runs.sum_g, &one_by_one.sum_g},
                        {&runs.sum_b, &one_by_one.sum_b},
                        {&runs.sum_y, &one_by_one.sum_y},
                        {&runs.sum_y2, &one_by_one.sum_y2},
                        {&runs.sum_r2, &one_by_one.sum_r2},
                        {&runs.sum_g2, &one_by_one.sum_g2},
                        {&runs.sum_b2, &one_by_one.sum_b2}})
      CHECK((*a)[p] == (*b)[p]);
  }
}
