#pragma once
// The environment light (-e): a latitude-longitude radiance map at infinity, importance-sampled by
// a piecewise-constant 2D density over its luminance times sin(theta) (pbrt-v3 14.2.4: a marginal
// CDF over rows, a conditional CDF over each row's columns). The light it casts is the map's
// texels as they are (piecewise constant), so that a sample's radiance over its pdf is the same
// for every direction of a row; camera rays see it interpolated bilinearly.
//
// Product sampling (--env-sampling product) draws from that density times a bound on the
// receiver's cosine: the map is cut into kCellsX x kCellsY cells and the normals into the
// kNormalBins^2 bins of an octahedral map (Engelhardt and Dachsbacher 2008), and for each bin a
// CDF over the cells weighs each cell's share of the map by the largest cosine any normal of the
// bin has with any direction of the cell (0 for cells wholly below every such horizon). A
// direction is drawn in three steps: the cell from the bin's CDF, then the row and the column in
// the cell from the map's own density. Its pdf is the map's times the cell's factor for the bin.
#include "core/batch_math.hpp"
#include "core/image.hpp"
#include "core/math.hpp"
#include "render/guided_cdf.hpp"

#include <cmath>
#include <vector>

namespace pt {

/// --env-sampling: directions from the map's luminance, from the luminance times the receiver's
/// cosine bound (product), or uniform over the sphere (the course's first step).
enum class EnvSampling { Importance, Product, Uniform };
const char* env_sampling_name(EnvSampling s);

/// The course's convention (envmaps/README.md): for a unit direction d, theta = acos(d.y),
/// phi = atan2(-d.z, d.x) + pi; u = phi / (2 pi), v = theta / pi, row 0 straight up. Branch-free
/// (core/batch_math.hpp), so the batch lookups vectorize.
PT_FORCEINLINE Vec2 env_direction_to_uv(const Vec3& d) {
  const float y = d.y < -1.f ? -1.f : (d.y > 1.f ? 1.f : d.y);
  const float theta = batch_acos(y);
  const float phi = batch_atan2(-d.z, d.x) + kPi;
  return Vec2(phi * (0.5f * kInvPi), theta * kInvPi);
}
PT_FORCEINLINE Vec3 env_uv_to_direction(float u, float v) {
  float st, ct, sp, cp;
  sincos_2pi(0.5f * v, st, ct);  // theta = pi v is half a turn of v
  sincos_2pi(u, sp, cp);
  return Vec3(-st * cp, ct, st * sp);
}

class EnvironmentMap {
 public:
  EnvironmentMap(RgbImage image, EnvSampling sampling);

  /// Radiance arriving from direction d (unit): the texel d falls in. What light samples, BSDF
  /// rays and probes see. (A bilinear lookup here would put up to half a sun's radiance in the
  /// texels beside it, whose density is the sky's: the fireflies that made relMSE 0.9 at 355 spp
  /// on bunny_unlit under sunrise.exr.)
  Vec3 eval(const Vec3& d) const;
  /// The same, bilinear between texel centres (wrapping in phi): the background camera rays see.
  Vec3 eval_smooth(const Vec3& d) const;
  /// A direction for (u1, u2) seen from a receiver of normal n (unit; product sampling reads it),
  /// with its solid-angle pdf and radiance; false where the map gives nothing to sample (black,
  /// or all below n's horizon) or the point is a pole.
  bool sample(float u1, float u2, const Vec3& n, Vec3& wi, float& pdf, Vec3& radiance) const;
  /// Solid-angle pdf with which sample() draws d for normal n.
  float pdf(const Vec3& d, const Vec3& n) const;

  /// SoA rows of n directions (unit), with what the map gives for them.
  struct Rows {
    float *x, *y, *z;  ///< the direction (sample() writes it)
    float *r, *g, *b;  ///< radiance
    float* pdf;        ///< solid-angle pdf; 0 where sample() gives none (lookup(): may be null, then left out)
  };
  /// The receivers' normals (unit), one a direction.
  struct Normals {
    const float *x, *y, *z;
  };
  /// eval (or eval_smooth where `smooth`) and pdf of directions io.x/y/z[0, n) for receivers of
  /// normals nrm (read for the pdf of product sampling only), in loops g++ vectorizes (the shade
  /// stage's misses). The one-direction members are this with n = 1.
  void lookup(size_t n, bool smooth, const Rows& io, const Normals& nrm = {}) const;
  /// sample() of the pairs (u1, u2)[0, n) for the normals nrm, into out (a pdf of 0 where there is
  /// no sample): the CDFs are inverted lanes at a time by branch-free searches of their guide
  /// tables, then the texels and directions computed in vectorized loops (the shade stage's light
  /// samples).
  void sample(size_t n, const float* u1, const float* u2, const Normals& nrm, const Rows& out) const;

