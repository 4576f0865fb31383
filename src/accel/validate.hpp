#pragma once
// Checks and figures of a built BVH: its invariants (tests, and the build's own checks) and the
// statistics the log and --stats-json report.
#include "accel/bvh.hpp"

#include <string>
#include <vector>

namespace pt {

/// Fills bvh.stats' node, leaf and pack counts, depth (levels, root and leaves counted), SAH cost
/// (1 per node test, 1 per primitive test, by area relative to the root) and leaf sizes.
void measure_tree(Bvh& bvh);

/// The triangle ids a leaf reference holds (its lanes of its packs, padding left out), and those
/// of every leaf of the tree, depth first.
std::vector<uint32_t> leaf_triangles(const Bvh& bvh, ChildRef leaf);
std::vector<std::vector<uint32_t>> leaf_triangles(const Bvh& bvh);

/// Tree invariants (depth at most kMaxDepth, every reference followable, every primitive in exactly
/// one leaf, child boxes enclose their contents, no NaN boxes; with spatial splits: every triangle
/// in at least one leaf, each leaf box overlapping its triangles and every vertex inside a leaf box
/// that holds it); returns an empty string when valid, else what is wrong.
std::string validate_bvh(const Bvh& bvh, const Scene& scene, const std::vector<uint8_t>* tri_mask = nullptr);

}  // namespace pt
