#pragma once
// The pieces of the BVH build (accel/build.cpp) that its other files share: primitive references
// and ranges, the split search's bins and SAH sweep, the clipping of triangle references at a
// plane (spatial splits), the partitions of a small range's references into groups
// (set_partitions.cpp) and the leaves' triangle packs (leaf_packs.cpp).
#include "accel/bvh.hpp"
#include "accel/huge_pages.hpp"
#include "core/simd.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <vector>

namespace pt::bvh_build {

/// c and size are adjacent: the object-split search loads the four keys as one batch.
struct PrimRef {
  Vec3 lo, hi;
  Vec3 c;
  float size = 0.f;  ///< log2 of the box's half area (the split search's fourth axis)
  uint32_t id;
};
static_assert(offsetof(PrimRef, size) == offsetof(PrimRef, c) + 3 * sizeof(float), "keys c.x c.y c.z size in a row");

/// An object bin: (key - lo) * scale in float, truncated, at most nb - 1 (key >= lo, and scale at
/// most kMaxBinScale keeps the product finite). The binning pass computes it four keys at a time
/// (vfloat4, the same float operations), the partition one key at a time.
inline constexpr double kMaxBinScale = 1e30;
inline int object_bin(float key, float lo, float scale, int nb) { return std::min(nb - 1, int((key - lo) * scale)); }

/// log2 of a box's half area, floored at 2^-100 (points and flat slivers); in double, so that
/// boxes up to the float range (1e38) give finite keys.
inline float size_key(const Vec3& lo, const Vec3& hi) {
  const double x = double(hi.x) - lo.x, y = double(hi.y) - lo.y, z = double(hi.z) - lo.z;
  return float(std::log2(std::fmax(x * y + y * z + z * x, 7.9e-31)));
}

/// Reference arrays: elements left uninitialized by resize, arrays of 2 MiB and more on 2 MiB
/// pages (PageAllocator).
using RefVec = std::vector<PrimRef, PageAllocator<PrimRef>>;

/// A node's references (its own vector: spatial splits add references) and their bounds.
struct Range {
  RefVec refs;
  Bounds3 box, cbox;
  float size_lo = 0.f, size_hi = 0.f;  ///< range of the references' size keys
  uint32_t size() const { return uint32_t(refs.size()); }
  size_t budget = 0;  ///< spatial-split references this subtree may still add
};

struct Subtree {
  std::vector<WideNode, PageAllocator<WideNode>> nodes;
  std::vector<uint32_t, PageAllocator<uint32_t>> leaf_ids;                                              ///< primitive ids, leaf after leaf
  std::vector<std::pair<uint32_t, uint32_t>, PageAllocator<std::pair<uint32_t, uint32_t>>> leaf_spans;  ///< [first, end) into leaf_ids
  /// Room for the tree of n references (nodes of 2 or more children: under n / 2 + 1 of them; at
  /// most n leaves), so that appending subtrees does not grow the arrays by copies; pages of it left
  /// unused are never touched.
  void reserve_for(size_t n) {
    nodes.reserve(n / 2 + 2);
    leaf_ids.reserve(n);
    leaf_spans.reserve(n);
  }
};

inline Bounds3 intersect_boxes(const Bounds3& a, const Bounds3& b) {
  Bounds3 r;
  r.lo = glm::max(a.lo, b.lo);
  r.hi = glm::min(a.hi, b.hi);
  return r;
}

inline void finish_range(Range& r) {
  r.box = Bounds3();
  r.cbox = Bounds3();
  r.size_lo = std::numeric_limits<float>::infinity();
  r.size_hi = -std::numeric_limits<float>::infinity();
  for (const PrimRef& p : r.refs) {
    r.box.grow(Bounds3{p.lo, p.hi});
    r.cbox.grow(p.c);
    r.size_lo = p.size < r.size_lo ? p.size : r.size_lo;  // size keys are finite (size_key)
    r.size_hi = p.size > r.size_hi ? p.size : r.size_hi;
  }
}

inline double volume_d(const Bounds3& b) {
  if (!b.valid()) return 0.0;
  return (double(b.hi.x) - b.lo.x) * (double(b.hi.y) - b.lo.y) * (double(b.hi.z) - b.lo.z);
}

/// Size keys (log2 of half areas) differ by more than this before the split search bins by size.
inline constexpr float kSizeSpread = 8.f;

/// Levels split by the SAH; deeper ranges are split at their median count, which bounds the depth
/// (kMaxDepth): a node's children hold at most half its references once every split halves, so
/// 2^31 references are down to 4 after 29 median levels, and a range of 4 ends in leaves within
/// 3 more (every grouping shrinks it), the leaf at most at level kSahDepth + 33 counting the root.
inline constexpr int kSahDepth = kMaxDepth - 34;
static_assert(kSahDepth + 33 <= kMaxDepth, "median levels must fit under kMaxDepth");

/// The object-split search's bins: per key axis (x, y, z, size), each of the first nb bins' box
/// (lanes 0-2 of lo and hi) and count.
struct ObjectBins {
  int nb;
  vfloat4 lo[4][64], hi[4][64];
  uint32_t count[4][64];
  explicit ObjectBins(int bins) : nb(bins) {
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < nb; ++b) {
        lo[a][b] = vfloat4(kInf);
        hi[a][b] = vfloat4(-kInf);
        count[a][b] = 0;
      }
  }
  void merge(const ObjectBins& o) {
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < nb; ++b) {
        lo[a][b] = xsimd::min(lo[a][b], o.lo[a][b]);
        hi[a][b] = xsimd::max(hi[a][b], o.hi[a][b]);
        count[a][b] += o.count[a][b];
      }
  }
  Bounds3 box(int a, int b) const {
    alignas(16) float l[4], h[4];
    lo[a][b].store_aligned(l);
    hi[a][b].store_aligned(h);
    return Bounds3{Vec3(l[0], l[1], l[2]), Vec3(h[0], h[1], h[2])};
  }
};
/// The spatial-split search's bins along one axis: each bin's box (of the reference pieces in it)
/// and how many references enter and leave there.
struct SpatialBins {
  Bounds3 box[64];
  uint32_t enter[64] = {}, exit[64] = {};
  void merge(const SpatialBins& o) {
    for (int b = 0; b < 64; ++b) {
      box[b].grow(o.box[b]);
      enter[b] += o.enter[b];
      exit[b] += o.exit[b];
    }
  }
};
/// Ranges of at least this many references bin in parallel (ObjectBins, SpatialBins).
inline constexpr size_t kParallelBinning = 16384;

