#pragma once
// The environment light (-e): a latitude-longitude radiance map at infinity, importance-sampled by
// a piecewise-constant 2D density over its luminance times sin(theta) (pbrt-v3 14.2.4: a marginal
// CDF over rows, a conditional CDF over each row's columns). The light it casts is the map's
// texels as they are (piecewise constant), so that a sample's radiance over its pdf is the same
// for every direction of a row; camera rays see it interpolated bilinearly.
#include "core/image.hpp"
#include "core/math.hpp"

#include <vector>

namespace pt {

/// --env-sampling: directions from the map's luminance (default), or uniform over the sphere (the
/// course's first step).
enum class EnvSampling { Importance, Uniform };

/// The course's convention (envmaps/README.md): for a unit direction d, theta = acos(d.y),
/// phi = atan2(-d.z, d.x) + pi; u = phi / (2 pi), v = theta / pi, row 0 straight up.
inline Vec2 env_direction_to_uv(const Vec3& d) {
  const float y = d.y < -1.f ? -1.f : (d.y > 1.f ? 1.f : d.y);
  const float theta = std::acos(y);
  const float phi = std::atan2(-d.z, d.x) + kPi;
  return Vec2(phi * (0.5f * kInvPi), theta * kInvPi);
}
inline Vec3 env_uv_to_direction(float u, float v) {
  const float theta = v * kPi, phi = 2.f * kPi * u;
  const float s = std::sin(theta);
  return Vec3(-s * std::cos(phi), std::cos(theta), s * std::sin(phi));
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

  int width() const { return image_.width; }
  int height() const { return image_.height; }
  EnvSampling sampling() const { return sampling_; }
  /// Mean radiance over the sphere (solid-angle weighted), for the log.
  Vec3 mean_radiance() const { return mean_; }

 private:
  RgbImage image_;
  EnvSampling sampling_;
  std::vector<float> row_cdf_;  ///< height + 1 entries, 0 .. 1
  std::vector<float> col_cdf_;  ///< height rows of width + 1 entries, 0 .. 1
  /// Guide tables (Chen and Asau 1974, "On Generating Random Variates from an Empirical
  /// Distribution"): guide[g] is the cell holding g / G, so inverting a CDF searches between two
  /// neighbouring entries instead of the whole row. kGuide per row, height for the rows.
  static constexpr int kGuide = 128;
  std::vector<uint32_t> row_guide_;  ///< height + 1 entries
  std::vector<uint32_t> col_guide_;  ///< height rows of kGuide + 1 entries
  std::vector<float> func_;          ///< luminance * sin(theta) per texel
  std::vector<float> row_sum_;       ///< sum of func_ over each row
  double total_ = 0;                 ///< sum of func_
  Vec3 mean_{0.f};
};

}  // namespace pt
