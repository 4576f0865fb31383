#pragma once
// The command line: the course program's flags with its meanings, plus long options.
#include "io/exr.hpp"
#include "io/image.hpp"
#include "render/settings.hpp"

#include <string>
#include <vector>

namespace pt {

struct CliResult {
  RenderSettings settings;
  bool help = false;
  Tonemap tonemap = Tonemap::Srgb;  ///< --tonemap: the PNG's transfer curve
  ExrPixel exr_pixel = ExrPixel::Float;  ///< --exr-pixel: what -f/--hdr NAME.exr store
  std::string effective;  ///< the options given (command line and --config), as "key=value" pairs
};

/// CLI11 over the course's flags and the long options; --config FILE reads the same options from a
/// TOML file. Throws InputError with a message naming the flag on bad usage.
CliResult parse_cli(const std::vector<std::string>& args);
std::string usage_text();

/// Absurd sizes are refused before anything is allocated (bytes the film would need, etc.).
void check_render_limits(const RenderSettings& s);

}  // namespace pt
