// Random numbers: PCG32 check values of RAYS.md, and the Owen-scrambled Sobol sampler's
// stratification and uniformity.
#include "core/rng.hpp"

#include <doctest/doctest.h>

#include <set>
#include <vector>

using namespace pt;

TEST_CASE("PCG32 matches RAYS.md's check values") {
  Pcg32 a(42, 1), b(42, 2);
  for (uint32_t want : {0x4df1ccf9u, 0xe5838752u, 0x58ed9e10u, 0xf3e37b51u}) CHECK(a.next() == want);
  for (uint32_t want : {0xff85ecc9u, 0x4de4d2f6u, 0x72eb3394u, 0x16ee6127u}) CHECK(b.next() == want);
}

TEST_CASE("Sobol sampler: the first 16 samples of a 2D pair are a (0,4,2)-net") {
  for (uint32_t pixel : {0u, 17u, 99999u}) {
    for (uint32_t slot : {0u, 4u, 8u, 31u}) {
      // Every elementary interval of area 1/16 (16x1, 8x2, 4x4, 2x8, 1x16) holds exactly one point.
      for (int bx : {1, 2, 4, 8, 16}) {
        const int by = 16 / bx;
        std::set<int> cells;
        for (uint32_t s = 0; s < 16; ++s) {
          PixelSampler ps = PixelSampler::make(SamplerKind::Sobol, 7, pixel, s);
          float u, v;
          ps.get2(2, slot, u, v);
          REQUIRE(u >= 0.f);
          REQUIRE(u < 1.f);
          REQUIRE(v >= 0.f);
          REQUIRE(v < 1.f);
          cells.insert(int(u * bx) * by + int(v * by));
        }
        CHECK(cells.size() == 16);
      }
    }
  }
}

TEST_CASE("Sobol sampler: 1D dimensions are stratified, pairs and pixels decorrelated") {
  std::set<int> strata;
  for (uint32_t s = 0; s < 64; ++s) strata.insert(int(PixelSampler::make(SamplerKind::Sobol, 0, 5, s).get1(1, 7) * 64));
  CHECK(strata.size() == 64);
  // Different pixels and different slots give different sequences.
  float a = PixelSampler::make(SamplerKind::Sobol, 0, 5, 3).get1(1, 7), b = PixelSampler::make(SamplerKind::Sobol, 0, 6, 3).get1(1, 7),
        c = PixelSampler::make(SamplerKind::Sobol, 0, 5, 3).get1(1, 8);
  CHECK(a != b);
  CHECK(a != c);
  // Mean and correlation over many pixels of the first sample: uniform and uncorrelated.
  double su = 0, sv = 0, suv = 0;
  const int n = 200000;
  for (int p = 0; p < n; ++p) {
    float u, v;
    PixelSampler::make(SamplerKind::Sobol, 3, uint32_t(p), 0).get2(0, 4, u, v);
    su += u, sv += v, suv += double(u) * v;
  }
  CHECK(su / n == doctest::Approx(0.5).epsilon(0.01));
  CHECK(sv / n == doctest::Approx(0.5).epsilon(0.01));
  CHECK(suv / n - (su / n) * (sv / n) == doctest::Approx(0.0).epsilon(0.005));
}

TEST_CASE("sobol_get2_many and sobol_get1_many draw PixelSampler::get2's and get1's numbers for a batch, from the pixel or the fields") {
  Pcg32 g(7, 3);
  constexpr size_t n = 300;
  std::vector<uint32_t> pixel(n), sample(n), bounce(n);
  for (size_t i = 0; i < n; ++i) {
    pixel[i] = g.next() % 1000000u;
    sample[i] = i < 20 ? uint32_t(i) : g.next() % 5000u;
    bounce[i] = g.next() % 12u;
  }
  for (uint64_t seed : {0ull, 12345ull, 0xfffffffffull}) {
    for (uint32_t slot : {0u, 4u, 8u, 29u}) {
      std::vector<float> u(n), v(n), w(n), su(n), sv(n), sw(n);
      sobol_get2_many(seed, pixel.data(), sample.data(), bounce.data(), slot, n, u.data(), v.data());
      sobol_get1_many(seed, pixel.data(), sample.data(), bounce.data(), slot, n, w.data());
      // The overloads over the samplers' own fields (the shade stage's batches).
      std::vector<uint32_t> fseed(n), frev(n);
      for (size_t i = 0; i < n; ++i) {
        const PixelSampler ps = PixelSampler::make(SamplerKind::Sobol, seed, pixel[i], sample[i]);
        fseed[i] = ps.seed, frev[i] = ps.rev_index;
      }
      sobol_get2_many(fseed.data(), frev.data(), bounce.data(), slot, n, su.data(), sv.data());
      sobol_get1_many(fseed.data(), frev.data(), bounce.data(), slot, n, sw.data());
      size_t differ = 0, differ1 = 0, differ_fields = 0;
      for (size_t i = 0; i < n; ++i) {
        const PixelSampler ps = PixelSampler::make(SamplerKind::Sobol, seed, pixel[i], sample[i]);
        float a, b;
        ps.get2(bounce[i], slot, a, b);
        const float c = ps.get1(bounce[i], slot);
        differ += a != u[i] || b != v[i];
        differ1 += c != w[i];
        differ_fields += a != su[i] || b != sv[i] || c != sw[i];
      }
      CHECK(differ == 0);
      CHECK(differ1 == 0);
      CHECK(differ_fields == 0);
    }
  }
}

TEST_CASE("the second Sobol dimension is the XOR of its direction numbers") {
  // v_0 = 2^31, v_k = v_{k-1} ^ (v_{k-1} >> 1) (the x+1 polynomial); the value of index i is the
  // XOR of v_k over the set bits k of i, which sobol_dim1_reversed returns bit-reversed.
  uint32_t v[32];
  v[0] = 0x80000000u;
  for (int k = 1; k < 32; ++k) v[k] = v[k - 1] ^ (v[k - 1] >> 1);
  auto direct = [&](uint32_t i) {
    uint32_t x = 0;
    for (int k = 0; k < 32; ++k)
      if (i >> k & 1u) x ^= v[k];
    return reverse_bits32(x);
  };
  Pcg32 g(5, 9);
  size_t differ = 0;
  for (uint32_t i = 0; i < 70000; ++i) differ += sobol_dim1_reversed(i) != direct(i);
  for (int k = 0; k < 100000; ++k) {
    const uint32_t i = g.next();
    differ += sobol_dim1_reversed(i) != direct(i);
  }
  for (uint32_t i : {0xffffffffu, 0x80000000u, 0x7fffffffu, 0xaaaaaaaau}) differ += sobol_dim1_reversed(i) != direct(i);
  CHECK(differ == 0);
}
