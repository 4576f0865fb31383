#include "io/exr.hpp"

#include "core/error.hpp"
#include "core/file_kind.hpp"
#include "io/atomic_file.hpp"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <Imath/half.h>
#include <stb_image.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

namespace pt {

namespace {

/// An OpenEXR output stream into memory, so that the file is written by write_file_atomic.
class MemoryStream : public Imf::OStream {
 public:
  explicit MemoryStream(const std::string& name) : Imf::OStream(name.c_str()) {}
  void write(const char c[], int n) override {
    if (pos_ + size_t(n) > bytes_.size()) bytes_.resize(pos_ + size_t(n));
    std::memcpy(&bytes_[pos_], c, size_t(n));
    pos_ += size_t(n);
  }
  uint64_t tellp() override { return pos_; }
  void seekp(uint64_t p) override { pos_ = size_t(p); }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
  size_t pos_ = 0;
};

constexpr long long kMaxPixels = 1LL << 28;  // a 16384^2 map: beyond that the file is refused

std::string lower_extension(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  std::string e = dot == std::string::npos ? "" : path.substr(dot + 1);
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e;
}

/// A negative texel is a lossy codec's ringing (DWA's 8x8 blocks ring a few 1e-3 below zero next
/// to a bright sun) when it is within this fraction of the brightest value of any channel within
/// kRingReach pixels (the shipped maps' worst fraction: perf/README.md). It becomes 0. Any other
/// negative is refused.
constexpr float kRingFraction = 0.05f;
constexpr int kRingReach = 8;

float brightest_near(const RgbImage& img, int x, int y) {
  float m = 0.f;
  for (int yy = std::max(0, y - kRingReach); yy <= std::min(img.height - 1, y + kRingReach); ++yy)
    for (int dx = -kRingReach; dx <= kRingReach; ++dx) {
      const Vec3& v = img.at(((x + dx) % img.width + img.width) % img.width, yy);
      m = std::fmax(m, std::fmax(v.x, std::fmax(v.y, v.z)));
    }
  return m;
}

/// Refuses non-finite texels and negative ones that are not ringing, naming the first.
void check_texels(RgbImage& img, const std::string& path) {
  auto where = [&](int x, int y, int c) {
    return path + ": pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") channel " + "RGB"[c];
  };
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) {
        const float v = img.at(x, y)[c];
        if (!std::isfinite(v)) throw InputError(where(x, y, c) + " is " + std::to_string(v) + ": radiance must be finite");
        if (v < 0.f && -v > kRingFraction * brightest_near(img, x, y)) {
          char b[32];
          std::snprintf(b, sizeof b, "%g", double(v));
          throw InputError(where(x, y, c) + " is " + b + ": radiance must not be negative (only a lossy codec's ringing, within " +
                           std::to_string(int(kRingFraction * 100)) + "% of the brightest texel " + std::to_string(kRingReach) +
                           " pixels around, is taken as 0)");
        }
      }
  // Ringing becomes 0 once every texel is checked (each test above sees the file's values).
  for (Vec3& v : img.px) v = glm::max(v, Vec3(0.f));
}

}  // namespace

RgbImage read_exr(const std::string& path) {
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const long long w = (long long)dw.max.x - dw.min.x + 1, h = (long long)dw.max.y - dw.min.y + 1;
    if (w <= 0 || h <= 0 || w * h > kMaxPixels)
      throw InputError(path + ": data window of " + std::to_string(w) + " x " + std::to_string(h) + " pixels is out of range");
    const Imf::ChannelList& ch = file.header().channels();
    const bool grey = !ch.findChannel("R") && !ch.findChannel("G") && !ch.findChannel("B") && ch.findChannel("Y");
    if (!grey && !ch.findChannel("R") && !ch.findChannel("G") && !ch.findChannel("B")) throw InputError(path + ": no R, G, B or Y channel");
    RgbImage img{int(w), int(h)};
    std::vector<float> planes[3];
    Imf::FrameBuffer fb;
    const char* names[3] = {"R", "G", "B"};
    for (int c = 0; c < 3; ++c) {
      planes[c].assign(size_t(w * h), 0.f);
      char* base = reinterpret_cast<char*>(planes[c].data()) - (dw.min.x + dw.min.y * w) * long(sizeof(float));
      fb.insert(grey ? "Y" : names[c], Imf::Slice(Imf::FLOAT, base, sizeof(float), size_t(w) * sizeof(float), 1, 1, 0.0));
    }
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    for (size_t i = 0; i < img.px.size(); ++i) img.px[i] = Vec3(planes[0][i], planes[1][i], planes[2][i]);
    check_texels(img, path);
    return img;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot read as OpenEXR: " + e.what());
  }
}

