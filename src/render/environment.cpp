#include "render/environment.hpp"

#include <algorithm>
#include <cmath>

namespace pt {

namespace {
/// The last i in [0, n] with cdf[i] <= u (std::upper_bound's answer over the n + 1 entries, less
/// one), searched in cdf[guide[g], guide[g + 1]] for g = floor(u G): the first entry above u lies
/// in (guide[g], guide[g + 1] + 1]. The whole array when rounding put u outside that range.
int last_at_most(const float* cdf, int n, const uint32_t* guide, int G, float u) {
  const int g = std::clamp(int(u * float(G)), 0, G - 1);
  int lo = int(guide[g]), end = int(guide[g + 1]) + 1;  // [lo, end), end <= n + 1
  if (!(cdf[lo] <= u) || (end <= n && !(cdf[end] > u))) lo = 0, end = n + 1;
  return int(std::upper_bound(cdf + lo, cdf + end, u) - cdf) - 1;
}

/// Index i with cdf[i] <= u < cdf[i + 1] among n cells whose width is positive, and u's place in it.
int find_cell(const float* cdf, int n, const uint32_t* guide, int G, float u, float& t) {
  int i = std::clamp(last_at_most(cdf, n, guide, G, u), 0, n - 1);
  while (i > 0 && !(cdf[i + 1] > cdf[i])) --i;  // u on a zero-width cell's edge: take a live one
  const float width = cdf[i + 1] - cdf[i];
  t = width > 0.f ? std::clamp((u - cdf[i]) / width, 0.f, 1.f) : 0.5f;
  return i;
}

/// guide[g] for g in [0, G]: the last cell i with cdf[i] <= g / G.
void build_guide(const float* cdf, int n, int G, uint32_t* guide) {
  for (int g = 0; g <= G; ++g) {
    const float u = float(g) / float(G);
    const int i = int(std::upper_bound(cdf, cdf + n + 1, u) - cdf) - 1;
    guide[g] = uint32_t(std::clamp(i, 0, n));
  }
}
}  // namespace

EnvironmentMap::EnvironmentMap(RgbImage image, EnvSampling sampling) : image_(std::move(image)), sampling_(sampling) {
  const int w = image_.width, h = image_.height;
  func_.assign(size_t(w) * size_t(h), 0.f);
  row_sum_.assign(size_t(h), 0.f);
  col_cdf_.assign(size_t(h) * size_t(w + 1), 0.f);
  row_cdf_.assign(size_t(h) + 1, 0.f);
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
    row_cdf_[size_t(y) + 1] = float(total_);
  }
  for (int y = 1; y <= h; ++y) row_cdf_[size_t(y)] = total_ > 0 ? float(row_cdf_[size_t(y)] / total_) : float(y) / float(h);
  row_cdf_[size_t(h)] = 1.f;
  row_guide_.resize(size_t(h) + 1);
  build_guide(row_cdf_.data(), h, h, row_guide_.data());
  col_guide_.resize(size_t(h) * (kGuide + 1));
  for (int y = 0; y < h; ++y) build_guide(&col_cdf_[size_t(y) * size_t(w + 1)], w, kGuide, &col_guide_[size_t(y) * (kGuide + 1)]);
  mean_ = weight > 0 ? Vec3(mean / weight) : Vec3(0.f);
}

Vec3 EnvironmentMap::eval(const Vec3& d) const {
  const Vec2 uv = env_direction_to_uv(d);
  const int w = image_.width, h = image_.height;
  return image_.at(std::clamp(int(uv.x * float(w)), 0, w - 1), std::clamp(int(uv.y * float(h)), 0, h - 1));
}

Vec3 EnvironmentMap::eval_smooth(const Vec3& d) const {
  const Vec2 uv = env_direction_to_uv(d);
  const int w = image_.width, h = image_.height;
  const float fx = uv.x * float(w) - 0.5f, fy = uv.y * float(h) - 0.5f;
  const float x0f = std::floor(fx), y0f = std::floor(fy);
  const float tx = fx - x0f, ty = fy - y0f;
  auto wrap = [w](int x) { return ((x % w) + w) % w; };
  const int x0 = wrap(int(x0f)), x1 = wrap(int(x0f) + 1);
  const int y0 = std::clamp(int(y0f), 0, h - 1), y1 = std::clamp(int(y0f) + 1, 0, h - 1);
  return (1.f - ty) * ((1.f - tx) * image_.at(x0, y0) + tx * image_.at(x1, y0)) +
         ty * ((1.f - tx) * image_.at(x0, y1) + tx * image_.at(x1, y1));
}

bool EnvironmentMap::sample(float u1, float u2, Vec3& wi, float& pdf_out, Vec3& radiance) const {
  if (sampling_ == EnvSampling::Uniform) {
    const float z = 1.f - 2.f * u1, r = std::sqrt(std::max(0.f, 1.f - z * z));
    const float phi = 2.f * kPi * u2;
    wi = Vec3(r * std::cos(phi), z, r * std::sin(phi));
    pdf_out = 0.25f * kInvPi;
    radiance = eval(wi);
    return true;
  }
  if (!(total_ > 0)) return false;
  const int w = image_.width, h = image_.height;
  float ty, tx;
  const int y = find_cell(row_cdf_.data(), h, row_guide_.data(), h, u1, ty);
  const int x = find_cell(&col_cdf_[size_t(y) * size_t(w + 1)], w, &col_guide_[size_t(y) * (kGuide + 1)], kGuide, u2, tx);
  const float u = (float(x) + tx) / float(w), v = (float(y) + ty) / float(h);
  const float s = std::sin(v * kPi);
  const float f = func_[size_t(y) * size_t(w) + size_t(x)];
  if (!(s > 0.f) || !(f > 0.f)) return false;
  wi = env_uv_to_direction(u, v);
  // Density over (u, v) is f / (total / (w h)); dw = 2 pi^2 sin(theta) du dv.
  pdf_out = float(double(f) * double(w) * double(h) / total_) / (2.f * kPi * kPi * s);
  radiance = image_.at(x, y);
  return std::isfinite(pdf_out) && pdf_out > 0.f;
}

float EnvironmentMap::pdf(const Vec3& d) const {
  if (sampling_ == EnvSampling::Uniform) return 0.25f * kInvPi;
  if (!(total_ > 0)) return 0.f;
  const Vec2 uv = env_direction_to_uv(d);
  const int w = image_.width, h = image_.height;
  const int x = std::clamp(int(uv.x * float(w)), 0, w - 1), y = std::clamp(int(uv.y * float(h)), 0, h - 1);
  const float s = std::sin(uv.y * kPi);
  if (!(s > 0.f)) return 0.f;
  return float(double(func_[size_t(y) * size_t(w) + size_t(x)]) * double(w) * double(h) / total_) / (2.f * kPi * kPi * s);
}

}  // namespace pt
