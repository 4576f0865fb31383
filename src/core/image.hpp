#pragma once
// A linear RGB float image: the plain buffer the renderer produces and io writes.
#include "core/math.hpp"

#include <cstddef>
#include <vector>

namespace pt {

/// Linear radiance, row-major, row 0 = top.
struct RgbImage {
  int width = 0, height = 0;
  std::vector<Vec3> px;
  RgbImage() = default;
  RgbImage(int w, int h) : width(w), height(h), px(size_t(w) * size_t(h), Vec3(0.f)) {}
  Vec3& at(int x, int y) { return px[size_t(y) * size_t(width) + size_t(x)]; }
  const Vec3& at(int x, int y) const { return px[size_t(y) * size_t(width) + size_t(x)]; }
};

}  // namespace pt
