#pragma once
// The 4-wide BVH: node layout, leaf packs and the build entry point.
#include "core/math.hpp"
#include "scene/scene.hpp"

#include <vector>

namespace pt {

/// A child reference: a node index, or (kLeafBit | leaf index), or kEmptyChild.
using ChildRef = uint32_t;
inline constexpr ChildRef kLeafBit = 0x80000000u;
inline constexpr ChildRef kEmptyChild = 0xffffffffu;

/// Four children's boxes in SoA: bounds[0..5] = lo_x, hi_x, lo_y, hi_y, lo_z, hi_z (4 lanes each),
/// so a ray picks its near/far planes by octant with an index (near x = bounds[sign_x]).
struct alignas(64) Node4 {
  float bounds[6][4];
  ChildRef child[4];
  uint32_t pad[4];
};
static_assert(sizeof(Node4) == 128, "one node = two cache lines");

/// Four triangles, vertex components SoA: v[vertex][axis][lane]. Unused lanes repeat lane 0 with
/// prim id kNoHit (they can never win a closest-hit and any-hit checks the id).
struct alignas(16) Tri4 {
  float v[3][3][4];
  uint32_t prim[4];
};

struct LeafRecord {
  uint32_t tri_first = 0;  ///< first Tri4 pack
  uint16_t tri_count = 0;  ///< number of Tri4 packs
  uint16_t sph_count = 0;  ///< number of spheres
  uint32_t sph_first = 0;  ///< first entry of sphere_order
};

struct BuildStats {
  double seconds = 0;
  size_t primitives = 0, nodes = 0, leaves = 0, tri_packs = 0;
  size_t split_refs = 0;  ///< triangles in more than one leaf (spatial splits): leaf references beyond one each
  int depth = 0;
  double sah_cost = 0;
  double avg_leaf_prims = 0;
  int max_leaf_prims = 0;
  size_t bytes() const;
};

struct BuildOptions {
  int bins = 32;
  int max_leaf = 4;                ///< a leaf holds at most this many primitives (one Tri4 pack)
  size_t parallel_threshold = 8192; ///< subtrees larger than this are built as parallel tasks
  bool spatial_splits = true;       ///< SBVH (Stich et al. 2009): split references at planes where that lowers the SAH
  double split_budget = 0.5;        ///< extra references spatial splits may add, as a fraction of the triangles
  double spatial_alpha = 1e-3;      ///< try a spatial split when the object split's children overlap by this much of the root area
  int spatial_bins = 16;            ///< bins per axis of the spatial-split search
  /// Ranges of up to max_leaf references are split further when that lowers their cost for rays
  /// that start inside the scene (bounce and shadow rays): a box's cost is its half area plus
  /// 2 * volume / chord (a segment of length chord from a random interior origin overlaps a
  /// convex box with probability proportional to V + S/4 * chord; Cauchy's mean projection), chord
  /// the root box's mean chord length 4V/S. The plain SAH, which assumes rays from outside, keeps
  /// big triangles of different walls in one leaf whose box every interior ray enters.
  bool interior_leaf_splits = true;
  double node_cost = 0.25;          ///< a node test's cost against one Tri4 pack test's (leaf-split decisions)
  /// The object-split search bins by each reference's size (log2 of its box's half area) as a
  /// fourth axis, where sizes in a range differ by more than 2^8: big primitives around small ones
  /// (a room's walls around a mesh) share centroids with them, so no centroid plane separates them.
  bool size_splits = true;
};

struct Bvh4 {
  std::vector<Node4> nodes;
  std::vector<LeafRecord> leaves;
  std::vector<Tri4> tri_packs;
  std::vector<uint32_t> sphere_order;  ///< sphere indices, grouped by leaf
  ChildRef root = kEmptyChild;
  Bounds3 bounds;
  BuildStats stats;
  bool has_tris = false, has_spheres = false;
};

/// Build over the scene's triangles and spheres; with tri_mask, only triangles whose entry is
/// non-zero (the renderer keeps camera-only emitters in a tree of their own).
Bvh4 build_bvh4(const Scene& scene, const BuildOptions& opt = {}, const std::vector<uint8_t>* tri_mask = nullptr,
                bool include_spheres = true);

/// Tree invariants (every primitive in exactly one leaf, child boxes enclose their contents, no
/// NaN boxes; with spatial splits: every triangle in at least one leaf, each leaf box overlapping its
/// triangles and every vertex inside a leaf box that holds it); returns an empty string when
/// valid, else what is wrong.
std::string validate_bvh4(const Bvh4& bvh, const Scene& scene, const std::vector<uint8_t>* tri_mask = nullptr);

}  // namespace pt
