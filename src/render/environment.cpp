#include "render/environment.hpp"

#include "render/guided_cdf.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace pt {

namespace {
/// How near a sample comes to its texel's edges, in texels: above the error of the round trip
/// direction -> uv (the ulp of u times the width, 5e-4 texel at 8192 texels, and the trig's few
/// ulp). The samples within it of an edge move by less than it: an error of its square.
constexpr float kEdge = 0x1p-10f;

// The batch loops over texels. They take their rows as __restrict parameters (g++ will not
// vectorize a gather beside a store it cannot prove apart) and index in int, which it gathers
// with where it would not with size_t; the constructor keeps 3 w h within int.

/// The texel of each direction d (unit): its column and row.
PT_FORCEINLINE int texel_of(const Vec3& d, int w, int h) {
  const Vec2 uv = env_direction_to_uv(d);
  const int x = int(uv.x * float(w)), y = int(uv.y * float(h));  // uv >= 0
  return (y > h - 1 ? h - 1 : y) * w + (x > w - 1 ? w - 1 : x);
}

/// The texel radiance of each direction (with Radiance) and the importance density's solid-angle
/// pdf there (with Pdf), func * scale / sin(theta), 0 at the poles: one texel lookup for both.
template <bool Radiance, bool Pdf>
void texels(size_t n, const float* __restrict dx, const float* __restrict dy, const float* __restrict dz, const float* __restrict px,
            const float* __restrict func, int w, int h, float scale, float* __restrict r, float* __restrict g, float* __restrict b,
            float* __restrict pdf) {
  for (size_t i = 0; i < n; ++i) {
    const Vec3 d(dx[i], dy[i], dz[i]);
    const int t = texel_of(d, w, h);
    if constexpr (Radiance) {
      r[i] = px[3 * t];
      g[i] = px[3 * t + 1];
      b[i] = px[3 * t + 2];
    }
    if constexpr (Pdf) {
      const float s = std::sqrt((1.f - d.y) * (1.f + d.y));  // sin(theta); NaN for |y| > 1, then 0
      const float f = func[t];
      pdf[i] = s > 0.f ? f * scale / s : 0.f;
    }
  }
}

/// Bilinear between texel centres, wrapping in phi.
void smooth_texels(size_t n, const float* __restrict dx, const float* __restrict dy, const float* __restrict dz, const float* __restrict px,
                   int w, int h, float* __restrict r, float* __restrict g, float* __restrict b) {
  for (size_t i = 0; i < n; ++i) {
    const Vec2 uv = env_direction_to_uv(Vec3(dx[i], dy[i], dz[i]));
    const float fx = uv.x * float(w) - 0.5f, fy = uv.y * float(h) - 0.5f;
    const float x0f = std::floor(fx), y0f = std::floor(fy);
    const float tx = fx - x0f, ty = fy - y0f;
    int x0 = int(x0f), y0 = int(y0f);
    x0 = x0 < -1 ? -1 : (x0 > w - 1 ? w - 1 : x0);  // u in [0, 1]: x0 in [-1, w - 1]
    int x1 = x0 + 1;
    x0 = x0 < 0 ? x0 + w : x0;
    x1 = x1 >= w ? x1 - w : x1;
    const int y1 = y0 + 1 > h - 1 ? h - 1 : (y0 + 1 < 0 ? 0 : y0 + 1);
    y0 = y0 < 0 ? 0 : (y0 > h - 1 ? h - 1 : y0);
    const int t00 = 3 * (y0 * w + x0), t01 = 3 * (y0 * w + x1), t10 = 3 * (y1 * w + x0), t11 = 3 * (y1 * w + x1);
    const float w00 = (1.f - ty) * (1.f - tx), w01 = (1.f - ty) * tx, w10 = ty * (1.f - tx), w11 = ty * tx;
    r[i] = w00 * px[t00] + w01 * px[t01] + w10 * px[t10] + w11 * px[t11];
    g[i] = w00 * px[t00 + 1] + w01 * px[t01 + 1] + w10 * px[t10 + 1] + w11 * px[t11 + 1];
    b[i] = w00 * px[t00 + 2] + w01 * px[t01 + 2] + w10 * px[t10 + 2] + w11 * px[t11 + 2];
  }
}

/// The directions, pdfs and radiance of the cells found, lanes [0, m) of a block.
void sampled_texels(size_t m, const int* __restrict x, const int* __restrict y, const float* __restrict tx, const float* __restrict ty,
                    const float* __restrict px, const float* __restrict func, int w, int h, float scale, float* __restrict ox,
                    float* __restrict oy, float* __restrict oz, float* __restrict pdf, float* __restrict r, float* __restrict g,
                    float* __restrict b) {
  for (size_t l = 0; l < m; ++l) {
    // A texel's edge is kept kEdge of a texel away: the direction's round trip through
    // env_direction_to_uv then stays in the texel whose pdf it was drawn with.
    const float txl = tx[l] < kEdge ? kEdge : (tx[l] > 1.f - kEdge ? 1.f - kEdge : tx[l]);
    const float tyl = ty[l] < kEdge ? kEdge : (ty[l] > 1.f - kEdge ? 1.f - kEdge : ty[l]);
    const float u = (float(x[l]) + txl) / float(w), v = (float(y[l]) + tyl) / float(h);
    float st, ct, sp, cp;
    sincos_2pi(0.5f * v, st, ct);
    sincos_2pi(u, sp, cp);
    const int t = y[l] * w + x[l];
    const float f = func[t];
    // Density over (u, v) is f / (total / (w h)); dw = 2 pi^2 sin(theta) du dv.
    const float p = f * scale / st;
    ox[l] = -st * cp;
    oy[l] = ct;
    oz[l] = st * sp;
    const bool valid = (st > 0.f) & (f > 0.f) & (p > 0.f) & (p < kInf);
    pdf[l] = valid ? p : 0.f;  // 0 where there is no sample, as the pdf of nothing
    r[l] = px[3 * t];
    g[l] = px[3 * t + 1];
    b[l] = px[3 * t + 2];
  }
}
}  // namespace