/// Bins (ObjectBins, SpatialBins) of references [0, n): bin(bins, begin, end) adds a chunk. Large
/// ranges (the top levels, before subtrees run as tasks) bin in parallel chunks: boxes grow by
/// min / max and counts add, so the merged bins are the serial ones exactly.
template <class Bins, class BinFn>
Bins bin_chunks(size_t n, const Bins& empty, const BinFn& bin) {
  if (n < kParallelBinning) {
    Bins bins = empty;
    bin(bins, 0, n);
    return bins;
  }
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, n, kParallelBinning / 4), empty,
      [&](const tbb::blocked_range<size_t>& rg, Bins acc) {
        bin(acc, rg.begin(), rg.end());
        return acc;
      },
      [](Bins a, const Bins& b) {
        a.merge(b);
        return a;
      });
}

/// Leaves are tested 4 primitives at a time: SAH counts packs.
inline double packs(uint32_t n) { return double((n + 3) / 4); }

/// SAH sweep over nb bins: for the plane after bin b (b < nb - 1) with references on both sides,
/// f(b, cost, n_left, n_right, left_box, right_box). Left counts add lc over the bins, right
/// counts rc: object bins pass their counts twice, spatial bins their entries and exits.
template <class F>
void sah_sweep(int nb, const Bounds3* bb, const uint32_t* lc, const uint32_t* rc, F&& f) {
  Bounds3 right_box[64];
  uint32_t right_cnt[64];
  Bounds3 acc;
  uint32_t n = 0;
  for (int b = nb - 1; b > 0; --b) {
    acc.grow(bb[b]);
    n += rc[b];
    right_box[b] = acc;
    right_cnt[b] = n;
  }
  acc = Bounds3();
  n = 0;
  for (int b = 0; b < nb - 1; ++b) {
    // A bin that adds nothing (no reference enters or leaves, no box) leaves the plane after it
    // the same counts and boxes as the plane before it: that cost is evaluated once, and an equal
    // cost never replaces the first one found.
    if (b > 0 && lc[b] == 0 && rc[b] == 0 && !bb[b].valid()) continue;
    acc.grow(bb[b]);
    n += lc[b];
    if (n == 0 || right_cnt[b + 1] == 0) continue;
    f(b, half_area(acc) * packs(n) + half_area(right_box[b + 1]) * packs(right_cnt[b + 1]), n, right_cnt[b + 1], acc, right_box[b + 1]);
  }
}

