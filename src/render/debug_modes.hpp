#pragma once
// The debug modes (--mode normals | bvh-cost): camera rays only, no light transport.
#include "core/counters.hpp"
#include "core/image.hpp"
#include "render/schedule.hpp"
#include "render/stages.hpp"

#include <vector>

namespace pt {

/// One tile: the mean shading normal (n * 0.5 + 0.5) of each pixel's -s camera rays into img, and
/// their mean cost (node visits + primitive tests per ray) into cost (row-major, one per pixel).
void debug_tile(const StageContext& ctx, const Tile& t, RgbImage& img, std::vector<float>& cost, TraceCounters& c);

/// bvh-cost's heat map of the per-pixel costs into img: blue (0), cyan, green, yellow, red (the
/// maximum); the log states the scale.
void bvh_cost_map(const std::vector<float>& cost, RgbImage& img);

}  // namespace pt
