#include "io/image.hpp"

#include "core/error.hpp"
#include "core/file_kind.hpp"
#include "io/atomic_file.hpp"

#include <stb_image_write.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace pt {

float tonemap_channel(float v, Tonemap tm) {
  if (!(v > 0.f)) return 0.f;
  if (tm == Tonemap::Cs184) return std::fmin(1.f, std::pow(v * std::sqrt(2.f), 1.f / 2.2f));
  v = std::fmin(v, 1.f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
}

std::vector<uint8_t> to_rgb8(const RgbImage& img, Tonemap tm, float scale) {
  std::vector<uint8_t> out(img.px.size() * 3);
  for (size_t i = 0; i < img.px.size(); ++i)
    for (int c = 0; c < 3; ++c) out[3 * i + size_t(c)] = uint8_t(std::lround(255.f * tonemap_channel(img.px[i][c] * scale, tm)));
  return out;
}

std::string encode_png(int w, int h, const std::vector<uint8_t>& rgb8) {
  std::string bytes;
  auto append = [](void* ctx, void* data, int size) {
    static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), size_t(size));
  };
  if (!stbi_write_png_to_func(append, &bytes, w, h, 3, rgb8.data(), w * 3)) throw InputError("cannot encode PNG");
  return bytes;
}

void write_png(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb8) {
  std::string bytes;
  try {
    bytes = encode_png(w, h, rgb8);
  } catch (const InputError& e) {
    throw InputError(FileLoc{path, 0, ""}, e.what());
  }
  write_file_atomic(path, bytes, "PNG");
}

void write_jpg(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb8, int quality) {
  std::string bytes;
  auto append = [](void* ctx, void* data, int size) {
    static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), size_t(size));
  };
  if (!stbi_write_jpg_to_func(append, &bytes, w, h, 3, rgb8.data(), quality)) throw InputError(FileLoc{path, 0, ""}, "cannot encode JPEG");
  write_file_atomic(path, bytes, "JPEG");
}

void write_pfm(const std::string& path, const RgbImage& img) {
  std::string bytes = "PF\n" + std::to_string(img.width) + " " + std::to_string(img.height) + "\n-1.0\n";
  const size_t header = bytes.size();
  bytes.resize(header + img.px.size() * 12);
  // PFM rows run bottom to top, little-endian (scale < 0).
  char* out = &bytes[header];
  for (int y = img.height - 1; y >= 0; --y)
    for (int x = 0; x < img.width; ++x, out += 12) std::memcpy(out, &img.at(x, y), 12);
  write_file_atomic(path, bytes, "PFM");
}

RgbImage read_pfm(const std::string& path) {
  require_kind(path, read_head(path, 16), "a PFM image", "a PFM image");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(FileLoc{path, 0, ""}, std::string("cannot open PFM: ") + std::strerror(errno));
  std::string magic;
  int w = 0, h = 0;
  double scale = 0;
  in >> magic >> w >> h >> scale;
  in.get();
  if (magic != "PF" || w <= 0 || h <= 0 || w > 65536 || h > 65536 || scale >= 0)
    throw InputError(FileLoc{path, 1, ""}, "not a little-endian colour PFM (expected 'PF', size, negative scale)");
  RgbImage img(w, h);
  for (int y = h - 1; y >= 0; --y)
    for (int x = 0; x < w; ++x) in.read(reinterpret_cast<char*>(&img.at(x, y)), 12);
  if (!in) throw InputError(FileLoc{path, 0, ""}, "PFM is shorter than its header says");
  return img;
}

}  // namespace pt
