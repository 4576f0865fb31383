#pragma once
// The debug modes (--mode normals | bvh-cost | bvh-boxes): camera rays only, no light transport.
#include "accel/bvh.hpp"
#include "core/counters.hpp"
#include "core/image.hpp"
#include "render/schedule.hpp"
#include "render/stages.hpp"

#include <vector>

namespace pt {

/// bvh-boxes: the boxes of the tree's nodes at one depth, each with its own colour.
struct BoxOverlay {
  std::vector<Bounds3> boxes;
  std::vector<Vec3> colours;
};
/// The children's boxes of the nodes at depth level - 1 (level 0: the whole tree's box), the
/// course program's view of a BVH level by level; leaves above that depth are not drawn there.
BoxOverlay boxes_at_depth(const Bvh& bvh, int level);

/// One tile: the mean shading normal (n * 0.5 + 0.5) of each pixel's -s camera rays into img, and
/// their mean cost (node visits + primitive tests per ray) into cost (row-major, one per pixel).
/// With boxes, the edges of each box in front of the surface are drawn over it in its colour,
/// about 1.5 pixels wide.
void debug_tile(const StageContext& ctx, const Tile& t, RgbImage& img, std::vector<float>& cost, TraceCounters& c,
                const BoxOverlay* boxes = nullptr);

/// bvh-cost's heat map of the per-pixel costs into img: blue (0), cyan, green, yellow, red (the
/// maximum); the log states the scale.
void bvh_cost_map(const std::vector<float>& cost, RgbImage& img);

}  // namespace pt
