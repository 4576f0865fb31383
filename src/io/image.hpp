#pragma once
// Image files: tone mapping, PNG (stb_image_write) and PFM, each written whole or not at all
// (write_file_atomic).
#include "core/image.hpp"
#include "io/atomic_file.hpp"

#include <string>
#include <vector>

namespace pt {

enum class Tonemap { Srgb, Cs184 };

/// sRGB transfer (IEC 61966-2-1) or the course's clamp((v * sqrt(2))^(1/2.2)).
float tonemap_channel(float v, Tonemap tm);
/// 8-bit RGB of the tone-mapped image; `scale` multiplies the radiance first (--exposure).
std::vector<uint8_t> to_rgb8(const RgbImage& img, Tonemap tm, float scale = 1.f);
/// The PNG file's bytes, as write_png writes them.
std::string encode_png(int w, int h, const std::vector<uint8_t>& rgb8);

void write_png(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb8);
/// Baseline JPEG (stb_image_write), quality 1-100: small files for galleries.
void write_jpg(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb8, int quality = 90);
void write_pfm(const std::string& path, const RgbImage& img);
RgbImage read_pfm(const std::string& path);

}  // namespace pt
