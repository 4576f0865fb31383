// Sampling routines: the cosine-weighted hemisphere against its pdf (chi-square), sincos_2pi.
#include "render/guided_cdf.hpp"
#include "render/sampling.hpp"
#include "render/bsdf.hpp"
#include "render_util.hpp"
#include "test_util.hpp"

#include <doctest/doctest.h>

#include <random>

using namespace pt;

TEST_CASE("cosine-weighted sampling matches its pdf (chi-square over (cos theta, phi) bins)") {
  ShadingMaterial m;
  m.kind = MaterialKind::Diffuse;
  m.albedo = Vec3(0.7f);
  const int nc = 10, np = 20, n = 1000000;
  std::vector<int> bins(nc * np, 0);
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  const Vec3 normal(0, 0, 1);
  for (int i = 0; i < n; ++i) {
    BsdfSample s = sample_bsdf(m, normal, normal, true, U(rng), U(rng), U(rng));
    REQUIRE(s.valid);
    float c = s.wi.z, phi = std::atan2(s.wi.y, s.wi.x) + kPi;
    int bc = std::min(nc - 1, int(c * nc)), bp = std::min(np - 1, int(phi / (2 * kPi) * np));
    ++bins[bc * np + bp];
  }
  double chi2 = 0;
  for (int bc = 0; bc < nc; ++bc) {
    double c0 = double(bc) / nc, c1 = double(bc + 1) / nc;
    double expect = n * (c1 * c1 - c0 * c0) / np;  // P(cos in [c0, c1]) = c1^2 - c0^2 for pdf cos/pi
    for (int bp = 0; bp < np; ++bp) chi2 += (bins[bc * np + bp] - expect) * (bins[bc * np + bp] - expect) / expect;
  }
  MESSAGE("chi2 = " << chi2 << " over " << nc * np << " bins");
  CHECK(chi2 < 265.0);  // 199 dof, alpha = 1e-3
  CHECK(cosine_hemisphere_pdf(1.f) == doctest::Approx(kInvPi));
}

TEST_CASE("sincos_2pi: sin and cos of 2 pi u within float rounding over all 2^24 grid values") {
  double worst = 0.0;
  for (uint32_t i = 0; i <= (1u << 24); ++i) {
    const float u = float(i) * 0x1p-24f;
    float s, c;
    sincos_2pi(u, s, c);
    const double phi = 2.0 * 3.14159265358979323846 * double(u);
    worst = std::max(worst, std::max(std::fabs(double(s) - std::sin(phi)), std::fabs(double(c) - std::cos(phi))));
  }
  CHECK(worst < 2e-7);
  float s, c;
  sincos_2pi(0.25f, s, c);
  CHECK(s == 1.f);
  CHECK(c == doctest::Approx(0.0).epsilon(1e-7));
}

TEST_CASE("guided CDF: the lanes find the cell std::upper_bound finds, over zero-width cells and up to u = 1") {
  // 300 cells, a third of them empty (runs of zero width), a few heavy ones (guide ranges of many
  // cells between them).
  std::vector<float> w(300);
  for (size_t i = 0; i < w.size(); ++i) w[i] = (i % 3 == 1 || (i > 100 && i < 140)) ? 0.f : (i % 17 == 0 ? 40.f : 1.f + float(i % 5));
  std::vector<float> cdf{0.f};
  double acc = 0;
  for (float x : w) cdf.push_back(float(acc += x));
  for (float& c : cdf) c = float(c / acc);
  cdf.back() = 1.f;
  const GuidedCdf g(cdf);
  std::vector<float> u;
  for (int k = 0; k <= 4096; ++k) u.push_back(std::min(float(k) / 4096.f, 1.f - 0x1p-24f));
  for (size_t i = 1; i < cdf.size(); ++i) u.push_back(cdf[i]);  // on every cell's edge
  std::vector<int> cell(u.size());
  std::vector<float> t(u.size());
  g.find(u.size(), u.data(), cell.data(), t.data());
  for (size_t j = 0; j < u.size(); ++j) {
    CAPTURE(u[j]);
    // The first cell whose upper edge is above u, as the mesh light's std::upper_bound took it.
    const int want = std::min(int(std::upper_bound(cdf.begin() + 1, cdf.end(), u[j]) - (cdf.begin() + 1)), g.cells() - 1);
    CHECK(cell[j] == want);
    CHECK(g.prob(size_t(cell[j])) > 0.f);
    float tj;
    CHECK(g.find(u[j], tj) == cell[j]);
    CHECK(tj == t[j]);
  }
}
