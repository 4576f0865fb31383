#pragma once
// Everything a render is told; the CLI fills it (app/cli.hpp), the stages read it.
#include "accel/stream_mode.hpp"
#include "core/rng.hpp"
#include "render/lights.hpp"
#include "render/microfacet.hpp"
#include "scene/camera.hpp"

#include <cstdint>
#include <memory>
#include <string>

namespace pt {

enum class RenderMode { Path, Normals, BvhCost, BvhBoxes };
enum class RouletteMode { Throughput, Fixed, Off };
/// Pixel filter, by filter importance sampling of the camera-ray offsets: box (the course's
/// uniform offsets inside the pixel) or Blackman-Harris 1.5 px (Cycles' default).
enum class PixelFilter { Box, BlackmanHarris };

/// --accel: the BVH's split rule, or none (every ray against every primitive).
enum class AccelChoice { Sah, Median, Mean, None };

struct RenderSettings {
  int width = 800, height = 600;
  int spp = 1;                     ///< -s: camera rays per pixel (the maximum with -a)
  int light_samples = 1;           ///< -l: samples per area light
  int max_depth = 1;               ///< -m
  int min_depth = 0;               ///< --min-depth: with -o 1, record bounces min_depth to -m (2: indirect light only)
  bool accumulate_bounces = true;  ///< -o 1: every bounce up to -m; -o 0: only the m-th
  int threads = 0;                 ///< -t; 0: all hardware threads
  bool hemisphere = false;         ///< -H: direct light by uniform hemisphere sampling
  bool mis = true;                 ///< --mis on|off: light and BSDF samples combined (power heuristic)
  /// --area-sampling product|uniform: area-light points by a bilinear density fitted to the
  /// unoccluded integrand (area_light_weights), or uniform in area (the course's)
  bool area_product = true;
  /// --ambient-sampling receiver|sky: the ambient light's samples cosine-weighted around the
  /// receiver's normal and folded into the sky, or around +Y (ambient_light_pdf)
  bool ambient_receiver = true;
  /// --guide-specular Q: the probability that a diffuse bounce aims at a mirror, glass or
  /// refraction sphere (render/guiding.hpp); 0 turns it off
  float guide_specular = 0.25f;
  PointFalloff point_falloff = PointFalloff::File;  ///< --point-falloff file|inverse-square|none
  bool one_sided_emitters = false;                  ///< --one-sided-emitters: OBJ Ke surfaces emit from their front only
  /// -e: the environment map (built by the caller from the file env_map names), or null
  std::shared_ptr<const EnvironmentMap> environment;
  EnvSampling env_sampling = EnvSampling::Product;  ///< --env-sampling importance|product|uniform
  /// --microfacet-sampling visible|normals: the conductor's sampled normals
  MicrofacetSampling microfacet_sampling = MicrofacetSampling::Visible;
  float lens_radius = 0.f;      ///< -b
  float focal_distance = 4.7f;  ///< -d
  bool adaptive = false;        ///< -a given
  int batch = 32;               ///< -a BATCH
  float tolerance = 0.05f;      ///< -a TOL
  /// --allocate error: -s is the mean samples per pixel, placed in rounds of doubling budgets
  /// where each pixel's estimated error says they lower relMSE most (allocate_samples)
  bool allocate_error = false;
  RenderMode mode = RenderMode::Path;
  int bvh_level = 0;  ///< --bvh-level: the tree depth --mode bvh-boxes draws
  RouletteMode rr = RouletteMode::Throughput;
  float rr_termination = 0.35f;  ///< --rr P: fixed termination probability
  int rr_min_depth = 4;  ///< throughput roulette starts after this many bounces (Mitsuba 3's rr_depth; survival_probability says why 4)
  uint64_t seed = 0;
  SamplerKind sampler = SamplerKind::Sobol;  ///< --sampler sobol|random
  PixelFilter filter = PixelFilter::Box;     ///< --filter box|bh
  bool has_cell = false;                     ///< -p X Y DX DY: render only that cell
  int cell_x = 0, cell_y = 0, cell_w = 0, cell_h = 0;
  bool wavefront = true;                  ///< --integrator wavefront|path (path: the per-path baseline)
  bool pixel_variance = false;            ///< keep per-pixel illuminance moments without -a (tests, error bars)
  bool generic_kernels = false;           ///< --generic-kernels: no specialization (benchmarks what it saves)
  bool packets = true;                    ///< --packets: camera rays traced as coherent packets
  bool shadow_packets = false;            ///< --packets camera+shadow: also the light samples of camera-ray hits
  StreamMode streams = StreamMode::rule;  ///< --streams (accel/stream_mode.hpp)
  AccelChoice accel = AccelChoice::Sah;   ///< --accel sah|median|mean|none
  CameraOverride camera;
  std::string scene_file, output, hdr_output, stats_json, env_map;
  std::string reference, error_log;
  std::string checkpoint, resume;  ///< --checkpoint FILE, --resume FILE
  double checkpoint_every = 60;    ///< --checkpoint-every SECONDS
  double time_budget = 0;          ///< --time seconds (0: none)
  double target_error = 0;         ///< --target-error relMSE (0: none)
  bool quiet = false;
  bool progress = true;
};

}  // namespace pt