/// Splits a triangle reference at an axis-aligned plane (Stich et al. 2009, "Spatial Splits in
/// Bounding Volume Hierarchies", sec. 4.3): each side's box bounds the triangle's vertices and
/// edge crossings on that side (crossings computed in double and rounded outward), clamped to the
/// reference's box and the half-space. A side without any of the triangle is left invalid.
inline void split_triangle_ref(const Vec3 v[3], const PrimRef& ref, int axis, float plane, Bounds3& left, Bounds3& right) {
  Bounds3 l, r;
  for (int i = 0; i < 3; ++i) {
    const Vec3& a = v[i];
    const Vec3& b = v[(i + 1) % 3];
    const float pa = a[axis], pb = b[axis];
    if (pa <= plane) l.grow(a);
    if (pa >= plane) r.grow(a);
    if ((pa < plane && pb > plane) || (pa > plane && pb < plane)) {
      const double t = (double(plane) - pa) / (double(pb) - pa);
      Vec3 lo, hi;
      for (int k = 0; k < 3; ++k) {
        const double x = double(a[k]) + t * (double(b[k]) - double(a[k]));
        lo[k] = next_float_down(float(x));
        hi[k] = next_float_up(float(x));
      }
      lo[axis] = hi[axis] = plane;
      l.grow(lo);
      l.grow(hi);
      r.grow(lo);
      r.grow(hi);
    }
  }
  Bounds3 box;
  box.lo = ref.lo;
  box.hi = ref.hi;
  Bounds3 lh = box, rh = box;
  lh.hi[axis] = std::min(lh.hi[axis], plane);
  rh.lo[axis] = std::max(rh.lo[axis], plane);
  left = l.valid() ? intersect_boxes(l, lh) : Bounds3();
  right = r.valid() ? intersect_boxes(r, rh) : Bounds3();
}

/// The spatial-split search's estimate of split_triangle_ref over every plane a reference spans:
/// the boxes of the triangle's pieces in bins b0..b1 (its vertices and its edges' crossings of the
/// planes between, clamped to the reference's box and each bin's slab), grown into bb. One pass over
/// the edges in float, where cutting plane by plane took b1 - b0 calls in double; the chosen split
/// itself is made by split_triangle_ref (conservative rounding). frag: scratch of empty boxes, left
/// empty.
template <class BinOf>
void bin_fragments(const Vec3 v[3], const PrimRef& ref, int axis, const float* planes, int b0, int b1, BinOf&& bin_of, Bounds3* bb,
                   Bounds3* frag) {
  auto bin_in = [&](float x) { return std::clamp(bin_of(x), b0, b1); };  // vertices outside a clipped reference
  for (int i = 0; i < 3; ++i) frag[bin_in(v[i][axis])].grow(v[i]);
  for (int i = 0; i < 3; ++i) {
    Vec3 a = v[i], b = v[(i + 1) % 3];
    if (a[axis] > b[axis]) std::swap(a, b);
    const float pa = a[axis], pb = b[axis];
    if (!(pb > pa)) continue;
    const int k0 = bin_in(pa), k1 = bin_in(pb);
    for (int k = k0; k < k1; ++k) {  // plane k separates bins k and k + 1
      const float pl = planes[k];
      if (!(pl > pa && pl < pb)) continue;
      Vec3 x = a + ((pl - pa) / (pb - pa)) * (b - a);
      x[axis] = pl;
      frag[k].grow(x);
      frag[k + 1].grow(x);
    }
  }
  for (int k = b0; k <= b1; ++k) {
    if (!frag[k].valid()) continue;
    Bounds3 f;
    f.lo = glm::max(frag[k].lo, ref.lo);
    f.hi = glm::min(frag[k].hi, ref.hi);
    if (k > b0) f.lo[axis] = std::max(f.lo[axis], planes[k - 1]);
    if (k < b1) f.hi[axis] = std::min(f.hi[axis], planes[k]);
    if (f.valid()) bb[k].grow(f);
    frag[k] = Bounds3();
  }
}

inline PrimRef make_ref(const Bounds3& b, uint32_t id) {
  PrimRef p;
  p.lo = b.lo;
  p.hi = b.hi;
  p.c = 0.5f * p.lo + 0.5f * p.hi;
  p.id = id;
  p.size = size_key(p.lo, p.hi);
  return p;
}

/// A partition of n references (2 to 4) into k >= 2 groups: each reference's group and each
/// group's references as a bit mask.
struct SetPartition {
  int k;
  int group[4];
  uint32_t block[4];
};
/// Every partition of n references (2 to 4) into 2 or more groups, in the order of their
/// restricted growth strings (set_partitions.cpp).
const std::vector<SetPartition>& set_partitions(int n);

/// Packs for a triangle-only tree's leaves (each 1 to 4 triangles): node by node in depth-first
/// order, a node's leaf children largest first, each into the first pack with room among the last
/// kPackWindow (first-fit decreasing), so siblings and near cousins, tested after one another, are
/// in the same cache lines. Sets each leaf's pack index (leaf_pack[l]) and first lane, and each
/// pack's used lanes; returns the pack count.
size_t share_packs(const Subtree& tree, std::vector<uint32_t>& leaf_pack, std::vector<uint8_t>& leaf_lane, std::vector<uint8_t>& pack_fill);

}  // namespace pt::bvh_build
