#pragma once
// OpenEXR files (the OpenEXR library, Debian libopenexr-dev): latitude-longitude environment maps
// in (any compression OpenEXR reads, DWAB included), linear radiance out.
#include "core/image.hpp"

#include <string>
#include <utility>
#include <vector>

namespace pt {

enum class ExrPixel { Half, Float };

/// The R, G, B channels of an EXR's data window as linear floats (a missing channel reads 0; a
/// single Y channel is grey). Throws InputError naming the file and what failed.
RgbImage read_exr(const std::string& path);

/// Writes img as a scanline EXR with ZIP compression, R G B in half or float, each (name, value)
/// of attributes as a string attribute of the header; whole or not at all (write_file_atomic).
void write_exr(const std::string& path, const RgbImage& img, ExrPixel pixel,
               const std::vector<std::pair<std::string, std::string>>& attributes);

/// Radiance .hdr (RGBE, stb_image) or .exr by extension, for -e.
RgbImage read_radiance_image(const std::string& path);
/// The OpenEXR file's bytes, as write_exr writes them; `name` is for messages.
std::string encode_exr(const RgbImage& img, ExrPixel pixel, const std::vector<std::pair<std::string, std::string>>& attributes,
                       const std::string& name = "image");

}  // namespace pt
