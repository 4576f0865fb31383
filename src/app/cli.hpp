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
  Tonemap tonemap = Tonemap::Srgb;       ///< --tonemap: the PNG's transfer curve
  ExrPixel exr_pixel = ExrPixel::Float;  ///< --exr-pixel: what -f/--hdr NAME.exr store
  std::string effective;                 ///< the options given (command line and --config), as "key=value" pairs
  float exposure = 0.f;                  ///< --exposure: PNG/JPEG radiance times 2^exposure
  std::string serve;                     ///< --serve [HOST:]PORT: run the live viewer (app/viewer)
  std::vector<std::string> serve_maps;   ///< --serve-maps: the viewer's other -e choices
};

/// CLI11 over the course's flags and the long options; --config FILE reads the same options from a
/// TOML file. Throws InputError with a message naming the flag on bad usage.
CliResult parse_cli(const std::vector<std::string>& args);
std::string usage_text();

/// The arguments in groups as parsed: an option with its values, or one positional argument.
/// Throws InputError as parse_cli does on unknown options and missing values.
std::vector<std::vector<std::string>> option_groups(const std::vector<std::string>& args);

/// Absurd sizes are refused before anything is allocated (bytes the film would need, etc.).
void check_render_limits(const RenderSettings& s);

}  // namespace pt
