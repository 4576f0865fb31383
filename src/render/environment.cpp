#include "render/environment.hpp"

#include "render/guided_cdf.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace pt {

namespace {
/// How near a sample comes to its texel's edges, in texels: above the error of the round trip
/// direction -> uv (the ulp of u times the width, 5e-4 texel at 8192 texels, and the trig's few
/// ulp). The samples within it of an edge move by less than it: an error of its square.
constexpr float kEdge = 0x1p-10f;

// The batch loops over texels. They take their rows as __restrict parameters (g++ will not
// vectorize a gather beside a store it cannot prove apart) and index in int, which it gathers
// with where it would not with size_t; the constructor keeps 3 w h within int.

/// The texel radiance of each direction (with Radiance) and the importance density's solid-angle
/// pdf there (with Pdf), func * scale / sin(theta), 0 at the poles, times the cell's factor for
/// the normal's bin (with Product): one texel lookup for all. Not inlined, so that g++ keeps its
/// __restrict parameters (it drops them where it inlines the loop into a caller).
template <bool Radiance, bool Pdf, bool Product>
__attribute__((noinline)) void texels(size_t n, const float* __restrict dx, const float* __restrict dy, const float* __restrict dz,
                                      const float* __restrict px, const float* __restrict func, const float* __restrict factor,
                                      const int* __restrict cell_of_x, const int* __restrict cell_of_y, int w, int h, float scale, int cw,
                                      int cells, const float* __restrict nx, const float* __restrict ny, const float* __restrict nz,
                                      float* __restrict r, float* __restrict g, float* __restrict b, float* __restrict pdf) {
  for (size_t i = 0; i < n; ++i) {
    const Vec3 d(dx[i], dy[i], dz[i]);
    const Vec2 uv = env_direction_to_uv(d);
    const int xi = int(uv.x * float(w)), yi = int(uv.y * float(h));  // uv >= 0
    const int x = xi > w - 1 ? w - 1 : xi, y = yi > h - 1 ? h - 1 : yi;
    const int t = y * w + x;
    if constexpr (Radiance) {
      r[i] = px[3 * t];
      g[i] = px[3 * t + 1];
      b[i] = px[3 * t + 2];
    }
    if constexpr (Pdf) {
      const float s = std::sqrt((1.f - d.y) * (1.f + d.y));  // sin(theta); NaN for |y| > 1, then 0
      float p = s > 0.f ? func[t] * scale / s : 0.f;
      if constexpr (Product) p *= factor[EnvironmentMap::normal_bin(nx[i], ny[i], nz[i]) * cells + cell_of_y[y] * cw + cell_of_x[x]];
      pdf[i] = p;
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
    normalize_cdf(cdf, w, acc);
    total_ += acc;
    row_cdf[size_t(y) + 1] = float(total_);
  }
  normalize_cdf(row_cdf.data(), h, total_);
  rows_ = GuidedCdf(std::move(row_cdf));
  col_guide_.resize(size_t(h) * (kGuide + 1));
  for (int y = 0; y < h; ++y)
    col_steps_ = std::max(col_steps_, build_guide(&col_cdf_[size_t(y) * size_t(w + 1)], w, kGuide, &col_guide_[size_t(y) * (kGuide + 1)]));
  pdf_scale_ = total_ > 0 ? float(double(w) * double(h) / total_ / (2.0 * double(kPi) * double(kPi))) : 0.f;
  mean_ = weight > 0 ? Vec3(mean / weight) : Vec3(0.f);
  if (sampling_ == EnvSampling::Product) build_product();
}

const char* env_sampling_name(EnvSampling s) {
  switch (s) {
    case EnvSampling::Importance: return "importance";
    case EnvSampling::Product: return "product";
    case EnvSampling::Uniform: return "uniform";
  }
  return "?";
}

Vec3 EnvironmentMap::octahedral_direction(float u, float v) {
  float px = 2.f * u - 1.f, pz = 2.f * v - 1.f;
  const float y = 1.f - std::fabs(px) - std::fabs(pz);
  if (y < 0.f) {
    const float ox = px;
    px = (1.f - std::fabs(pz)) * (ox < 0.f ? -1.f : 1.f);
    pz = (1.f - std::fabs(ox)) * (pz < 0.f ? -1.f : 1.f);
  }
  return glm::normalize(Vec3(px, y, pz));
}

namespace {
/// The largest angle between centre and the points dir(u, v) of [u0, u1] x [v0, v1], on a 9 x 9
/// grid (corners and edges included), plus a margin for the arcs between its points.
template <class Dir>
float angular_radius(const Vec3& centre, float u0, float u1, float v0, float v1, Dir dir) {
  float r = 0.f;
  for (int i = 0; i <= 8; ++i)
    for (int j = 0; j <= 8; ++j) {
      const Vec3 d = dir(u0 + (u1 - u0) * float(i) / 8.f, v0 + (v1 - v0) * float(j) / 8.f);
      r = std::max(r, std::acos(std::clamp(glm::dot(centre, d), -1.f, 1.f)));
    }
  return r + 0.01f;
}
}  // namespace

void EnvironmentMap::build_product() {
  const int w = image_.width, h = image_.height;
  cw_ = std::min(kCellsX, w);
  ch_ = std::min(kCellsY, h);
  cells_ = cw_ * ch_;
  auto edges = [](int cells, int texels, std::vector<int>& first, std::vector<int>& cell_of) {
    first.resize(size_t(cells) + 1);
    cell_of.resize(size_t(texels));
    for (int c = 0; c <= cells; ++c) first[size_t(c)] = int(int64_t(c) * texels / cells);
    for (int c = 0; c < cells; ++c) std::fill(cell_of.begin() + first[size_t(c)], cell_of.begin() + first[size_t(c) + 1], c);
  };
  edges(cw_, w, cell_x0_, cell_of_x_);
  edges(ch_, h, cell_y0_, cell_of_y_);
  // Each cell column's CDF over the rows, and each cell's share of the map.
  std::vector<double> cell_sum(static_cast<size_t>(cells_), 0.0);
  seg_cdf_.assign(size_t(cw_) * size_t(h + 1), 0.f);
  seg_guide_.resize(size_t(cw_) * (kGuide + 1));
  for (int cx = 0; cx < cw_; ++cx) {
    float* cdf = &seg_cdf_[size_t(cx) * size_t(h + 1)];
    double acc = 0;
    for (int y = 0; y < h; ++y) {
      double seg = 0;
      for (int x = cell_x0_[size_t(cx)]; x < cell_x0_[size_t(cx) + 1]; ++x) seg += func_[size_t(y) * size_t(w) + size_t(x)];
      acc += seg;
      cdf[y + 1] = float(acc);
      cell_sum[size_t(cell_of_y_[size_t(y)] * cw_ + cx)] += seg;
    }
    normalize_cdf(cdf, h, acc);
    seg_steps_ = std::max(seg_steps_, build_guide(cdf, h, kGuide, &seg_guide_[size_t(cx) * (kGuide + 1)]));
  }
  // The cells' and the bins' centres and angular radii.
  std::vector<Vec3> cell_dir(static_cast<size_t>(cells_));
  std::vector<float> cell_rad(static_cast<size_t>(cells_));
  for (int cy = 0; cy < ch_; ++cy)
    for (int cx = 0; cx < cw_; ++cx) {
      const float u0 = float(cell_x0_[size_t(cx)]) / float(w), u1 = float(cell_x0_[size_t(cx) + 1]) / float(w);
      const float v0 = float(cell_y0_[size_t(cy)]) / float(h), v1 = float(cell_y0_[size_t(cy) + 1]) / float(h);
      const size_t c = size_t(cy * cw_ + cx);
      cell_dir[c] = env_uv_to_direction(0.5f * (u0 + u1), 0.5f * (v0 + v1));
      cell_rad[c] = angular_radius(cell_dir[c], u0, u1, v0, v1, env_uv_to_direction);
    }
  constexpr int nb = kNormalBins * kNormalBins;
  band_cdf_.assign(size_t(nb) * size_t(ch_ + 1), 0.f);
  band_guide_.resize(band_cdf_.size());
  cell_cdf_.assign(size_t(nb) * size_t(ch_) * size_t(cw_ + 1), 0.f);
  cell_guide_.resize(cell_cdf_.size());
  cell_factor_.assign(size_t(nb) * size_t(cells_), 0.f);
  for (int k = 0; k < nb; ++k) {
    const float step = 1.f / float(kNormalBins);
    const float u0 = float(k % kNormalBins) * step, v0 = float(k / kNormalBins) * step;
    const Vec3 n = octahedral_direction(u0 + 0.5f * step, v0 + 0.5f * step);
    const float n_rad = angular_radius(n, u0, u0 + step, v0, v0 + step, octahedral_direction);
    // Each cell's share times its bound: the nearest any normal of the bin and any direction of
    // the cell come (the spherical triangle inequality), and the cosine there.
    float* bands = &band_cdf_[size_t(k) * size_t(ch_ + 1)];
    double total = 0;
    for (int cy = 0; cy < ch_; ++cy) {
      float* row = &cell_cdf_[(size_t(k) * size_t(ch_) + size_t(cy)) * size_t(cw_ + 1)];
      double acc = 0;
      for (int cx = 0; cx < cw_; ++cx) {
        const size_t c = size_t(cy * cw_ + cx);
        const float gap = std::acos(std::clamp(glm::dot(n, cell_dir[c]), -1.f, 1.f)) - n_rad - cell_rad[c];
        const float bound = gap <= 0.f ? 1.f : (gap >= 0.5f * kPi ? 0.f : std::cos(gap));
        cell_factor_[size_t(k) * size_t(cells_) + c] = bound;
        acc += cell_sum[c] * double(bound);
        row[cx + 1] = float(acc);
      }
      normalize_cdf(row, cw_, acc);
      cell_steps_ =
          std::max(cell_steps_, build_guide(row, cw_, cw_, &cell_guide_[(size_t(k) * size_t(ch_) + size_t(cy)) * size_t(cw_ + 1)]));
      total += acc;
      bands[cy + 1] = float(total);
    }
    normalize_cdf(bands, ch_, total);
    band_steps_ = std::max(band_steps_, build_guide(bands, ch_, ch_, &band_guide_[size_t(k) * size_t(ch_ + 1)]));
    // The pdf's factor: the cell's probability over its share of the map.
    for (int c = 0; c < cells_; ++c) {
      float& f = cell_factor_[size_t(k) * size_t(cells_) + size_t(c)];
      f = total > 0 ? float(double(f) * total_ / total) : 0.f;
    }
  }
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

float EnvironmentMap::pdf(const Vec3& d, const Vec3& n) const {
  Vec3 dir = d, L;
  float p;
  lookup(1, false, {&dir.x, &dir.y, &dir.z, &L.x, &L.y, &L.z, &p}, {&n.x, &n.y, &n.z});
  return p;
}

bool EnvironmentMap::sample(float u1, float u2, const Vec3& n, Vec3& wi, float& pdf_out, Vec3& radiance) const {
  sample(1, &u1, &u2, {&n.x, &n.y, &n.z}, {&wi.x, &wi.y, &wi.z, &radiance.x, &radiance.y, &radiance.z, &pdf_out});
  return pdf_out > 0.f;
}

void EnvironmentMap::lookup(size_t n, bool smooth, const Rows& io, const Normals& nrm) const {
  const int w = image_.width, h = image_.height;
  const bool importance = sampling_ != EnvSampling::Uniform && total_ > 0;
  const bool pdf = io.pdf && importance;  // the texels' pdfs (else a constant, or none)
  const bool product = pdf && sampling_ == EnvSampling::Product;
  const float* px = &image_.px[0].x;
  if (smooth) smooth_texels(n, io.x, io.y, io.z, px, w, h, io.r, io.g, io.b);
  // Radiance and pdf in one loop where both are by texel; a smooth lookup's pdf in a loop of its own.
  auto by_texel = [&](auto radiance, auto with_pdf, auto with_product) {
    texels<decltype(radiance)::value, decltype(with_pdf)::value, decltype(with_product)::value>(
        n, io.x, io.y, io.z, px, func_.data(), cell_factor_.data(), cell_of_x_.data(), cell_of_y_.data(), w, h, pdf_scale_, cw_, cells_,
        nrm.x, nrm.y, nrm.z, io.r, io.g, io.b, io.pdf);
  };
  using T = std::true_type;
  using F = std::false_type;
  if (pdf && product) smooth ? by_texel(F{}, T{}, T{}) : by_texel(T{}, T{}, T{});
  if (pdf && !product) smooth ? by_texel(F{}, T{}, F{}) : by_texel(T{}, T{}, F{});
  if (!smooth && !pdf) by_texel(T{}, F{}, F{});
  if (io.pdf && !importance) std::fill(io.pdf, io.pdf + n, sampling_ == EnvSampling::Uniform ? 0.25f * kInvPi : 0.f);
}

void EnvironmentMap::sample(size_t n, const float* u1, const float* u2, const Normals& nrm, const Rows& out) const {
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
  if (sampling_ == EnvSampling::Product) {
    sample_product(n, u1, u2, nrm, out);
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

void EnvironmentMap::sample_product(size_t n, const float* u1, const float* u2, const Normals& nrm, const Rows& out) const {
  const int w = image_.width, h = image_.height, cw = cw_, ch = ch_, cells = cells_;
  // The tables as local __restrict pointers, so that the lane loops vectorize (int indices).
  const float* __restrict seg = seg_cdf_.data();
  const float* __restrict cols = col_cdf_.data();
  const float* __restrict factor = cell_factor_.data();
  const int* __restrict x0 = cell_x0_.data();
  const int* __restrict y0 = cell_y0_.data();
  const float* __restrict nx = nrm.x;
  const float* __restrict ny = nrm.y;
  const float* __restrict nz = nrm.z;
  for (size_t i0 = 0; i0 < n; i0 += kCdfLanes) {
    const size_t m = std::min(kCdfLanes, n - i0);
    int k[kCdfLanes], cx[kCdfLanes], cy[kCdfLanes], y[kCdfLanes], x[kCdfLanes];
    float tu[kCdfLanes], ty[kCdfLanes], tx[kCdfLanes], v[kCdfLanes];
    uint32_t off[kCdfLanes], goff[kCdfLanes];
    // The row of cells by u1 and the cell in it by u2, from the CDFs of the normal's bin.
    for (size_t l = 0; l < m; ++l) {
      k[l] = normal_bin(nx[i0 + l], ny[i0 + l], nz[i0 + l]);
      off[l] = uint32_t(k[l] * (ch + 1));
    }
    find_cells(band_cdf_.data(), band_guide_.data(), off, off, ch, ch, band_steps_, u1 + i0, m, cy, ty);
    for (size_t l = 0; l < m; ++l) off[l] = uint32_t((k[l] * ch + cy[l]) * (cw + 1));
    find_cells(cell_cdf_.data(), cell_guide_.data(), off, off, cw, cw, cell_steps_, u2 + i0, m, cx, tu);
    // The texel row in the cell by u1's place in its row of cells: between the cell's first and
    // last rows' entries of its column's CDF.
    for (size_t l = 0; l < m; ++l) {
      const int base = cx[l] * (h + 1);
      const float lo = seg[base + y0[cy[l]]], hi = seg[base + y0[cy[l] + 1]];
      v[l] = lo + ty[l] * (hi - lo);
      off[l] = uint32_t(base);
      goff[l] = uint32_t(cx[l] * (kGuide + 1));
    }
    find_cells(seg_cdf_.data(), seg_guide_.data(), off, goff, h, kGuide, seg_steps_, v, m, y, ty);
    // The column in the cell's part of that row, by u2's place in the cell.
    for (size_t l = 0; l < m; ++l) {
      const int first = y0[cy[l]], last = y0[cy[l] + 1] - 1;
      const int yl = y[l] < first ? first : (y[l] > last ? last : y[l]);  // rounding at the cell's edge
      y[l] = yl;
      const int base = yl * (w + 1);
      const float lo = cols[base + x0[cx[l]]], hi = cols[base + x0[cx[l] + 1]];
      v[l] = lo + tu[l] * (hi - lo);
      off[l] = uint32_t(base);
      goff[l] = uint32_t(yl * (kGuide + 1));
    }
    find_cells(col_cdf_.data(), col_guide_.data(), off, goff, w, kGuide, col_steps_, v, m, x, tx);
    for (size_t l = 0; l < m; ++l) {
      const int first = x0[cx[l]], last = x0[cx[l] + 1] - 1;
      x[l] = x[l] < first ? first : (x[l] > last ? last : x[l]);
    }
    sampled_texels(m, x, y, tx, ty, &image_.px[0].x, func_.data(), w, h, pdf_scale_, out.x + i0, out.y + i0, out.z + i0, out.pdf + i0,
                   out.r + i0, out.g + i0, out.b + i0);
    float* __restrict pdf = out.pdf + i0;
    for (size_t l = 0; l < m; ++l) pdf[l] *= factor[k[l] * cells + cy[l] * cw + cx[l]];
  }
}

}  // namespace pt
