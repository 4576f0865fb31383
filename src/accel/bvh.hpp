#pragma once
// The BVH, kNodeWidth children per node (core/simd.hpp: 8 with AVX, else 4; -DPT_NODE_WIDTH picks):
// node layout, leaf packs and the build entry point.
#include "accel/huge_pages.hpp"
#include "accel/intersect.hpp"
#include "core/macros.hpp"
#include "core/math.hpp"
#include "core/simd.hpp"
#include "scene/scene.hpp"

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace pt {

/// Offsets in the tree's storage are counted in units of this many bytes.
inline constexpr size_t kRefUnit = 8;

/// The deepest a built tree goes, counting its root and leaf levels: build_bvh guarantees it and
/// validate_bvh checks it, and the traversal stacks are sized from it.
inline constexpr int kMaxDepth = 64;
/// Entries a traversal stack needs: a walk pushes at most kNodeWidth - 1 children per interior level, and a
/// tree has at most kMaxDepth - 1 interior levels.
inline constexpr int kStackEntries = (kNodeWidth - 1) * kMaxDepth;

/// A child reference (madmann91/bvh's packed index): an interior node, a leaf, or nothing. Nodes
/// are addressed by their offset in the tree's storage in kRefUnit units: the walk adds a reference
/// to one base pointer, scaled by the addressing mode, where indices took a multiply and a second
/// base register per step (perf/README.md). Leaves come in one of two encodings, fixed per tree (Bvh::
/// leaves_are_packs): in triangle-only trees a leaf is its one Tri4 pack's offset with the pack's
/// primitive count in the 2 low bits (packs start at multiples of 32 bytes), so a visit counts its
/// tests without reading the pack, and the first of its lanes in bits 29-30: sibling leaves share
/// packs, each leaf a run of lanes of one; in trees with spheres a leaf is the index of its
/// LeafRecord. During the build, nodes are numbered by index; Bvh::set_nodes turns them into offsets.
enum class ChildRef : uint32_t {};
/// The empty reference (no child): all ones.
inline constexpr ChildRef kEmptyChild = ChildRef(0xffffffffu);

/// Making and reading child references (a scoped enum, so the walk's loads, stores and compares
/// are those of the integer it packs, and nothing converts to or from a raw integer implicitly).
namespace ref {
inline constexpr uint32_t kLeafBit = 0x80000000u, kCountMask = 3u, kLaneShift = 29u, kLaneMask = 3u << kLaneShift;
/// The largest offset or index a reference holds (31 bits), and the largest pack offset a pack
/// leaf holds (29 bits: 4 GiB in kRefUnit units).
inline constexpr size_t kMaxIndex = size_t(0x7ffffffeu);
inline constexpr size_t kMaxPackOffset = (size_t(1) << kLaneShift) - 1;
constexpr uint32_t bits(ChildRef c) { return static_cast<uint32_t>(c); }
constexpr ChildRef make_node(uint32_t offset) { return ChildRef(offset); }
/// A triangle-only tree's leaf: its pack's offset (a multiple of 4 units), its first lane and its
/// primitive count (1 to 4; lane + prims <= 4).
constexpr ChildRef make_pack_leaf(uint32_t pack, uint32_t lane, uint32_t prims) {
  return ChildRef(kLeafBit | lane << kLaneShift | pack | (prims - 1));
}
/// A leaf by the index of its LeafRecord (trees with spheres, and every tree during the build).
constexpr ChildRef make_leaf(uint32_t record) { return ChildRef(kLeafBit | record); }
constexpr bool is_empty(ChildRef c) { return c == kEmptyChild; }
constexpr bool is_leaf(ChildRef c) { return (bits(c) & kLeafBit) != 0; }  ///< a leaf (the empty reference counts as one)
constexpr uint32_t node(ChildRef c) { return bits(c); }                   ///< an interior node's offset (or index, during the build)
constexpr uint32_t pack(ChildRef c) { return bits(c) & ~(kLeafBit | kLaneMask | kCountMask); }  ///< a pack leaf's pack offset
constexpr uint32_t prims(ChildRef c) { return (bits(c) & kCountMask) + 1; }                     ///< a pack leaf's primitive count
constexpr uint32_t lane(ChildRef c) { return (bits(c) & kLaneMask) >> kLaneShift; }             ///< a pack leaf's first lane
/// A pack leaf's lanes as a mask: prims(c) lanes from lane(c).
constexpr uint32_t lanes(ChildRef c) { return ((2u << (bits(c) & kCountMask)) - 1u) << lane(c); }
constexpr uint32_t record(ChildRef c) { return bits(c) & ~kLeafBit; }  ///< a record leaf's index
}  // namespace ref

/// kNodeWidth children's boxes in SoA: bounds[0..5] = lo_x, hi_x, lo_y, hi_y, lo_z, hi_z
/// (kNodeWidth lanes each), so a ray picks its near/far planes by octant with an index (near x =
/// bounds[sign_x]). 28 bytes per child, 32-byte aligned (the rows' batch loads): 224 bytes at
/// width 8, 128 at width 4.
struct alignas(32) WideNode {
  float bounds[6][kNodeWidth];
  ChildRef child[kNodeWidth];
};
static_assert(sizeof(WideNode) == (28 * kNodeWidth + 31) / 32 * 32, "28 bytes per child, rounded up to 32");

/// Half the surface area of a box in double (0 for an empty box): the SAH's measure.
inline double half_area(const Bounds3& b) {
  if (!b.valid()) return 0.0;
  const double x = double(b.hi.x) - b.lo.x, y = double(b.hi.y) - b.lo.y, z = double(b.hi.z) - b.lo.z;
  return x * y + y * z + z * x;
}

/// Child i's box.
inline Bounds3 child_box(const WideNode& n, int i) {
  Bounds3 b;
  b.lo = Vec3(n.bounds[0][i], n.bounds[2][i], n.bounds[4][i]);
  b.hi = Vec3(n.bounds[1][i], n.bounds[3][i], n.bounds[5][i]);
  return b;
}

/// Four triangles, vertex components SoA: v[vertex][axis][lane]. Unused lanes repeat lane 0 with
/// prim id kNoHit (they can never win a closest-hit and any-hit checks the id). In triangle-only
/// trees a pack holds the triangles of one to four sibling leaves, and a leaf tests only its lanes.
struct alignas(16) Tri4 {
  float v[3][3][4];
  uint32_t prim[4];
  /// The lanes that hold a triangle (1 to 4 in a built tree).
  uint32_t prim_count() const {
    uint32_t n = 0;
    for (uint32_t id : prim) n += id != kNoHit;
    return n;
  }
};
inline constexpr uint32_t kNodeUnits = sizeof(WideNode) / kRefUnit;  ///< a node's size in ChildRef units
inline constexpr uint32_t kPackUnits = sizeof(Tri4) / kRefUnit;      ///< a pack's size in ChildRef units
static_assert(sizeof(WideNode) % kRefUnit == 0 && sizeof(Tri4) % kRefUnit == 0, "references address whole nodes and packs");

/// A view of n consecutive T (the tree's nodes or packs).
template <class T>
struct Span {
  T* ptr = nullptr;
  size_t count = 0;
  T* begin() const { return ptr; }
  T* end() const { return ptr + count; }
  size_t size() const { return count; }
  bool empty() const { return count == 0; }
  T& operator[](size_t i) const { return ptr[i]; }
};

struct LeafRecord {
  uint32_t first_pack = 0;  ///< the first Tri4 pack, as a reference (Bvh::pack); the others follow it
  uint16_t tri_count = 0;   ///< number of Tri4 packs
  uint16_t sph_count = 0;   ///< number of spheres
  uint32_t sph_first = 0;   ///< first entry of sphere_order
};

struct BuildStats {
  double seconds = 0;
  size_t primitives = 0, nodes = 0, leaves = 0, tri_packs = 0;
  size_t leaf_records = 0;  ///< LeafRecords stored (none in triangle-only trees, whose leaves are their packs)
  size_t split_refs = 0;    ///< triangles in more than one leaf (spatial splits): leaf references beyond one each
  int depth = 0;
  double sah_cost = 0;
  double avg_leaf_prims = 0;
  int max_leaf_prims = 0;
  size_t bytes() const;
};

/// --accel: how nodes split their primitives: the binned SAH (with spatial and size splits and
/// interior leaf splits), the object median along the widest centroid axis, or the centroids' mean
/// along the axis of their greatest variance (the seed's experiments).
enum class SplitMethod { Sah, Median, Mean };

struct BuildOptions {
  SplitMethod method = SplitMethod::Sah;  ///< Median and Mean turn the SAH's refinements off
  bool spheres = true;                    ///< the scene's spheres too (the camera-only emitters' tree has none)
  int bins = 32;
  int max_leaf = 4;                  ///< a leaf holds at most this many primitives (one Tri4 pack)
  size_t parallel_threshold = 1024;  ///< subtrees larger than this are built as parallel tasks
  bool spatial_splits = true;        ///< SBVH (Stich et al. 2009): split references at planes where that lowers the SAH
  double split_budget = 0.5;         ///< extra references spatial splits may add, as a fraction of the triangles
  double spatial_alpha = 1e-2;       ///< try a spatial split when the object split's children overlap by this much of the root area
  int spatial_bins = 16;             ///< bins per axis of the spatial-split search
  /// Ranges of up to max_leaf references are split further when that lowers their cost for rays
  /// that start inside the scene (bounce and shadow rays): a box's cost is its half area plus
  /// 2 * volume / chord (a segment of length chord from a random interior origin overlaps a
  /// convex box with probability proportional to V + S/4 * chord; Cauchy's mean projection), chord
  /// the root box's mean chord length 4V/S. The plain SAH, which assumes rays from outside, keeps
  /// big triangles of different walls in one leaf whose box every interior ray enters.
  bool interior_leaf_splits = true;
  double node_cost = 0.25;  ///< a node test's cost against one Tri4 pack test's (leaf-split decisions)
  /// A leaf becomes a node of smaller leaves only where that saves at least this fraction of the
  /// root's interior cost besides the node's test: a room's walls, not the slivers deep in a mesh,
  /// whose nodes cost bytes and no measured speed (perf/README.md).
  double min_group_gain = 1e-3;
  /// The object-split search bins by each reference's size (log2 of its box's half area) as a
  /// fourth axis, where sizes in a range differ by more than 2^8: big primitives around small ones
  /// (a room's walls around a mesh) share centroids with them, so no centroid plane separates them.
  bool size_splits = true;
};

struct Bvh {
  /// Leaf records, by ChildRef::record: trees with spheres only (a triangle-only tree's leaf
  /// reference addresses its one pack, and leaf() makes its record from it).
  std::vector<LeafRecord> leaves;
  std::vector<uint32_t> sphere_order;  ///< sphere indices, grouped by leaf
  ChildRef root = kEmptyChild;
  Bounds3 bounds;
  BuildStats stats;
  bool has_tris = false, has_spheres = false;

  /// The node a reference addresses, and the pack at an offset (ref::pack, LeafRecord::first_pack).
  const WideNode& node(ChildRef c) const { return *reinterpret_cast<const WideNode*>(base() + size_t(ref::node(c)) * kRefUnit); }
  const Tri4& pack(uint32_t ref) const { return *reinterpret_cast<const Tri4*>(base() + size_t(ref) * kRefUnit); }
  /// Nodes and packs by index (node 0 is the root when the tree has nodes), for checks and statistics.
  Span<const WideNode> nodes() const { return {reinterpret_cast<const WideNode*>(base()), node_count_}; }
  Span<const Tri4> tri_packs() const { return {reinterpret_cast<const Tri4*>(base() + pack_offset()), pack_count_}; }
  Span<Tri4> tri_packs() { return {reinterpret_cast<Tri4*>(const_cast<unsigned char*>(base()) + pack_offset()), pack_count_}; }
  /// References of node i and pack j.
  static ChildRef node_ref(size_t i) { return ref::make_node(uint32_t(i * kNodeUnits)); }
  uint32_t pack_ref(size_t j) const { return uint32_t((pack_offset() + j * sizeof(Tri4)) / kRefUnit); }
  /// Whether leaf references address their pack (triangle-only trees) rather than a LeafRecord.
  bool leaves_are_packs() const { return has_tris && !has_spheres; }
  /// The leaf record of a leaf reference, in either encoding (a triangle-only tree's: its one pack),
  /// and the lanes of its packs that are the leaf's (a triangle-only tree's: a run of one pack).
  LeafRecord leaf(ChildRef c) const { return leaves_are_packs() ? LeafRecord{ref::pack(c), 1, 0, 0} : leaves[ref::record(c)]; }
  uint32_t leaf_lanes(ChildRef c) const { return leaves_are_packs() ? ref::lanes(c) : 0xfu; }
  /// Whether c is a reference this tree can follow (a node's or a leaf's).
  bool valid_ref(ChildRef c) const;
  bool valid_pack(uint32_t ref) const;  ///< whether ref addresses a pack
  /// The build's two steps into the storage (one block, nodes first): allocate room for the nodes
  /// and packs (the leaf records already in place) and return the packs to fill; then set_nodes
  /// copies the nodes and rewrites the references of nodes, root and leaf records, given as indices
  /// (make_node(i), make_leaf(record)), into offsets, and gives leaf record r the reference of pack
  /// leaf_packs[r] (the packs' indices, which the build keeps apart from the records); in a
  /// triangle-only tree leaf record r becomes pack_leaves[r] (a make_pack_leaf reference).
  /// allocate throws std::length_error beyond what the references address (16 GiB; 4 GiB in
  /// triangle-only trees).
  Span<Tri4> allocate(size_t nodes, size_t packs);
  void set_nodes(Span<const WideNode> nodes, const std::vector<uint32_t>& leaf_packs, const std::vector<ChildRef>& pack_leaves = {});

 private:
  struct alignas(64) Line {
    unsigned char b[64];
  };
  /// Leaves new lines uninitialized (the build writes every byte the walk reads); trees of 2 MiB and
  /// more on 2 MiB pages.
  std::vector<Line, PageAllocator<Line>> storage_;  ///< nodes (sizeof(WideNode) each), then packs (160 bytes each)
  size_t node_count_ = 0, pack_count_ = 0;
  /// The block's start (data(): no branch on emptiness in the walk; an empty tree reads nothing).
  const unsigned char* base() const { return reinterpret_cast<const unsigned char*>(storage_.data()); }
  size_t pack_offset() const { return node_count_ * sizeof(WideNode); }
};

/// Build over the scene's triangles and spheres; with tri_mask, only triangles whose entry is
/// non-zero (the renderer keeps camera-only emitters in a tree of their own).
Bvh build_bvh(const Scene& scene, const BuildOptions& opt = {}, const std::vector<uint8_t>* tri_mask = nullptr);

}  // namespace pt
