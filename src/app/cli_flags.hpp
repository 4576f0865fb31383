#pragma once
// The renderer's flags (app/cli.cpp parses with them): the values as typed, their validators, and
// their declaration on a CLI11 app, the course's flags and the long options in groups.
#include "app/cli.hpp"

#include <CLI/CLI.hpp>

#include <map>
#include <string>
#include <vector>

namespace pt::cli {

constexpr long long kMaxSpp = 1LL << 30;
constexpr long long kMaxSize = 1LL << 20;

/// An integer (or a real) in [lo, hi], checked as text before CLI11 converts it, so that a bad value
/// is named with the flag and the range it must lie in.
CLI::Validator integer_in(long long lo, long long hi);
CLI::Validator real_in(double lo, double hi);

/// Values as parsed, before they are turned into RenderSettings.
struct FlagValues {
  long long bvh_level = 0, spp = 1, light_samples = 1, threads = 0, max_depth = 1, min_depth = 0, accumulate = 1, rr_depth = 4, seed = 0;
  double lens_radius = 0, focal_distance = 4.7, time_budget = 0, target_error = 0, vfov = 0, exposure = 0;
  std::string serve, serve_maps;
  std::vector<long long> size, cell;
  std::vector<std::string> adaptive;  // N TOL, checked as a pair
  std::vector<double> look_from, look_at, up;
  std::string rr = "auto";
  /// --packets: camera rays only, the light samples of camera hits too, or none.
  enum class Packets { camera, camera_shadow, off } packets = Packets::camera;
  Tonemap tonemap = Tonemap::Srgb;
  ExrPixel exr_pixel = ExrPixel::Float;
  std::map<std::string, std::string> typed_choices;  ///< add_choice: each choice's value as typed
  bool hemisphere = false, file_camera = false, quiet = false, no_progress = false, generic = false, help = false;
  std::string config;
};

/// Declares every option on app, bound to r and to the settings.
void declare(CLI::App& app, FlagValues& r, RenderSettings& s);

/// app.config_to_str's lines with each choice's value as typed (add_choice's transformer left a
/// number).
std::string typed_config(const std::string& config, const std::map<std::string, std::string>& typed);

}  // namespace pt::cli