void write_exr(const std::string& path, const RgbImage& img, ExrPixel pixel,
               const std::vector<std::pair<std::string, std::string>>& attributes) {
  write_file_atomic(path, encode_exr(img, pixel, attributes, path), "OpenEXR");
}

std::string encode_exr(const RgbImage& img, ExrPixel pixel, const std::vector<std::pair<std::string, std::string>>& attributes,
                       const std::string& path) {
  std::string bytes;
  try {
    Imf::Header header(img.width, img.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    const Imf::PixelType type = pixel == ExrPixel::Half ? Imf::HALF : Imf::FLOAT;
    for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(type));
    for (const auto& [name, value] : attributes) header.insert(name, Imf::StringAttribute(value));
    const size_t n = img.px.size();
    std::vector<float> f[3];
    std::vector<half> hf[3];
    Imf::FrameBuffer fb;
    const char* names[3] = {"R", "G", "B"};
    for (int c = 0; c < 3; ++c) {
      if (pixel == ExrPixel::Float) {
        f[c].resize(n);
        for (size_t i = 0; i < n; ++i) f[c][i] = img.px[i][c];
        fb.insert(names[c], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(f[c].data()), sizeof(float), size_t(img.width) * sizeof(float)));
      } else {
        hf[c].resize(n);
        // Beyond half's largest finite value (65504) a channel would become infinite: clamp it.
        for (size_t i = 0; i < n; ++i) hf[c][i] = half(std::fmin(img.px[i][c], 65504.f));
        fb.insert(names[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(hf[c].data()), sizeof(half), size_t(img.width) * sizeof(half)));
      }
    }
    MemoryStream stream(path);
    Imf::OutputFile file(stream, header);
    file.setFrameBuffer(fb);
    file.writePixels(img.height);
    bytes = stream.bytes();
  } catch (const std::exception& e) {
    throw InputError(path + ": cannot encode OpenEXR: " + e.what());
  }
  return bytes;
}

RgbImage read_radiance_image(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext != "exr" && ext != "hdr") throw InputError(path + ": environment maps are OpenEXR (.exr) or Radiance (.hdr) files");
  const std::string head = read_head(path, 16);
  if (ext == "exr") {
    require_kind(path, head, "an OpenEXR image", "an OpenEXR image");
    return read_exr(path);
  }
  require_kind(path, head, "a Radiance HDR image", "a Radiance HDR image");
  int w = 0, h = 0, n = 0;
  float* data = stbi_loadf(path.c_str(), &w, &h, &n, 3);
  if (!data) throw InputError(path + ": cannot read as Radiance HDR: " + (stbi_failure_reason() ? stbi_failure_reason() : "unknown"));
  if (w <= 0 || h <= 0 || (long long)w * h > kMaxPixels) {
    stbi_image_free(data);
    throw InputError(path + ": " + std::to_string(w) + " x " + std::to_string(h) + " pixels is out of range");
  }
  RgbImage img(w, h);
  for (size_t i = 0; i < img.px.size(); ++i) img.px[i] = Vec3(data[3 * i], data[3 * i + 1], data[3 * i + 2]);
  stbi_image_free(data);
  check_texels(img, path);
  return img;
}

}  // namespace pt
