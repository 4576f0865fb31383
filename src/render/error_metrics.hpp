#pragma once
// Image error against a reference: RMSE, relMSE (mean of (x - r)^2 / (r^2 + 0.01), per channel),
// mean absolute error. Used by --reference/--error-log and perf/convergence.
#include "io/image.hpp"

namespace pt {

struct ImageError {
  double rmse = 0, relmse = 0, mae = 0;
};

/// Both images must have the same size (checked by the caller).
ImageError image_error(const RgbImage& x, const RgbImage& ref);

}  // namespace pt