EnvironmentMap::EnvironmentMap(RgbImage image, EnvSampling sampling) : image_(std::move(image)), sampling_(sampling) {
  const int w = image_.width, h = image_.height;
  if (w < 1 || h < 1 || 3 * double(w) * double(h) > double(std::numeric_limits<int>::max()))
    throw std::invalid_argument("environment map of " + std::to_string(w) + " x " + std::to_string(h) + " texels: expected 1 to " +
                                std::to_string(std::numeric_limits<int>::max() / 3) + " texels");
  func_.assign(size_t(w) * size_t(h), 0.f);
  row_sum_.assign(size_t(h), 0.f);
  col_cdf_.assign(size_t(h) * size_t(w + 1), 0.f);
  std::vector<float> row_cdf(size_t(h) + 1, 0.f);
  glm::dvec3 mean(0.0);
  double weight = 0;
  for (int y = 0; y < h; ++y) {
    const float s = std::sin(kPi * (float(y) + 0.5f) / float(h));
    double acc = 0;
    float* cdf = &col_cdf_[size_t(y) * size_t(w + 1)];
    for (int x = 0; x < w; ++x) {
      const Vec3& L = image_.at(x, y);
      const float f = std::max(luminance(L), 0.f) * s;
      func_[size_t(y) * size_t(w) + size_t(x)] = f;
      acc += f;
      cdf[x + 1] = float(acc);
      mean += glm::dvec3(L) * double(s);
      weight += s;
    }
    row_sum_[size_t(y)] = float(acc);
    for (int x = 1; x <= w; ++x) cdf[x] = acc > 0 ? float(cdf[x] / acc) : float(x) / float(w);
    cdf[w] = 1.f;
    total_ += acc;
    row_cdf[size_t(y) + 1] = float(total_);
  }
  for (int y = 1; y <= h; ++y) row_cdf[size_t(y)] = total_ > 0 ? float(row_cdf[size_t(y)] / total_) : float(y) / float(h);
  row_cdf[size_t(h)] = 1.f;
  rows_ = GuidedCdf(std::move(row_cdf));
  col_guide_.resize(size_t(h) * (kGuide + 1));
  for (int y = 0; y < h; ++y)
    col_steps_ = std::max(col_steps_, build_guide(&col_cdf_[size_t(y) * size_t(w + 1)], w, kGuide, &col_guide_[size_t(y) * (kGuide + 1)]));
  pdf_scale_ = total_ > 0 ? float(double(w) * double(h) / total_ / (2.0 * double(kPi) * double(kPi))) : 0.f;
  mean_ = weight > 0 ? Vec3(mean / weight) : Vec3(0.f);
}

