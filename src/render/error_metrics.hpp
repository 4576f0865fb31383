#pragma once
// Image error against a reference: RMSE, relMSE (mean of (x - r)^2 / (r^2 + 0.01), per channel),
// mean absolute error. Used by --reference/--error-log and perf/convergence.
#include "core/image.hpp"
#include "render/settings.hpp"

#include <string>

namespace pt {

struct ImageError {
  double rmse = 0, relmse = 0, mae = 0;
};

/// Both images must have the same size (checked by the caller).
ImageError image_error(const RgbImage& x, const RgbImage& ref);

/// Key of a cached reference render: a hash of the scene file's bytes and of every setting that
/// changes the image (size, samples, depth, light samples, strategy, roulette, seed, camera).
/// Changing the scene or any such setting changes the key, so a stale cache is never used.
/// scene_bytes: the scene file and every file it renders from (the environment map too).
std::string reference_cache_key(const std::string& scene_bytes, const RenderSettings& s);

}  // namespace pt
