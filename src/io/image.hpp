#pragma once
// Image output: tone mapping, PNG (stb_image_write) and PFM, each written to a temporary file in
// the target folder and renamed into place, so a failed write leaves no half-written file.
#include "core/math.hpp"
#include "render/settings.hpp"

#include <string>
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

/// sRGB transfer (IEC 61966-2-1) or the course's clamp((v * sqrt(2))^(1/2.2)).
float tonemap_channel(float v, Tonemap tm);
std::vector<uint8_t> to_rgb8(const RgbImage& img, Tonemap tm);

/// Throws InputError naming the path when it cannot be written (checked before rendering).
void check_output_writable(const std::string& path);
void write_png(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb8);
void write_pfm(const std::string& path, const RgbImage& img);
RgbImage read_pfm(const std::string& path);

/// The course's sample-rate colours: blue at 0, green at 0.5, red at 1, linear in between.
Vec3 rate_colour(float rate);

}  // namespace pt
