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
