#include "io/image.hpp"

#include "core/error.hpp"

#include <stb_image_write.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <unistd.h>

namespace pt {

float tonemap_channel(float v, Tonemap tm) {
  if (!(v > 0.f)) return 0.f;
  if (tm == Tonemap::Cs184) return std::fmin(1.f, std::pow(v * std::sqrt(2.f), 1.f / 2.2f));
  v = std::fmin(v, 1.f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
}

std::vector<uint8_t> to_rgb8(const RgbImage& img, Tonemap tm) {
  std::vector<uint8_t> out(img.px.size() * 3);
  for (size_t i = 0; i < img.px.size(); ++i)
    for (int c = 0; c < 3; ++c) out[3 * i + size_t(c)] = uint8_t(std::lround(255.f * tonemap_channel(img.px[i][c], tm)));
  return out;
}

namespace {

std::string temp_name(const std::string& path) { return path + ".tmp" + std::to_string(::getpid()); }

void commit(const std::string& tmp, const std::string& path) {
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    int e = errno;
    std::remove(tmp.c_str());
    throw InputError(FileLoc{path, 0, ""}, std::string("cannot write output: ") + std::strerror(e));
  }
}

}  // namespace

void check_output_writable(const std::string& path) {
  if (path.empty()) throw InputError("empty output path");
  std::string tmp = temp_name(path);
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw InputError(FileLoc{path, 0, ""}, std::string("cannot write output: ") + std::strerror(errno));
  std::fclose(f);
  std::remove(tmp.c_str());
}

void write_png(const std::string& path, int w, int h, const std::vector<uint8_t>& rgb8) {
  std::string tmp = temp_name(path);
  if (!stbi_write_png(tmp.c_str(), w, h, 3, rgb8.data(), w * 3)) {
    std::remove(tmp.c_str());
    throw InputError(FileLoc{path, 0, ""}, "cannot write PNG");
  }
  commit(tmp, path);
}

void write_pfm(const std::string& path, const RgbImage& img) {
  std::string tmp = temp_name(path);
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw InputError(FileLoc{path, 0, ""}, std::string("cannot write PFM: ") + std::strerror(errno));
    out << "PF\n" << img.width << " " << img.height << "\n-1.0\n";
    // PFM rows run bottom to top, little-endian (scale < 0).
    for (int y = img.height - 1; y >= 0; --y)
      for (int x = 0; x < img.width; ++x) out.write(reinterpret_cast<const char*>(&img.at(x, y)), 12);
    if (!out) {
      out.close();
      std::remove(tmp.c_str());
      throw InputError(FileLoc{path, 0, ""}, "cannot write PFM (disk full?)");
    }
  }
  commit(tmp, path);
}

RgbImage read_pfm(const std::string& path) {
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