Vec3 EnvironmentMap::eval(const Vec3& d) const {
  Vec3 dir = d, L;
  lookup(1, false, {&dir.x, &dir.y, &dir.z, &L.x, &L.y, &L.z, nullptr});
  return L;
}

Vec3 EnvironmentMap::eval_smooth(const Vec3& d) const {
  Vec3 dir = d, L;
  lookup(1, true, {&dir.x, &dir.y, &dir.z, &L.x, &L.y, &L.z, nullptr});
  return L;
}

float EnvironmentMap::pdf(const Vec3& d) const {
  Vec3 dir = d, L;
  float p;
  lookup(1, false, {&dir.x, &dir.y, &dir.z, &L.x, &L.y, &L.z, &p});
  return p;
}

bool EnvironmentMap::sample(float u1, float u2, Vec3& wi, float& pdf_out, Vec3& radiance) const {
  sample(1, &u1, &u2, {&wi.x, &wi.y, &wi.z, &radiance.x, &radiance.y, &radiance.z, &pdf_out});
  return pdf_out > 0.f;
}

void EnvironmentMap::lookup(size_t n, bool smooth, const Rows& io) const {
  const float* px = &image_.px[0].x;
  const int w = image_.width, h = image_.height;
  const bool importance = sampling_ == EnvSampling::Importance && total_ > 0;
  const bool pdf = io.pdf && importance;  // the texels' pdfs (else a constant, or none)
  if (smooth) smooth_texels(n, io.x, io.y, io.z, px, w, h, io.r, io.g, io.b);
  if (smooth && pdf) texels<false, true>(n, io.x, io.y, io.z, px, func_.data(), w, h, pdf_scale_, io.r, io.g, io.b, io.pdf);
  if (!smooth && pdf) texels<true, true>(n, io.x, io.y, io.z, px, func_.data(), w, h, pdf_scale_, io.r, io.g, io.b, io.pdf);
  if (!smooth && !pdf) texels<true, false>(n, io.x, io.y, io.z, px, func_.data(), w, h, pdf_scale_, io.r, io.g, io.b, io.pdf);
  if (io.pdf && !importance) std::fill(io.pdf, io.pdf + n, sampling_ == EnvSampling::Uniform ? 0.25f * kInvPi : 0.f);
}

void EnvironmentMap::sample(size_t n, const float* u1, const float* u2, const Rows& out) const {
  if (sampling_ == EnvSampling::Uniform) {
    for (size_t i = 0; i < n; ++i) {
      const float z = 1.f - 2.f * u1[i], r2 = 1.f - z * z, r = std::sqrt(r2 > 0.f ? r2 : 0.f);
      float sp, cp;
      sincos_2pi(u2[i], sp, cp);
      out.x[i] = r * cp;
      out.y[i] = z;
      out.z[i] = r * sp;
      out.pdf[i] = 0.25f * kInvPi;
    }
    lookup(n, false, {out.x, out.y, out.z, out.r, out.g, out.b, nullptr});
    return;
  }
  if (!(total_ > 0)) {
    std::fill(out.pdf, out.pdf + n, 0.f);
    return;
  }
  const int w = image_.width, h = image_.height;
  const float scale = pdf_scale_;
  const float* px = &image_.px[0].x;
  const float* func = func_.data();
  for (size_t i0 = 0; i0 < n; i0 += kCdfLanes) {
    const size_t m = std::min(kCdfLanes, n - i0);
    int y[kCdfLanes], x[kCdfLanes];
    float ty[kCdfLanes], tx[kCdfLanes];
    uint32_t off[kCdfLanes], goff[kCdfLanes];
    rows_.find(m, u1 + i0, y, ty);
    for (size_t l = 0; l < m; ++l) {
      off[l] = uint32_t(y[l]) * uint32_t(w + 1);
      goff[l] = uint32_t(y[l]) * uint32_t(kGuide + 1);
    }
    find_cells(col_cdf_.data(), col_guide_.data(), off, goff, w, kGuide, col_steps_, u2 + i0, m, x, tx);
    sampled_texels(m, x, y, tx, ty, px, func, w, h, scale, out.x + i0, out.y + i0, out.z + i0, out.pdf + i0, out.r + i0, out.g + i0,
                   out.b + i0);
  }
}

}  // namespace pt
