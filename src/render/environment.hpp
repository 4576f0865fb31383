#pragma once
// The environment light (-e): a latitude-longitude radiance map at infinity, importance-sampled by
// a piecewise-constant 2D density over its luminance times sin(theta) (pbrt-v3 14.2.4: a marginal
// CDF over rows, a conditional CDF over each row's columns). The light it casts is the map's
// texels as they are (piecewise constant), so that a sample's radiance over its pdf is the same
// for every direction of a row; camera rays see it interpolated bilinearly.
#include "core/batch_math.hpp"
#include "core/image.hpp"
#include "core/math.hpp"
#include "render/guided_cdf.hpp"

#include <vector>

namespace pt {

/// --env-sampling: directions from the map's luminance (default), or uniform over the sphere (the
/// course's first step).
enum class EnvSampling { Importance, Uniform };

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
  /// A direction for (u1, u2) with its solid-angle pdf and radiance; false where the map gives
  /// nothing to sample (black) or the point is a pole.
  bool sample(float u1, float u2, Vec3& wi, float& pdf, Vec3& radiance) const;
  /// Solid-angle pdf with which sample() draws d.
  float pdf(const Vec3& d) const;

  /// SoA rows of n directions (unit), with what the map gives for them.
  struct Rows {
    float *x, *y, *z;  ///< the direction (sample() writes it)
    float *r, *g, *b;  ///< radiance
    float* pdf;        ///< solid-angle pdf; 0 where sample() gives none (lookup(): may be null, then left out)
  };
  /// eval (or eval_smooth where `smooth`) and pdf of directions io.x/y/z[0, n), in loops g++
  /// vectorizes (the shade stage's misses). The one-direction members are this with n = 1.
  void lookup(size_t n, bool smooth, const Rows& io) const;
  /// sample() of the pairs (u1, u2)[0, n), into out (a pdf of 0 where there is no sample): the
  /// marginal and conditional CDFs are inverted lanes at a time by branch-free searches of their
  /// guide tables, then the texels and directions computed in vectorized loops (the shade stage's
  /// light samples).
  void sample(size_t n, const float* u1, const float* u2, const Rows& out) const;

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
  std::vector<float> row_sum_;       ///< sum of func_ over each row
  double total_ = 0;                 ///< sum of func_
  Vec3 mean_{0.f};
};

}  // namespace pt