  int width() const { return image_.width; }
  int height() const { return image_.height; }
  EnvSampling sampling() const { return sampling_; }
  /// Mean radiance over the sphere (solid-angle weighted), for the log.
  Vec3 mean_radiance() const { return mean_; }

 private:
  RgbImage image_;
  EnvSampling sampling_;
  GuidedCdf rows_;              ///< over the rows (height cells)
  std::vector<float> col_cdf_;  ///< height rows of width + 1 entries, 0 .. 1
  /// Each row's guide table (render/guided_cdf.hpp): kGuide cells a row.
  static constexpr int kGuide = 128;
  std::vector<uint32_t> col_guide_;  ///< height rows of kGuide + 1 entries
  int col_steps_ = 0;                ///< halvings that narrow any row's guide range to one cell
  float pdf_scale_ = 0.f;            ///< w h / total / (2 pi^2): pdf = func * pdf_scale_ / sin(theta)
  std::vector<float> func_;          ///< luminance * sin(theta) per texel
  double total_ = 0;                 ///< sum of func_
  Vec3 mean_{0.f};

  // Product sampling (EnvSampling::Product).
 public:
  static constexpr int kCellsX = 32, kCellsY = 16;  ///< cells of the map (fewer where it has fewer texels)
  static constexpr int kNormalBins = 16;            ///< bins a side of the octahedral normal map
  /// The bin of a unit normal, branch-free; any input (a zero or NaN normal too) gives a bin in
  /// range.
  PT_FORCEINLINE static int normal_bin(float x, float y, float z) {
    const float a = std::fabs(x) + std::fabs(y) + std::fabs(z);
    const float inv = a > 0.f ? 1.f / a : 0.f;
    const float px = x * inv, pz = z * inv;
    // The lower half folds over the upper's diamond.
    const float fx = (1.f - std::fabs(pz)) * (px < 0.f ? -1.f : 1.f), fz = (1.f - std::fabs(px)) * (pz < 0.f ? -1.f : 1.f);
    const bool low = y < 0.f;
    constexpr float top = float(kNormalBins) - 0.5f;
    float u = ((low ? fx : px) * 0.5f + 0.5f) * float(kNormalBins), v = ((low ? fz : pz) * 0.5f + 0.5f) * float(kNormalBins);
    u = u > 0.f ? (u < top ? u : top) : 0.f;  // NaN fails u > 0
    v = v > 0.f ? (v < top ? v : top) : 0.f;
    return int(v) * kNormalBins + int(u);
  }
  /// The unit direction at (u, v) of the octahedral map, [0, 1]^2: normal_bin's inverse.
  static Vec3 octahedral_direction(float u, float v);

 private:
  void build_product();
  void sample_product(size_t n, const float* u1, const float* u2, const Normals& nrm, const Rows& out) const;
  int cw_ = 0, ch_ = 0, cells_ = 0;         ///< cells across, down, in all
  std::vector<int> cell_x0_, cell_y0_;      ///< the cells' first texel column and row (cw_ + 1, ch_ + 1 entries)
  std::vector<int> cell_of_x_, cell_of_y_;  ///< texel column -> cell column, texel row -> cell row
  /// Per cell column, a CDF over the rows of the column's texels (cw_ rows of h + 1 entries), with
  /// its guide tables: a cell's row is drawn between its first and last row's entries.
  std::vector<float> seg_cdf_;
  std::vector<uint32_t> seg_guide_;
  int seg_steps_ = 0;
  /// Per normal bin, the CDF over the rows of cells (kNormalBins^2 rows of ch_ + 1 entries) and per
  /// bin and row of cells the CDF over its cells (kNormalBins^2 ch_ rows of cw_ + 1), with guide
  /// tables of as many entries as cells: u1 picks the row of cells, u2 the cell, as the map's own
  /// sampling, so that the samples keep their 2D stratification.
  std::vector<float> band_cdf_, cell_cdf_;
  std::vector<uint32_t> band_guide_, cell_guide_;
  int band_steps_ = 0, cell_steps_ = 0;
  /// Per normal bin and cell: the pdf's factor over the map's, cosine bound * total / the bin's sum.
  std::vector<float> cell_factor_;
};

}  // namespace pt
